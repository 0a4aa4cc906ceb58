"""rmw_zenoh's names on the wire: data keys, liveliness tokens, QoS strings and entity gids (pure).

The formats are those of ``rmw_zenoh_cpp`` (ROS 2 Jazzy and later), so a ROS 2 node on rmw_zenoh connected
to the same zenoh router lists (``ros2 topic list``), echoes and publishes the bridge's topics:

* data: ``<domain_id>/<topic without leading/trailing '/'>/<pkg>::msg::dds_::<Type>_/RIHS01_<sha256 hex>``;
* liveliness token of an entity: ``@ros2_lv/<domain_id>/<zid>/<nid>/<id>/<NN|MP|MS|SS|SC>/<enclave>/
  <namespace>/<node>`` and, for a publisher or subscription, ``/<topic>/<dds type>/<type hash>/<qos>``,
  every name *mangled* (``/`` -> ``%``, so the root namespace ``/`` is ``%`` and ``/tf`` is ``%tf``);
* QoS: ``reliability:durability:history,depth:deadline_s,deadline_ns:lifespan_s,lifespan_ns:
  liveliness,lease_s,lease_ns``, each field left empty when it equals rmw_zenoh's default
  (reliable, volatile, keep-last, depth 42, infinite durations, automatic liveliness);
* gid: the 128-bit XXH3 hash of the entity's token, low 64 bits then high 64 bits, little-endian.
"""

from __future__ import annotations

from dataclasses import dataclass

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION = "NN", "MP", "MS"
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")
GID_SIZE = 16
DEFAULT_DEPTH = 42  # rmw_zenoh's default history depth
# rmw_qos_*_policy_e values (rmw/types.h)
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
AUTOMATIC = 1


@dataclass(frozen=True)
class Qos:
    """The QoS fields rmw_zenoh puts in a token (durations are not used by doanet: left infinite)."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = DEFAULT_DEPTH


def dds_type_name(ros_type: str) -> str:
    """``geometry_msgs/msg/PoseArray`` -> ``geometry_msgs::msg::dds_::PoseArray_`` (rmw_zenoh's type name)."""
    parts = ros_type.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"{ros_type!r} is not a ROS 2 type name like pkg/msg/Type")
    return f"{parts[0]}::{parts[1]}::dds_::{parts[2]}_"


def ros_type_name(dds_name: str) -> str:
    """Inverse of ``dds_type_name``; ``ValueError`` on anything else."""
    parts = dds_name.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_") or len(parts[3]) < 2:
        raise ValueError(f"{dds_name!r} is not an rmw_zenoh type name like pkg::msg::dds_::Type_")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


def mangle(name: str) -> str:
    return name.replace("/", "%")


def demangle(name: str) -> str:
    return name.replace("%", "/")


def check_topic(topic: str) -> str:
    """A fully qualified ROS 2 topic name (``/a/b``); ``ValueError`` otherwise."""
    chunks = topic[1:].split("/")
    if not topic.startswith("/") or not all(c and (c[0].isalpha() or c[0] == "_") and
                                            all(ch.isalnum() or ch == "_" for ch in c) for c in chunks):
        raise ValueError(f"{topic!r} is not a fully qualified ROS 2 topic name like /doanet/markers")
    return topic


def topic_key(domain_id: int, topic: str, ros_type: str, type_hash: str) -> str:
    """The zenoh key rmw_zenoh publishes ``topic`` on."""
    return f"{domain_id}/{check_topic(topic).strip('/')}/{dds_type_name(ros_type)}/{type_hash}"


@dataclass(frozen=True)
class TopicKey:
    domain_id: int
    topic: str  # with its leading '/'
    ros_type: str
    type_hash: str


def parse_topic_key(key: str) -> TopicKey:
    """Split a data key into its parts; ``ValueError`` names what is wrong."""
    parts = key.split("/")
    if len(parts) < 4 or not parts[0].isdigit() or not parts[-1].startswith("RIHS01_"):
        raise ValueError(f"{key!r} is not an rmw_zenoh data key <domain>/<topic>/<type>/RIHS01_<hash>")
    return TopicKey(int(parts[0]), "/" + "/".join(parts[1:-2]), ros_type_name(parts[-2]), parts[-1])


