"""Simulation scenes: a room, sound sources and robots, with their motion over time.

A scene is a TOML file (see ``deploy/scenes/default.toml``). Scene time is the
wall clock modulo ``period_s`` (counted from ``epoch_ns``), so every process that
loads the same scene agrees on where everything is without talking to the
others — on one laptop or in a docker-compose network. Pure: parsing and
kinematics only.
"""

from __future__ import annotations

import difflib
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from doanet.common.config import ConfigError, read_toml
from doanet.common.geometry import Pose, wrap_angle
from doanet.common.keys import is_valid_id
from doanet.common.resources import user_path


@dataclass(frozen=True)
class Waypoint:
    t_s: float
    position_m: tuple[float, float, float]
    yaw_rad: float | None = None


@dataclass(frozen=True)
class Trajectory:
    """Piecewise-linear motion through waypoints (a single waypoint: fixed)."""

    waypoints: tuple[Waypoint, ...]

    def position_at(self, t_s: float) -> np.ndarray:
        pts = self.waypoints
        times = [w.t_s for w in pts]
        xyz = np.array([w.position_m for w in pts])
        return np.array([np.interp(t_s, times, xyz[:, k]) for k in range(3)])

    def yaw_at(self, t_s: float) -> float:
        """Yaw from the waypoints' ``yaw_rad``, else the heading of the current segment."""
        pts = self.waypoints
        i = int(np.clip(np.searchsorted([w.t_s for w in pts], t_s, side="right") - 1, 0, len(pts) - 1))
        j = min(i + 1, len(pts) - 1)
        a, b = pts[i], pts[j]
        if a.yaw_rad is not None and b.yaw_rad is not None:
            u = 0.0 if b.t_s == a.t_s else float(np.clip((t_s - a.t_s) / (b.t_s - a.t_s), 0.0, 1.0))
            return float(wrap_angle(a.yaw_rad + u * wrap_angle(b.yaw_rad - a.yaw_rad)))
        if a.yaw_rad is not None:
            return a.yaw_rad
        k = i if i < len(pts) - 1 else max(i - 1, 0)
        dx, dy = np.subtract(pts[min(k + 1, len(pts) - 1)].position_m, pts[k].position_m)[:2]
        return float(math.atan2(dy, dx)) if (dx or dy) else 0.0


@dataclass(frozen=True)
class SensorSpec:
    sensor_id: str
    array: str
    sigma_rad: float
    mount: Pose  # T_robot_sensor


@dataclass(frozen=True)
class RobotSpec:
    robot_id: str
    trajectory: Trajectory
    sensors: tuple[SensorSpec, ...]

    def pose_at(self, t_s: float) -> Pose:
        """T_world_robot at scene time ``t_s``."""
        p = self.trajectory.position_at(t_s)
        return Pose.from_xy_yaw(p[0], p[1], self.trajectory.yaw_at(t_s), p[2])


#: What a scene source may play: a generated kind (:func:`doanet.common.acoustics.make_signal`), or a mono
#: audio file given by its path (relative to the scene file's folder).
SIGNAL_KINDS = ("noise", "clap", "speech")
AUDIO_SUFFIXES = (".wav", ".flac")


@dataclass(frozen=True)
class SourceSpec:
    source_id: str
    trajectory: Trajectory
    active: tuple[tuple[float, float], ...]  # scene-time intervals [start, end) when it sounds
    signal: str = "noise"  # one of SIGNAL_KINDS or an audio file's absolute path

    def is_active(self, t_s: float) -> bool:
        return not self.active or any(a <= t_s < b for a, b in self.active)


