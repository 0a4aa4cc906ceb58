"""Pairs of (DOA, checkerboard pose) for the accuracy test of thesis 6.2, and their angle errors.

A ``DoaFrame`` is paired with the sensor's pose *at the frame's time*: the pose messages just before and
just after it, interpolated (never extrapolated), if they are at most ``max_gap_ns`` apart. A frame that
arrives before its later pose waits; one that can no longer be bracketed is dropped and counted. Of a
frame's detections, the strongest (highest ``power_db``) is the speaker's. Pure: no zenoh.
"""

from __future__ import annotations

import bisect
import json
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from doanet.common.calibration import plane_normal_error
from doanet.common.geometry import Pose, interpolate_pose
from doanet.common.messages import DoaFrame, SensorPose


@dataclass(frozen=True)
class Pair:
    """One DOA ``azimuth_rad`` of ``sensor_id`` at ``t_ns`` and the sensor's ``T_world_sensor`` then."""

    t_ns: int
    sensor_id: str
    azimuth_rad: float
    pose: Pose

    def to_json(self) -> str:
        return json.dumps({"t_ns": self.t_ns, "sensor_id": self.sensor_id, "azimuth_rad": self.azimuth_rad,
                           "position_m": self.pose.position_m, "orientation_xyzw": self.pose.orientation_xyzw})


class Pairer:
    """Collects poses and DOA frames of one sensor and emits ``Pair`` s as they become complete."""

    def __init__(self, sensor_id: str, max_gap_ns: int) -> None:
        self.sensor_id = sensor_id
        self._max_gap_ns = max_gap_ns
        self._times: list[int] = []
        self._poses: list[Pose] = []
        self._waiting: list[tuple[int, float]] = []
        self.pairs: list[Pair] = []
        self.dropped: Counter[str] = Counter()

    def add_pose(self, msg: SensorPose) -> None:
        if msg.sensor_id != self.sensor_id:
            return
        k = bisect.bisect_left(self._times, msg.t_ns)
        if k < len(self._times) and self._times[k] == msg.t_ns:
            return
        self._times.insert(k, msg.t_ns)
        self._poses.insert(k, Pose(msg.position_m, msg.orientation_xyzw))
        self._resolve()

    def add_doa(self, frame: DoaFrame) -> None:
        if frame.sensor_id != self.sensor_id:
            return
        if not frame.detections:
            self.dropped["no_detection"] += 1
            return
        best = max(frame.detections, key=lambda d: d.power_db)
        self._waiting.append((frame.t_ns, best.azimuth_rad))
        self._resolve()

    def finish(self) -> None:
        """End of input: frames still waiting for a later pose are dropped as ``no_pose_after``."""
        self.dropped["no_pose_after"] += len(self._waiting)
        self._waiting = []

    def _resolve(self) -> None:
        still = []
        for t_ns, az in self._waiting:
            pose, verdict = self._pose_at(t_ns)
            if pose is not None:
                self.pairs.append(Pair(t_ns, self.sensor_id, az, pose))
            elif verdict == "wait":
                still.append((t_ns, az))
            else:
                self.dropped[verdict] += 1
        self._waiting = still

    def _pose_at(self, t_ns: int) -> tuple[Pose | None, str]:
        k = bisect.bisect_left(self._times, t_ns)
        if k < len(self._times) and self._times[k] == t_ns:
            return self._poses[k], "ok"
        if k == len(self._times):
            return None, "wait"  # no later pose yet
        if k == 0:
            return None, "no_pose_before"
        t0, t1 = self._times[k - 1], self._times[k]
        if t1 - t0 > self._max_gap_ns:
            return None, "pose_gap"  # board lost around this DOA: no measured pose to interpolate
        return interpolate_pose(t0, self._poses[k - 1], t1, self._poses[k], t_ns), "ok"


def speaker_in_sensor(pairs: list[Pair], speaker_world_m: tuple[float, float, float]) -> np.ndarray:
    """CB_SPK (n, 3) in each pair's sensor frame, metres."""
    return np.array([p.pose.inverse().transform_points(speaker_world_m) for p in pairs]).reshape(-1, 3)


def pair_errors(pairs: list[Pair], speaker_world_m: tuple[float, float, float]) -> np.ndarray:
    """Signed e_phi (n,) of eq. 6.1 for every pair, rad."""
    if not pairs:
        return np.zeros(0)
    return plane_normal_error([p.azimuth_rad for p in pairs], speaker_in_sensor(pairs, speaker_world_m))


def front_mask(pairs: list[Pair], speaker_world_m: tuple[float, float, float]) -> np.ndarray:
    """Pairs whose speaker is in the sensor's front half-plane (the only one a linear array reports)."""
    spk = speaker_in_sensor(pairs, speaker_world_m)
    return np.asarray(np.abs(np.arctan2(spk[:, 1], spk[:, 0])) <= math.pi / 2) if len(pairs) else np.zeros(0, bool)


def save_pairs(pairs: list[Pair], path: str | Path) -> None:
    Path(path).write_text("".join(p.to_json() + "\n" for p in pairs))


def load_pairs(path: str | Path) -> list[Pair]:
    """Pairs from a JSON-lines file written by :func:`save_pairs`; ``ValueError`` names the bad line."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise ValueError(f"pairs file {str(path)!r} does not exist") from None
    out = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            pos, quat = [float(x) for x in d["position_m"]], [float(x) for x in d["orientation_xyzw"]]
            if len(pos) != 3 or len(quat) != 4:
                raise ValueError("position_m needs 3 numbers and orientation_xyzw 4")
            pose = Pose((pos[0], pos[1], pos[2]), (quat[0], quat[1], quat[2], quat[3]))
            out.append(Pair(int(d["t_ns"]), str(d["sensor_id"]), float(d["azimuth_rad"]), pose))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}:{number}: not a pair ({type(exc).__name__}: {exc})") from None
    return out
