"""``doanet record`` writes MCAP that Foxglove decodes (read back here with the mcap library and the schemas
in the file only); ``doanet replay`` plays those files and the msgpack files recorded before them."""

import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import jsonschema
import zenoh
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import load_config
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, Message, SensorPose, SourceEstimate, SourceEstimates
from doanet.common.resources import data_path
from doanet.services.clients import record, replay
from tests.conftest import Collector, zenoh_config
from tests.services.foxglove_decode import protobuf_class

POSE = Pose.from_xy_yaw(1.0, 1.0, 0.0, 1.0)
SENSOR_POSE = SensorPose("k1", 1, 1_000_000_000, POSE.position_m, POSE.orientation_xyzw, source="sim")
DOA = DoaFrame("k1", 1, 1_000_000_000, (Detection(0.4, None, -10.0, 0.8),), 0.1)
EST = SourceEstimates("lab", 1, 1_000_000_000, 2, "ml", (
    SourceEstimate(3, (2.0, 2.6, 1.0), (0.01, 0.0, 0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0), ("k1", "k2"), 2, 0.01, 1.0),))
KEYED: list[tuple[str, Message]] = [
    (keys.pose("lab", "k1"), SENSOR_POSE), (keys.doa("lab", "k1"), DOA), (keys.sources("lab"), EST)]


def write_old_format(path: Path, samples: list[tuple[str, bytes, int]]) -> None:
    """A recording as ``doanet record`` wrote it before the Foxglove channels: each key a channel of raw
    msgpack payloads, with a schema that names the type and nothing else."""
    names = {"doa": "doanet.DoaFrame", "pose": "doanet.SensorPose", "sources": "doanet.SourceEstimates"}
    with open(path, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.NONE)
        writer.start(profile="", library="doanet")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for seq, (key, payload, log_time_ns) in enumerate(samples, 1):
            name = names[replay.stream_of(key)]
            if name not in schemas:
                body = json.dumps({"title": name, "type": "object", "description": "doanet message (DESIGN.md)"})
                schemas[name] = writer.register_schema(name, "jsonschema", body.encode())
            if key not in channels:
                channels[key] = writer.register_channel(key, "msgpack", schemas[name])
            writer.add_message(channels[key], log_time=log_time_ns, data=payload, publish_time=log_time_ns,
                               sequence=seq)
        writer.finish()


def _logged(client: zenoh.Session) -> int:
    for reply in client.get(keys.status("lab", "record", "**"), timeout=2.0):
        if reply.ok is not None:
            return int(json.loads(reply.ok.payload.to_bytes())["logged"])
    return 0


def _record(router_endpoint: str, client: zenoh.Session, file: Path) -> int:
    """Run the recorder and publish the three messages until it has logged each of them at least twice."""
    cfg = load_config(record.RecordConfig, env={
        "DOANET_CONNECT": router_endpoint, "DOANET_FILE": str(file), "DOANET_SCENE": str(data_path(
            "scenes/default.toml")), "DOANET_SCENE_EPOCH_NS": "0"})
    stop, result = threading.Event(), []
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        worker = threading.Thread(target=lambda: result.append(record.run(session, cfg, stop)))
        worker.start()
        try:
            deadline = time.monotonic() + 60
            while _logged(client) < 6 and time.monotonic() < deadline:
                for key, message in KEYED:
                    client.put(key, encode(message))
        finally:
            stop.set()
            worker.join(20)
    assert result and result[0] >= 6, f"the recorder logged {result} messages"
    return result[0]


def _read_all(file: Path) -> list[tuple[Any, Any, bytes]]:
    with open(file, "rb") as fh:
        return [(schema, channel, bytes(message.data)) for schema, channel, message in make_reader(fh).iter_messages()]