@dataclass(frozen=True)
class Scene:
    name: str
    room_m: tuple[float, float, float]
    period_s: float
    rt60_s: float
    sources: tuple[SourceSpec, ...]
    robots: tuple[RobotSpec, ...]
    epoch_ns: int = 0

    def scene_time(self, t_ns: int) -> float:
        """Seconds into the scene's loop at wall time ``t_ns``."""
        return ((t_ns - self.epoch_ns) / 1e9) % self.period_s

    def robot(self, robot_id: str) -> RobotSpec:
        for r in self.robots:
            if r.robot_id == robot_id:
                return r
        raise ConfigError(f"robot {robot_id!r} is not in scene {self.name!r}; it has "
                          f"{[r.robot_id for r in self.robots]}")

    def sensor(self, sensor_id: str) -> tuple[RobotSpec, SensorSpec]:
        for r in self.robots:
            for s in r.sensors:
                if s.sensor_id == sensor_id:
                    return r, s
        raise ConfigError(f"sensor {sensor_id!r} is not in scene {self.name!r}; it has "
                          f"{[s.sensor_id for r in self.robots for s in r.sensors]}")

    def sensor_pose(self, sensor_id: str, t_ns: int) -> Pose:
        """True T_world_sensor at wall time ``t_ns``."""
        robot, sensor = self.sensor(sensor_id)
        return robot.pose_at(self.scene_time(t_ns)).compose(sensor.mount)

    def active_sources(self, t_ns: int) -> list[tuple[str, np.ndarray]]:
        """(source id, true position) of every source sounding at ``t_ns``."""
        t_s = self.scene_time(t_ns)
        return [(s.source_id, s.trajectory.position_at(t_s)) for s in self.sources if s.is_active(t_s)]


# The keys each table of a scene file may hold; anything else is a typo and stops the load, named.
_KEYS = {
    "scene": ("name", "room_m", "rt60_s", "period_s", "sources", "robots"),
    "source": ("id", "signal", "active", "position_m", "yaw_deg", "waypoints"),
    "robot": ("id", "sensors", "position_m", "yaw_deg", "waypoints"),
    "sensor": ("id", "array", "sigma_deg", "mount_m", "mount_yaw_deg"),
    "waypoint": ("t_s", "position_m", "yaw_deg"),
}