def qos_string(qos: Qos) -> str:
    """rmw_zenoh's ``qos_to_keyexpr``: defaults are left empty, durations are always the (infinite) default."""
    def field(value: int, default: int) -> str:
        return "" if value == default else str(value)

    return (f"{field(qos.reliability, RELIABLE)}:{field(qos.durability, VOLATILE)}:"
            f"{field(qos.history, KEEP_LAST)},{field(qos.depth, DEFAULT_DEPTH)}:,:,:,,")


def parse_qos(text: str) -> Qos:
    """Reliability, durability, history and depth of a token's QoS field (empty = default)."""
    parts = text.split(":")
    history = parts[2].split(",") if len(parts) >= 6 else []
    if len(history) != 2:
        raise ValueError(f"{text!r} is not an rmw_zenoh QoS string")
    try:
        return Qos(int(parts[0] or RELIABLE), int(parts[1] or VOLATILE), int(history[0] or KEEP_LAST),
                   int(history[1] or DEFAULT_DEPTH))
    except ValueError:
        raise ValueError(f"{text!r} is not an rmw_zenoh QoS string") from None


@dataclass(frozen=True)
class NodeName:
    """Where a ROS 2 node lives: domain, its zenoh session id, its id in that session, enclave, namespace."""

    domain_id: int
    zid: str
    node_id: int
    name: str
    namespace: str = "/"
    enclave: str = "/"


@dataclass(frozen=True)
class Endpoint:
    """A publisher (``MP``) or subscription (``MS``) of a node."""

    kind: str
    entity_id: int
    topic: str
    ros_type: str
    type_hash: str
    qos: Qos = Qos()


def node_token(node: NodeName) -> str:
    """The ``NN`` token of a node (its entity id is its node id)."""
    return (f"{ADMIN_SPACE}/{node.domain_id}/{node.zid}/{node.node_id}/{node.node_id}/{NODE}/"
            f"{mangle(node.enclave)}/{mangle(node.namespace)}/{mangle(node.name)}")


def endpoint_token(node: NodeName, ep: Endpoint) -> str:
    """The ``MP`` / ``MS`` token announcing one publisher or subscription of ``node``."""
    if ep.kind not in (PUBLISHER, SUBSCRIPTION):
        raise ValueError(f"endpoint kind must be {PUBLISHER} or {SUBSCRIPTION}, not {ep.kind!r}")
    return (f"{ADMIN_SPACE}/{node.domain_id}/{node.zid}/{node.node_id}/{ep.entity_id}/{ep.kind}/"
            f"{mangle(node.enclave)}/{mangle(node.namespace)}/{mangle(node.name)}/{mangle(check_topic(ep.topic))}/"
            f"{dds_type_name(ep.ros_type)}/{ep.type_hash}/{qos_string(ep.qos)}")


def parse_token(token: str) -> tuple[NodeName, Endpoint | None]:
    """What a liveliness token announces (the inverse of ``node_token`` / ``endpoint_token``)."""
    parts = token.split("/")
    if len(parts) < 9 or parts[0] != ADMIN_SPACE or parts[5] not in ENTITY_KINDS or not all(parts):
        raise ValueError(f"{token!r} is not an rmw_zenoh liveliness token")
    try:
        node = NodeName(int(parts[1]), parts[2], int(parts[3]), demangle(parts[8]), demangle(parts[7]),
                        demangle(parts[6]))
        if parts[5] == NODE:
            return node, None
        if len(parts) != 13:
            raise ValueError("an endpoint token has 13 parts")
        return node, Endpoint(parts[5], int(parts[4]), demangle(parts[9]), ros_type_name(demangle(parts[10])),
                              parts[11], parse_qos(parts[12]))
    except ValueError as exc:
        raise ValueError(f"{token!r} is not an rmw_zenoh liveliness token: {exc}") from None


def entity_gid(token: str) -> bytes:
    """rmw_zenoh's gid of an entity: XXH3-128 of its token, low then high 64 bits, little-endian (16 bytes)."""
    import xxhash  # the 'ros2' extra; imported here so the names above stay usable without it

    return int(xxhash.xxh3_128_intdigest(token.encode())).to_bytes(GID_SIZE, "little")
