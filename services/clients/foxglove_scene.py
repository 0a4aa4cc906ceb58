"""doanet messages as a 3-D scene: plain entity data that ``foxglove_channels`` turns into Foxglove messages.

Pure (numpy/scipy, no SDK, no clock): push a ``SensorPose``, ``DoaFrame`` or ``SourceEstimates`` in, get the
``SceneDelta`` to publish back: entities to (re)draw, entity ids to delete and frame transforms. Everything is
drawn in one fixed world frame (``map``, REP 105), so a 3D panel that follows ``map`` shows the site as the
fusion sees it; each sensor frame also gets a transform ``map -> sensor_id`` (REP 103 axes) for the TF tree.

Entities (ids): ``array/{sensor}`` a box with its heading arrow and name; ``rays/{sensor}`` its latest
bearings; ``robot/{id}`` a robot body and heading from its SLAM pose (``doanet/{site}/slam/{id}``);
``track/{id}`` an estimate with its 2-sigma ellipsoid, label and trail; with a scene, the truth:
``truth/source/{id}`` and ``truth/robot/{id}``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from doanet.common.geometry import Pose, bearing_to_world_ray, covariance_ellipsoid
from doanet.common.messages import DoaFrame, Message, SensorPose, SourceEstimate, SourceEstimates
from doanet.common.scene import Scene
from doanet.services.clients.site_state import SiteState

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Rgba = tuple[float, float, float, float]

WORLD_FRAME = "map"
ARRAY, RAY, TRUTH, ROBOT = (0.08, 0.35, 0.78, 1.0), (0.47, 0.67, 0.92, 0.8), (0.16, 0.59, 0.16, 1.0), \
    (0.16, 0.59, 0.16, 0.35)
ROBOT_BODY = (0.35, 0.35, 0.35, 0.8)
TRACK_COLOURS: tuple[Rgba, ...] = ((0.82, 0.12, 0.12, 1.0), (0.63, 0.16, 0.63, 1.0), (0.78, 0.55, 0.0, 1.0),
                                   (0.0, 0.31, 0.47, 1.0), (0.24, 0.24, 0.24, 1.0))
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """A solid: ``kind`` cube, sphere (an ellipsoid when ``size_m`` differs per axis) or arrow.

    ``size_m`` is the full extent along the pose's x, y, z axes; for an arrow, (length, shaft diameter,
    head diameter) and it points along the pose's +x.
    """

    kind: str
    position_m: Vec3
    orientation_xyzw: Quat
    size_m: Vec3
    colour: Rgba


@dataclass(frozen=True)
class Lines:
    """World points joined as one polyline, or as separate segments 0-1, 2-3, ... when ``pairs``."""

    points_m: tuple[Vec3, ...]
    colour: Rgba
    pairs: bool = False
    thickness_px: float = 2.0


@dataclass(frozen=True)
class Label:
    position_m: Vec3
    text: str
    colour: Rgba


@dataclass(frozen=True)
class Entity:
    """One scene entity at message time ``t_ns``; replaces any earlier entity of the same ``id``."""

    id: str
    t_ns: int
    shapes: tuple[Shape, ...] = ()
    lines: tuple[Lines, ...] = ()
    labels: tuple[Label, ...] = ()
    frame_id: str = WORLD_FRAME


@dataclass(frozen=True)
class Transform:
    """``T_parent_child`` at ``t_ns``: where the child frame's origin and axes are in the parent frame."""

    t_ns: int
    parent: str
    child: str
    translation_m: Vec3
    rotation_xyzw: Quat


@dataclass(frozen=True)
class SceneDelta:
    """What one message changes in the scene."""

    t_ns: int
    entities: tuple[Entity, ...] = ()
    deleted: tuple[str, ...] = ()
    transforms: tuple[Transform, ...] = ()


