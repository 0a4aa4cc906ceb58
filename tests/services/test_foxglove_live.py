"""``doanet foxglove`` on real zenoh, read by a client that speaks the Foxglove WebSocket protocol (the
ws-protocol spec's serverInfo, advertise, subscribe, binary message data).

foxglove-sdk 0.30 accepts the subprotocol ``foxglove.sdk.v1`` (the same messages as the spec's
``foxglove.websocket.v1``, which it refuses): the client offers both, as the Foxglove app does.
"""

import base64
import json
import queue
import struct
import threading
import time
from typing import Any

import jsonschema
import zenoh
from websockets.sync.client import ClientConnection, connect
from websockets.typing import Subprotocol

from doanet.common import keys
from doanet.common.codec import encode
from doanet.common.config import load_config
from doanet.common.geometry import Pose
from doanet.common.messages import SensorPose, SourceEstimate, SourceEstimates
from doanet.services.clients import foxglove_live
from doanet.services.clients.config import FoxgloveConfig
from doanet.services.clients.foxglove_channels import SCENE_TOPIC
from tests.conftest import zenoh_config
from tests.services.foxglove_decode import protobuf_class

OFFERED = [Subprotocol("foxglove.sdk.v1"), Subprotocol("foxglove.websocket.v1")]
POSE = Pose.from_xy_yaw(1.0, 1.0, 0.0, 1.0)
SENSOR_POSE = SensorPose("k1", 1, 10, POSE.position_m, POSE.orientation_xyzw)
EST = SourceEstimates("lab", 1, 1_700_000_000_123_456_789, 2, "ml", (
    SourceEstimate(7, (3.0, 2.0, 1.0), (0.01, 0, 0, 0, 0.04, 0, 0, 0, 0), ("k1",), 1, 0.0, 1.0),))


class FoxgloveClient:
    """Just enough of the protocol: channels advertised so far, subscriptions, decoded message data."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.channels: dict[int, dict[str, Any]] = {}
        self.subscribed: dict[int, dict[str, Any]] = {}  # subscription id -> channel
        info = json.loads(ws.recv(timeout=30))
        assert info["op"] == "serverInfo"

    def subscribe(self, topic: str) -> bool:
        for channel in self.channels.values():
            if channel["topic"] == topic and channel not in self.subscribed.values():
                sub_id = len(self.subscribed) + 1
                subscription = {"id": sub_id, "channelId": channel["id"]}
                self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [subscription]}))
                self.subscribed[sub_id] = channel
                return True
        return False

    def poll(self, timeout_s: float) -> tuple[dict[str, Any], int, bytes] | None:
        """Next message data (channel, receive time ns, payload), or None; advertisements are absorbed."""
        try:
            frame = self.ws.recv(timeout=timeout_s)
        except TimeoutError:
            return None
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg["op"] == "advertise":
                self.channels.update({c["id"]: c for c in msg["channels"]})
            return None
        assert frame[0] == 0x01, f"unexpected binary opcode {frame[0]}"
        sub_id, t_ns = struct.unpack_from("<IQ", frame, 1)
        return self.subscribed[sub_id], t_ns, bytes(frame[13:])


def _decode_until_estimate(fox: FoxgloveClient, client: zenoh.Session, timeout_s: float) -> dict[str, Any]:
    """Publish a pose and an estimate until the scene and the JSON channel both delivered the estimate."""
    got: dict[str, Any] = {}
    sources_topic = keys.sources("lab")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not {"scene", "json"} <= set(got):
        client.put(keys.pose("lab", "k1"), encode(SENSOR_POSE))
        client.put(sources_topic, encode(EST))
        fox.subscribe(SCENE_TOPIC)  # once each, as soon as advertised
        fox.subscribe(sources_topic)
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            data = fox.poll(max(0.01, end - time.monotonic()))
            if data is None:
                continue
            channel, _, payload = data
            if channel["topic"] == SCENE_TOPIC:
                assert channel["encoding"] == "protobuf" and channel["schemaName"] == "foxglove.SceneUpdate"
                cls = protobuf_class(channel["schemaName"], base64.b64decode(channel["schema"]))
                update = cls.FromString(payload)
                tracks = [e for e in update.entities if e.id == "track/7"]
                if tracks:
                    got["scene"] = tracks[0]
            elif channel["topic"] == sources_topic:
                assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
                message = json.loads(payload)
                jsonschema.validate(message, json.loads(channel["schema"]))
                got["json"] = message
    assert {"scene", "json"} <= set(got), f"no estimate decoded within {timeout_s} s; got {sorted(got)}"
    return got


def test_a_foxglove_client_subscribes_to_the_scene_and_decodes_an_estimate(
        router_endpoint: str, client: zenoh.Session) -> None:
    cfg = load_config(FoxgloveConfig, env={
        "DOANET_CONNECT": router_endpoint, "DOANET_PORT": "0", "DOANET_DURATION_S": "90"})
    assert cfg.host == "127.0.0.1"  # never the network unless asked
    stop, ports = threading.Event(), queue.Queue[int]()
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        worker = threading.Thread(target=foxglove_live.run, args=(session, cfg, stop, ports.put))
        worker.start()
        try:
            port = ports.get(timeout=30)
            with connect(f"ws://127.0.0.1:{port}", subprotocols=OFFERED) as ws:
                assert ws.subprotocol == "foxglove.sdk.v1"
                got = _decode_until_estimate(FoxgloveClient(ws), client, timeout_s=60)
        finally:
            stop.set()
            worker.join(20)
    assert not worker.is_alive()
    track = got["scene"]
    assert track.frame_id == "map"
    assert track.timestamp.seconds == 1_700_000_000 and track.timestamp.nanos == 123_456_789
    centre = track.spheres[0].pose.position
    assert (centre.x, centre.y, centre.z) == (3.0, 2.0, 1.0)
    size = track.spheres[1].size  # the 2-sigma ellipsoid: 4 sigma across, thin along z (a 2-D estimate)
    assert sorted(round(v, 6) for v in (size.x, size.y, size.z)) == [0.02, 0.4, 0.8]
    assert track.texts[0].text.startswith("#7")
    assert got["json"]["sources"][0]["track_id"] == 7 and got["json"]["t_ns"] == EST.t_ns