def test_record_writes_json_with_full_schemas_and_a_scene_foxglove_draws(
        router_endpoint: str, client: zenoh.Session, tmp_path: Path) -> None:
    file = tmp_path / "run.mcap"
    count = _record(router_endpoint, client, file)
    messages = _read_all(file)
    encodings = {ch.topic: (ch.message_encoding, schema.name, schema.encoding) for schema, ch, _ in messages}
    assert encodings == {
        "doanet/lab/pose/k1": ("json", "doanet.SensorPose", "jsonschema"),
        "doanet/lab/doa/k1": ("json", "doanet.DoaFrame", "jsonschema"),
        "doanet/lab/sources": ("json", "doanet.SourceEstimates", "jsonschema"),
        "/doanet/scene": ("protobuf", "foxglove.SceneUpdate", "protobuf"),
        "/tf": ("protobuf", "foxglove.FrameTransforms", "protobuf"),
    }
    json_messages = [(json.loads(schema.data), json.loads(data)) for schema, ch, data in messages
                     if ch.message_encoding == "json"]
    assert len(json_messages) == count
    for schema, message in json_messages:
        jsonschema.Draft202012Validator.check_schema(schema)
        jsonschema.validate(message, schema)
        assert schema["properties"] and schema["required"]  # a real schema, not just a title
    entities = {}
    for schema, ch, data in messages:
        if ch.message_encoding == "protobuf":
            decoded = protobuf_class(schema.name, schema.data).FromString(data)
            if ch.topic == "/tf":
                assert [t.child_frame_id for t in decoded.transforms] == ["k1"]
            else:
                entities.update({e.id: e for e in decoded.entities})
    assert {"array/k1", "rays/k1", "track/3", "truth/source/speaker", "truth/robot/rover"} <= set(entities)
    track = entities["track/3"]
    assert (track.spheres[0].pose.position.x, track.spheres[0].pose.position.y) == (2.0, 2.6)
    assert len(entities["rays/k1"].lines[0].points) == 2


def test_replay_reads_new_recordings_back_into_the_same_messages(
        router_endpoint: str, client: zenoh.Session, tmp_path: Path) -> None:
    file = tmp_path / "run.mcap"
    _record(router_endpoint, client, file)
    samples = list(replay.read(file, ("doa", "pose", "sources")))
    assert {s.stream for s in samples} == {"doa", "pose", "sources"}
    kinds = {"doa": DoaFrame, "pose": SensorPose, "sources": SourceEstimates}
    expected = {"doa": DOA, "pose": SENSOR_POSE, "sources": EST}
    for s in samples:
        assert decode(s.payload, kinds[s.stream]) == expected[s.stream]  # type: ignore[type-var]
        assert s.payload == encode(expected[s.stream])  # the bytes the producer sent


def test_replay_plays_recordings_of_the_older_msgpack_format(
        router_endpoint: str, client: zenoh.Session, tmp_path: Path) -> None:
    old = tmp_path / "old.mcap"
    t0 = time.time_ns()
    poses = [SensorPose("k1", i, t0 + i, POSE.position_m, POSE.orientation_xyzw) for i in range(5)]
    write_old_format(old, [(keys.pose("lab", "k1"), encode(p), t0 + i) for i, p in enumerate(poses)]
                     + [(keys.doa("lab", "k1"), encode(DOA), t0 + 9)])
    samples = list(replay.read(old, ("doa", "pose")))
    assert [s.payload for s in samples] == [encode(p) for p in poses] + [encode(DOA)]
    collector = Collector(client, keys.pose("again"), lambda b: decode(b, SensorPose))
    cfg = load_config(replay.ReplayConfig, env={"DOANET_CONNECT": router_endpoint, "DOANET_SITE": "again",
                                                "DOANET_FILE": str(old), "DOANET_SPEED": "0", "DOANET_WAIT_S": "0.5"})
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        assert replay.run(session, cfg, threading.Event()) == 6
    assert collector.wait_for(lambda items: len(items) >= 5, 20) == poses
    collector.close()


def test_without_foxglove_sdk_record_and_foxglove_name_the_extra_to_install(tmp_path: Path) -> None:
    file = tmp_path / "x.mcap"
    script = ("import sys; sys.modules['foxglove'] = None; from doanet.services.cli import main; "
              f"print(main(['record', {str(file)!r}]), main(['foxglove']))")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=90)
    assert proc.stdout.split() == ["2", "2"], proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "doanet record: this needs foxglove-sdk, which is not installed; it comes with the 'record' extra: "
        "pip install 'doanet[record]'",
        "doanet foxglove: this needs foxglove-sdk, which is not installed; it comes with the 'viz' extra: "
        "pip install 'doanet[viz]'"]
    assert not file.exists()
