"""The Foxglove SDK shell: doanet messages onto Foxglove channels (a live server or an MCAP file).

``FoxgloveChannels`` owns, in one ``foxglove.Context``, a ``foxglove.SceneUpdate`` channel (``/doanet/scene``),
a ``foxglove.FrameTransforms`` channel (``/tf``) and one ``json`` channel per doanet key (topic = the key,
schema = ``foxglove_schema.SCHEMAS``). Whatever sink is attached to the context (``foxglove.start_server``
or ``foxglove.open_mcap``) receives the same channels. The scene itself is built by the pure
``foxglove_scene.SceneBuilder``; this module only converts its plain data to SDK objects.
"""

from __future__ import annotations

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from doanet.common.messages import Message
from doanet.common.scene import Scene
from doanet.services.clients.foxglove_scene import Entity, Lines, Quat, Rgba, SceneBuilder, SceneDelta, Shape, Vec3
from doanet.services.clients.foxglove_schema import SCHEMAS, as_json

SCENE_TOPIC = "/doanet/scene"
TF_TOPIC = "/tf"


class FoxgloveChannels:
    """Logs each doanet message as JSON on its key's channel and as scene and transform updates."""

    def __init__(self, context: foxglove.Context, scene: Scene | None = None) -> None:
        self.context = context
        self.builder = SceneBuilder(scene)
        self._scene = SceneUpdateChannel(SCENE_TOPIC, context=context)
        self._tf = FrameTransformsChannel(TF_TOPIC, context=context)
        self._json: dict[str, foxglove.Channel] = {}

    def log(self, key: str, stream: str, message: Message, log_time_ns: int) -> None:
        """Log ``message`` (which arrived on doanet key ``key`` of ``stream`` at ``log_time_ns``) on every channel
        it feeds."""
        channel = self._json.get(key)
        if channel is None:
            # a dict schema is a JSON Schema: json encoding, its title is the schema name
            channel = foxglove.Channel(key, schema=SCHEMAS[stream], context=self.context)
            self._json[key] = channel
        channel.log(as_json(message), log_time=log_time_ns)
        delta = self.builder.push(message, stream)
        if delta.entities or delta.deleted:
            self._scene.log(scene_update(delta), log_time=log_time_ns)
        if delta.transforms:
            self._tf.log(frame_transforms(delta), log_time=log_time_ns)

    def close(self) -> None:
        for channel in self._json.values():
            channel.close()
        self._scene.close()
        self._tf.close()


def scene_update(delta: SceneDelta) -> SceneUpdate:
    """The SDK message of a scene delta: deletions first, then the entities that replace or add."""
    stamp = _stamp(delta.t_ns)
    return SceneUpdate(deletions=[SceneEntityDeletion(timestamp=stamp, id=i) for i in delta.deleted],
                       entities=[_entity(e) for e in delta.entities])


def frame_transforms(delta: SceneDelta) -> FrameTransforms:
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=_stamp(t.t_ns), parent_frame_id=t.parent, child_frame_id=t.child,
                       translation=Vector3(x=t.translation_m[0], y=t.translation_m[1], z=t.translation_m[2]),
                       rotation=_quat(t.rotation_xyzw)) for t in delta.transforms])


def _entity(e: Entity) -> SceneEntity:
    shapes: dict[str, list[Shape]] = {"cube": [], "sphere": [], "arrow": []}
    for s in e.shapes:
        shapes[s.kind].append(s)
    return SceneEntity(
        timestamp=_stamp(e.t_ns), frame_id=e.frame_id, id=e.id,
        cubes=[CubePrimitive(pose=_pose(s.position_m, s.orientation_xyzw), size=_vec(s.size_m), color=_rgba(s.colour))
               for s in shapes["cube"]],
        spheres=[SpherePrimitive(pose=_pose(s.position_m, s.orientation_xyzw), size=_vec(s.size_m),
                                 color=_rgba(s.colour)) for s in shapes["sphere"]],
        arrows=[ArrowPrimitive(pose=_pose(s.position_m, s.orientation_xyzw), shaft_length=0.7 * s.size_m[0],
                               shaft_diameter=s.size_m[1], head_length=0.3 * s.size_m[0], head_diameter=s.size_m[2],
                               color=_rgba(s.colour)) for s in shapes["arrow"]],
        lines=[_line(line) for line in e.lines],
        texts=[TextPrimitive(pose=_pose(t.position_m, (0.0, 0.0, 0.0, 1.0)), billboard=True, font_size=14.0,
                             scale_invariant=True, color=_rgba(t.colour), text=t.text) for t in e.labels],
    )


def _line(line: Lines) -> LinePrimitive:
    kind = LinePrimitiveLineType.LineList if line.pairs else LinePrimitiveLineType.LineStrip
    return LinePrimitive(type=kind, pose=_pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), thickness=line.thickness_px,
                         scale_invariant=True, points=[Point3(x=p[0], y=p[1], z=p[2]) for p in line.points_m],
                         color=_rgba(line.colour))


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _pose(p: Vec3, q: Quat) -> Pose:
    return Pose(position=_vec(p), orientation=_quat(q))


def _vec(v: Vec3) -> Vector3:
    return Vector3(x=v[0], y=v[1], z=v[2])


def _quat(q: Quat) -> Quaternion:
    return Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])


def _rgba(c: Rgba) -> Color:
    return Color(r=c[0], g=c[1], b=c[2], a=c[3])

