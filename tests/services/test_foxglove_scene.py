"""The pure halves of the Foxglove output: the scene built from doanet messages, and the JSON Schemas."""

import json
import math

import jsonschema
import pytest
from scipy.spatial.transform import Rotation

from doanet.common import keys
from doanet.common.codec import DecodeError, decode_map
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimate, SourceEstimates
from doanet.common.resources import data_path
from doanet.common.scene import load_scene
from doanet.services.clients.foxglove_channels import SCENE_TOPIC
from doanet.services.clients.foxglove_scene import WORLD_FRAME, SceneBuilder
from doanet.services.clients.foxglove_schema import SCHEMAS, as_json, stream_of_message

POSE = Pose.from_xy_yaw(1.0, 1.0, math.pi / 2, 1.0)  # faces +y (north)
SENSOR_POSE = SensorPose("k1", 1, 10, POSE.position_m, POSE.orientation_xyzw, 0.05, None, "static")
DOA = DoaFrame("k1", 1, 20, (Detection(-math.pi / 2, None, -20.0, 0.9),), 0.1)  # to the sensor's right: +x
COV = (0.01, 0.0, 0.0, 0.0, 0.04, 0.0, 0.0, 0.0, 0.0)


def _estimates(seq: int, *tracks: tuple[int, float]) -> SourceEstimates:
    return SourceEstimates("lab", seq, 100 + seq, 2, "ml", tuple(
        SourceEstimate(tid, (x, 2.0, 1.0), COV, ("k1", "k2"), 2, 0.01, 1.0) for tid, x in tracks))


def test_a_pose_draws_the_array_with_its_heading_and_a_transform() -> None:
    delta = SceneBuilder().push(SENSOR_POSE)
    (entity,) = delta.entities
    assert entity.id == "array/k1" and entity.frame_id == "map" and entity.t_ns == 10
    arrow = next(s for s in entity.shapes if s.kind == "arrow")
    heading = Rotation.from_quat(arrow.orientation_xyzw).apply([1.0, 0.0, 0.0])  # arrows point along +x
    assert heading == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    assert arrow.position_m == pytest.approx(POSE.position_m)
    (tf,) = delta.transforms
    assert (tf.parent, tf.child, tf.translation_m) == ("map", "k1", POSE.position_m)


def test_bearings_are_drawn_from_the_sensor_along_the_world_direction() -> None:
    builder = SceneBuilder(ray_m=3.0)
    assert builder.push(DOA).entities == ()  # no pose yet: nowhere to draw from
    builder.push(SENSOR_POSE)
    (rays,) = builder.push(DOA).entities
    (lines,) = rays.lines
    assert lines.pairs and lines.points_m[0] == pytest.approx((1.0, 1.0, 1.0))
    assert lines.points_m[1] == pytest.approx((4.0, 1.0, 1.0), abs=1e-9)  # sensor's right is world +x


def test_estimates_get_an_ellipsoid_a_label_and_a_trail_and_ended_tracks_are_deleted() -> None:
    builder = SceneBuilder()
    builder.push(_estimates(1, (1, 3.0), (2, 5.0)))
    delta = builder.push(_estimates(2, (1, 3.5)))
    (track,) = delta.entities
    assert track.id == "track/1" and delta.deleted == ("track/2",)
    centre, ellipsoid = track.shapes
    assert centre.position_m == (3.5, 2.0, 1.0)
    assert sorted(ellipsoid.size_m) == pytest.approx([0.02, 0.4, 0.8])
    assert track.lines[0].points_m == ((3.0, 2.0, 1.0), (3.5, 2.0, 1.0))
    assert track.labels[0].text.startswith("#1")


def test_with_a_scene_the_truth_comes_and_goes_with_the_sounding_sources() -> None:
    scene = load_scene(data_path("scenes/default.toml"), epoch_ns=0)
    builder = SceneBuilder(scene)
    sounding = builder.push(SourceEstimates("lab", 1, int(1e9), 2, "ml"))  # t = 1 s: the speaker sounds
    ids = {e.id for e in sounding.entities}
    assert "truth/source/speaker" in ids and {"truth/robot/kinect-sw", "truth/robot/rover"} <= ids
    speaker = next(e for e in sounding.entities if e.id == "truth/source/speaker")
    assert speaker.shapes[0].position_m == pytest.approx((2.0, 2.6, 1.0))
    silent = builder.push(SourceEstimates("lab", 2, int(5.5e9), 2, "ml"))  # moving between spots: silent
    assert "truth/source/speaker" in silent.deleted


@pytest.mark.parametrize("message", [SENSOR_POSE, DOA, _estimates(1, (1, 3.0))], ids=["pose", "doa", "sources"])
def test_messages_as_json_validate_against_their_schema_and_read_back(message: object) -> None:
    schema = SCHEMAS[stream_of_message(message)]  # type: ignore[arg-type]
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(as_json(message), schema)  # type: ignore[arg-type]
    assert decode_map(as_json(message), type(message)) == message  # type: ignore[arg-type, type-var]


@pytest.mark.parametrize(("stream", "field", "bad"), [
    ("doa", "sigma_rad", 0.0), ("doa", "ambiguity", "sideways"), ("pose", "position_m", [1.0, 2.0]),
    ("sources", "dims", 4), ("pose", "sensor_id", "k/1"), ("sources", "sources", [{"track_id": 1}]),
])
def test_the_schemas_reject_what_the_codec_rejects(stream: str, field: str, bad: object) -> None:
    message = {"doa": DOA, "pose": SENSOR_POSE, "sources": _estimates(1, (1, 3.0))}[stream]
    broken = {**as_json(message), field: bad}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, SCHEMAS[stream])
    with pytest.raises((DecodeError, TypeError)):
        decode_map(broken, type(message))


def test_the_layout_opens_on_the_channels_doanet_serves() -> None:
    layout = json.loads(data_path("foxglove/doanet.json").read_text())
    panels = layout["configById"]
    three_d = panels["3D!doanet"]
    assert three_d["followTf"] == WORLD_FRAME and three_d["topics"][SCENE_TOPIC]["visible"]
    assert panels["RawMessages!sources"]["topicPath"] == keys.sources("lab")
    assert all(p["value"].startswith(keys.sources("lab") + ".sources[:].position_m")
               for p in panels["Plot!positions"]["paths"])

    def _leaves(node: object) -> list[str]:
        return [node] if isinstance(node, str) else _leaves(node["first"]) + _leaves(node["second"])  # type: ignore[index]

    assert sorted(_leaves(layout["layout"])) == sorted(panels)


def test_a_slam_pose_draws_the_robot_and_its_frame() -> None:
    robot = SensorPose("rover", 3, 30, (2.0, 3.0, 0.0), Pose.from_xy_yaw(2.0, 3.0, math.pi, 0.0).orientation_xyzw)
    delta = SceneBuilder().push(robot, "slam")
    (entity,) = delta.entities
    assert entity.id == "robot/rover" and entity.labels[0].text == "rover"
    arrow = next(s for s in entity.shapes if s.kind == "arrow")
    assert Rotation.from_quat(arrow.orientation_xyzw).apply([1.0, 0.0, 0.0]) == pytest.approx([-1.0, 0.0, 0.0])
    assert [(t.parent, t.child) for t in delta.transforms] == [("map", "rover")]
    assert SceneBuilder().push(robot).entities[0].id == "array/rover"  # on pose/*, the same message is an array