def load_scene(path: str | Path, epoch_ns: int = 0) -> Scene:
    """Parse a scene file; errors name the file and the offending key.

    A path that does not exist falls back to the packaged scene of that name (``deploy/scenes/x.toml``).
    """
    path = user_path(path)
    data = read_toml(path, "scene file")
    try:
        return _parse_scene(data, path.stem, epoch_ns, path.parent)
    except KeyError as exc:
        raise ConfigError(f"scene file {str(path)!r}: missing key {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"scene file {str(path)!r}: {exc}") from None


def _check_keys(data: Any, kind: str, where: str) -> None:
    """A ``ValueError`` naming an unknown key of table ``where`` (with the nearest known one)."""
    if not isinstance(data, dict):
        raise TypeError(f"{where} must be a table, got {data!r}")
    known = _KEYS[kind]
    for key in data:
        if key not in known:
            near = difflib.get_close_matches(key, known, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise ValueError(f"unknown key {key!r} in {where}; {hint}known keys: {', '.join(known)}")


def _check_tables(data: dict[str, Any]) -> None:
    _check_keys(data, "scene", "the top level")
    for i, s in enumerate(data.get("sources", [])):
        _check_keys(s, "source", f"sources[{i}]")
        for j, w in enumerate(s.get("waypoints", [])):
            _check_keys(w, "waypoint", f"sources[{i}].waypoints[{j}]")
    for i, r in enumerate(data.get("robots", [])):
        _check_keys(r, "robot", f"robots[{i}]")
        for j, w in enumerate(r.get("waypoints", [])):
            _check_keys(w, "waypoint", f"robots[{i}].waypoints[{j}]")
        for j, sensor in enumerate(r.get("sensors", [])):
            _check_keys(sensor, "sensor", f"robots[{i}].sensors[{j}]")


def check_arrays(scene: Scene) -> None:
    """A ``ConfigError`` naming the first sensor whose ``array`` is not a known array.

    Not part of :func:`load_scene`: it imports the DOA package, which the pose agents and clients that read
    scenes do not need; the demo calls it before it starts anything, and a doa-agent names its own array.
    """
    from doanet.common.doa.arrays import ARRAYS

    for r in scene.robots:
        for s in r.sensors:
            if s.array not in ARRAYS:
                raise ConfigError(f"scene {scene.name!r}: sensor {s.sensor_id!r} of robot {r.robot_id!r}: unknown "
                                  f"array {s.array!r}; known arrays: {', '.join(sorted(ARRAYS))}")


def _parse_scene(data: dict[str, Any], default_name: str, epoch_ns: int, folder: Path) -> Scene:
    _check_tables(data)
    room = _vec(data["room_m"], "room_m")
    scene = Scene(
        name=str(data.get("name", default_name)),
        room_m=room,
        period_s=float(data.get("period_s", 60.0)),
        rt60_s=float(data.get("rt60_s", 0.3)),
        sources=tuple(_parse_source(s, folder) for s in data.get("sources", [])),
        robots=tuple(_parse_robot(r) for r in data.get("robots", [])),
        epoch_ns=epoch_ns,
    )
    if scene.period_s <= 0:
        raise ValueError("period_s must be > 0")
    ids = [s.sensor_id for r in scene.robots for s in r.sensors]
    if len(ids) != len(set(ids)):
        raise ValueError(f"sensor ids must be unique, got {ids}")
    return scene


def _parse_trajectory(data: dict[str, Any], what: str) -> Trajectory:
    if "waypoints" in data:
        points = [
            Waypoint(float(w["t_s"]), _vec(w["position_m"], f"{what}.waypoints.position_m"),
                     math.radians(w["yaw_deg"]) if "yaw_deg" in w else None)
            for w in data["waypoints"]
        ]
        if not points or any(b.t_s < a.t_s for a, b in itertools.pairwise(points)):
            raise ValueError(f"{what}.waypoints must be non-empty and ordered by t_s")
        return Trajectory(tuple(points))
    if "position_m" in data:
        yaw = math.radians(data["yaw_deg"]) if "yaw_deg" in data else 0.0
        return Trajectory((Waypoint(0.0, _vec(data["position_m"], f"{what}.position_m"), yaw),))
    raise KeyError(f"{what} needs position_m or waypoints")


def _parse_robot(data: dict[str, Any]) -> RobotSpec:
    robot_id = _ident(data["id"], "robots.id")
    sensors = tuple(
        SensorSpec(
            sensor_id=_ident(s["id"], "robots.sensors.id"),
            array=str(s.get("array", "kinect")),
            sigma_rad=math.radians(float(s.get("sigma_deg", 5.0))),
            mount=Pose.from_xy_yaw(*_vec(s.get("mount_m", [0.0, 0.0, 0.0]), "mount_m")[:2],
                                   math.radians(float(s.get("mount_yaw_deg", 0.0))),
                                   _vec(s.get("mount_m", [0.0, 0.0, 0.0]), "mount_m")[2]),
        )
        for s in data.get("sensors", [{"id": robot_id}])
    )
    return RobotSpec(robot_id, _parse_trajectory(data, f"robot {robot_id}"), sensors)


def _parse_source(data: dict[str, Any], folder: Path) -> SourceSpec:
    source_id = _ident(data["id"], "sources.id")
    active = tuple((float(a), float(b)) for a, b in data.get("active", []))
    return SourceSpec(source_id, _parse_trajectory(data, f"source {source_id}"), active,
                      _signal(str(data.get("signal", "noise")), folder, source_id))


def _signal(value: str, folder: Path, source_id: str) -> str:
    """A generated kind as it is; an audio file as its absolute path, which must exist."""
    if value in SIGNAL_KINDS:
        return value
    if Path(value).suffix.lower() not in AUDIO_SUFFIXES:
        raise ValueError(f"sources.signal of {source_id!r} is {value!r}: give one of {', '.join(SIGNAL_KINDS)} "
                         f"or a {'/'.join(AUDIO_SUFFIXES)} file")
    path = (folder / value).resolve()
    if not path.is_file():
        raise ValueError(f"sources.signal of {source_id!r}: audio file {str(path)!r} does not exist")
    return str(path)


def _vec(value: Any, name: str) -> tuple[float, float, float]:
    v = [float(x) for x in value]
    if len(v) == 2:
        v.append(0.0)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{name} must be 2 or 3 finite numbers, got {value!r}")
    return (v[0], v[1], v[2])


def _ident(value: Any, name: str) -> str:
    if not isinstance(value, str) or not is_valid_id(value):
        raise ValueError(f"{name} {value!r} is not a valid id")
    return value