class SceneBuilder:
    """Turns doanet messages into scene deltas; keeps only what the next delta needs (``SiteState``)."""

    def __init__(self, scene: Scene | None = None, ray_m: float = 8.0, frame_id: str = WORLD_FRAME) -> None:
        self.state = SiteState()
        self.scene = scene
        self.ray_m = float(np.hypot(*scene.room_m[:2])) if scene else ray_m
        self.frame_id = frame_id
        self._truth_ids: set[str] = set()

    def push(self, message: Message, stream: str = "") -> SceneDelta:
        """The scene change one message makes; ``stream`` ``slam`` marks a robot's pose (else a sensor's)."""
        if isinstance(message, SensorPose):
            return self._robot(message) if stream == "slam" else self._pose(message)
        if isinstance(message, DoaFrame):
            return self._doa(message)
        return self._estimates(message)

    def _pose(self, msg: SensorPose) -> SceneDelta:
        self.state.poses[msg.sensor_id] = msg
        pose = Pose(msg.position_m, msg.orientation_xyzw)
        body = Shape("cube", pose.position_m, pose.orientation_xyzw, (0.12, 0.12, 0.04), ARRAY)
        heading = Shape("arrow", pose.position_m, pose.orientation_xyzw, (0.35, 0.02, 0.06), ARRAY)
        label = Label(_offset(pose.position_m, 0.0, 0.0, 0.15), msg.sensor_id, ARRAY)
        entity = Entity(f"array/{msg.sensor_id}", msg.t_ns, (body, heading), (), (label,), self.frame_id)
        tf = Transform(msg.t_ns, self.frame_id, msg.sensor_id, pose.position_m, pose.orientation_xyzw)
        return SceneDelta(msg.t_ns, (entity,), (), (tf,))

    def _robot(self, msg: SensorPose) -> SceneDelta:
        pose = Pose(msg.position_m, msg.orientation_xyzw)
        entity = Entity(f"robot/{msg.sensor_id}", msg.t_ns, _robot_shapes(pose, ROBOT_BODY), (),
                        (Label(_offset(pose.position_m, 0.0, 0.0, 0.35), msg.sensor_id, ROBOT_BODY),), self.frame_id)
        tf = Transform(msg.t_ns, self.frame_id, msg.sensor_id, pose.position_m, pose.orientation_xyzw)
        return SceneDelta(msg.t_ns, (entity,), (), (tf,))

    def _doa(self, msg: DoaFrame) -> SceneDelta:
        self.state.doas[msg.sensor_id] = msg
        pose_msg = self.state.poses.get(msg.sensor_id)
        if pose_msg is None:  # nowhere to draw its bearings from yet
            return SceneDelta(msg.t_ns)
        pose = Pose(pose_msg.position_m, pose_msg.orientation_xyzw)
        points: list[Vec3] = []
        for det in msg.detections:
            _, d = bearing_to_world_ray(pose, det.azimuth_rad, det.elevation_rad)
            points += [pose.position_m, _offset(pose.position_m, *(self.ray_m * d))]
        rays = (Lines(tuple(points), RAY, pairs=True, thickness_px=1.5),) if points else ()
        return SceneDelta(msg.t_ns, (Entity(f"rays/{msg.sensor_id}", msg.t_ns, (), rays, (), self.frame_id),))

    def _estimates(self, msg: SourceEstimates) -> SceneDelta:
        gone = self.state.add_estimates(msg)
        entities = [self._track(msg.t_ns, src) for src in msg.sources]
        deleted = [f"track/{track_id}" for track_id in gone]
        if self.scene is not None:
            truth = self._truth(msg.t_ns)
            deleted += sorted(self._truth_ids - {e.id for e in truth})
            self._truth_ids = {e.id for e in truth}
            entities += truth
        return SceneDelta(msg.t_ns, tuple(entities), tuple(deleted))

    def _track(self, t_ns: int, src: SourceEstimate) -> Entity:
        colour = TRACK_COLOURS[src.track_id % len(TRACK_COLOURS)]
        faint = (*colour[:3], 0.25)
        shapes = [Shape("sphere", src.position_m, IDENTITY, (0.1, 0.1, 0.1), colour)]
        ellipsoid = covariance_ellipsoid(src.covariance_m2)
        if ellipsoid is not None:
            shapes.append(Shape("sphere", src.position_m, ellipsoid[1], ellipsoid[0], faint))
        trail = tuple(self.state.trails.get(src.track_id, ()))
        lines = (Lines(trail, colour),) if len(trail) > 1 else ()
        text = f"#{src.track_id} ({src.n_sensors} sensors)"
        label = Label(_offset(src.position_m, 0.0, 0.0, 0.2), text, colour)
        return Entity(f"track/{src.track_id}", t_ns, tuple(shapes), lines, (label,), self.frame_id)

    def _truth(self, t_ns: int) -> list[Entity]:
        assert self.scene is not None
        out = []
        for source_id, p in self.scene.active_sources(t_ns):
            pos = (float(p[0]), float(p[1]), float(p[2]))
            mark = Shape("cube", pos, IDENTITY, (0.08, 0.08, 0.08), TRUTH)
            out.append(Entity(f"truth/source/{source_id}", t_ns, (mark,), (),
                              (Label(_offset(pos, 0.0, 0.0, -0.15), f"true {source_id}", TRUTH),), self.frame_id))
        t_s = self.scene.scene_time(t_ns)
        for robot in self.scene.robots:
            pose = robot.pose_at(t_s)
            out.append(Entity(f"truth/robot/{robot.robot_id}", t_ns, _robot_shapes(pose, ROBOT), (),
                              (Label(_offset(pose.position_m, 0.0, 0.0, 0.35), robot.robot_id, TRUTH),),
                              self.frame_id))
        return out


def _robot_shapes(pose: Pose, colour: Rgba) -> tuple[Shape, ...]:
    """A robot base: a box standing on its position and an arrow along its heading (+x)."""
    body = Shape("cube", _offset(pose.position_m, 0.0, 0.0, 0.1), pose.orientation_xyzw, (0.45, 0.35, 0.2), colour)
    return body, Shape("arrow", pose.position_m, pose.orientation_xyzw, (0.5, 0.03, 0.08), colour)


def _offset(p: ArrayLike, dx: float, dy: float, dz: float) -> Vec3:
    a = np.asarray(p, dtype=float)
    return (float(a[0] + dx), float(a[1] + dy), float(a[2] + dz))
