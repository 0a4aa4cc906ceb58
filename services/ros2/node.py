"""A ROS 2 node as rmw_zenoh shows it on zenoh: liveliness tokens, data keys, attachments (the zenoh side).

All names come from ``rmw`` and ``attachment``; this module only declares them on a session.
"""

from __future__ import annotations

import time

import zenoh

from doanet.services.ros2 import ros_types as rt
from doanet.services.ros2.attachment import Attachment, encode_attachment
from doanet.services.ros2.rmw import (
    PUBLISHER,
    SUBSCRIPTION,
    Endpoint,
    NodeName,
    Qos,
    endpoint_token,
    entity_gid,
    node_token,
    topic_key,
)
from doanet.services.runtime import Inbox


class RosPublisher:
    """One ROS 2 publisher: its token, its zenoh publisher, its sequence numbers and gid."""

    def __init__(self, session: zenoh.Session, node: NodeName, ep: Endpoint) -> None:
        token = endpoint_token(node, ep)
        self.key = topic_key(node.domain_id, ep.topic, ep.ros_type, ep.type_hash)
        self.gid = entity_gid(token)
        self._pub = session.declare_publisher(self.key, congestion_control=zenoh.CongestionControl.DROP,
                                              reliability=zenoh.Reliability.RELIABLE)
        self._token = session.liveliness().declare_token(token)
        self._seq = 0

    def put(self, cdr: bytes) -> None:
        self._seq += 1
        self._pub.put(cdr, attachment=encode_attachment(Attachment(self._seq, time.time_ns(), self.gid)))

    def close(self) -> None:
        self._token.undeclare()
        self._pub.undeclare()


class RosNode:
    """The bridge's node: declares its ``NN`` token, then one ``MP``/``MS`` token per endpoint."""

    def __init__(self, session: zenoh.Session, domain_id: int, name: str, namespace: str = "/") -> None:
        self._session = session
        self.name = NodeName(domain_id, str(session.info.zid()), 0, name, namespace)
        self._next_id = 1
        self._declared: list[zenoh.LivelinessToken] = [session.liveliness().declare_token(node_token(self.name))]
        self._publishers: list[RosPublisher] = []

    def publisher(self, topic: str, ros_type: str, depth: int = 10) -> RosPublisher:
        pub = RosPublisher(self._session, self.name, self._endpoint(PUBLISHER, topic, ros_type, depth))
        self._publishers.append(pub)
        return pub

    def withdraw(self, pub: RosPublisher) -> None:
        """Undeclare one publisher (its token goes: the topic leaves ``ros2 topic list``)."""
        pub.close()
        self._publishers.remove(pub)

    def subscription(self, inbox: Inbox, topic: str, ros_type: str, tag: str, depth: int = 10) -> str:
        """Subscribe ``topic`` into ``inbox`` under ``tag``; any type hash is accepted (older rmw_zenoh)."""
        ep = self._endpoint(SUBSCRIPTION, topic, ros_type, depth)
        self._declared.append(self._session.liveliness().declare_token(endpoint_token(self.name, ep)))
        key = topic_key(self.name.domain_id, topic, ros_type, ep.type_hash).rsplit("/", 1)[0] + "/*"
        inbox.subscribe(self._session, key, tag)
        return key

    def _endpoint(self, kind: str, topic: str, ros_type: str, depth: int) -> Endpoint:
        ep = Endpoint(kind, self._next_id, topic, ros_type, rt.type_hash(ros_type), Qos(depth=depth))
        self._next_id += 1
        return ep

    def close(self) -> None:
        for pub in self._publishers:
            pub.close()
        for token in reversed(self._declared):
            token.undeclare()
        self._publishers.clear()
        self._declared.clear()


class TrackTopics:
    """One publisher per track, declared at its first estimate and withdrawn after ``idle_s`` without one."""

    def __init__(self, node: RosNode, ros_type: str, idle_s: float) -> None:
        self._node = node
        self._ros_type = ros_type
        self._idle_s = idle_s
        self._live: dict[str, tuple[RosPublisher, float]] = {}

    def put(self, topic: str, cdr: bytes, now_s: float) -> None:
        pub = self._live[topic][0] if topic in self._live else self._node.publisher(topic, self._ros_type)
        self._live[topic] = (pub, now_s)
        pub.put(cdr)

    def withdraw_idle(self, now_s: float) -> None:
        for topic, (pub, last_s) in list(self._live.items()):
            if now_s - last_s > self._idle_s:
                self._node.withdraw(pub)
                del self._live[topic]

    def close(self) -> None:
        self.withdraw_idle(float("inf"))
