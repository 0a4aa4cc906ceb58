"""SLAM poses: an external stream on zenoh, or the replay of a TUM RGB-D trajectory file.

**Stream** (``keys.slam(site, robot_id)`` = ``doanet/{site}/slam/{robot_id}``): each sample is a
``SensorPose`` (same codec as ``pose/*``) whose ``sensor_id`` is the robot id and whose pose is
``T_world_ref`` — the SLAM system's tracked frame (the robot base, or the camera's optical frame for a
visual SLAM) in the world/map frame — stamped with the capture time ``t_ns`` of the data it was computed
from. ``position_sigma_m`` / ``yaw_sigma_rad`` are used when present. It is what ``doanet ros2 --pose-in
odom|pose|tf`` publishes from a ROS 2 ``Odometry``, ``PoseWithCovarianceStamped`` or ``/tf`` (map -> base_link).

**TUM file** (the format SLAM benchmarks write): one pose per line, ``timestamp tx ty tz qx qy qz qw``
(seconds, metres, unit quaternion of the tracked frame in the world), ``#`` starts a comment.

Both sources publish each measured pose once, never a pose stamped later than the tick (no
extrapolation), and go quiet (saying so) when the stream stops or the file ends.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path

import numpy as np

from doanet.common.geometry import Pose
from doanet.common.messages import SensorPose
from doanet.services.pose_agent.chain import chain
from doanet.services.pose_agent.sources import MeasuredPose

log = logging.getLogger("doanet.pose_agent.slam")


@dataclass(frozen=True)
class StampedPose:
    t_ns: int
    pose: Pose  # T_world_ref


def load_tum(path: str | Path) -> list[StampedPose]:
    """Parse a TUM RGB-D trajectory; ``ValueError`` names the file and line of anything malformed."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise ValueError(f"TUM trajectory {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"TUM trajectory {str(path)!r} cannot be read: {exc}") from None
    out: list[StampedPose] = []
    for number, line in enumerate(lines, start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        out.append(_tum_line(text.replace(",", " ").split(), f"{path}:{number}"))
    if not out:
        raise ValueError(f"TUM trajectory {str(path)!r} has no poses")
    if any(b.t_ns < a.t_ns for a, b in itertools.pairwise(out)):
        raise ValueError(f"TUM trajectory {str(path)!r}: timestamps must not decrease")
    return out


def _tum_line(fields: list[str], where: str) -> StampedPose:
    if len(fields) != 8:
        raise ValueError(f"{where}: expected 8 values 'timestamp tx ty tz qx qy qz qw', got {len(fields)}")
    try:
        v = [float(x) for x in fields]
        t_ns = int(Decimal(fields[0]) * 1_000_000_000)  # exact: a float loses the microseconds of epoch stamps
    except (ValueError, InvalidOperation):
        raise ValueError(f"{where}: not all values are numbers: {' '.join(fields)!r}") from None
    quat = np.asarray(v[4:])
    norm = float(np.linalg.norm(quat))
    if not all(math.isfinite(x) for x in v) or norm < 1e-6:
        raise ValueError(f"{where}: non-finite values or a zero quaternion")
    q = quat / norm
    return StampedPose(t_ns, Pose((v[1], v[2], v[3]), (q[0], q[1], q[2], q[3])))


class TumReplaySource:
    """Replays a trajectory: sample k is due at ``start_ns + (t_k - t_0) / speed`` of wall time.

    With ``rebase`` the published stamp is that due time (the trajectory happens *now*); without, the file's
    own stamps are published (to pair with recordings made at the same time).
    """

    kind = "slam"

    def __init__(self, trajectory: list[StampedPose], extrinsics: dict[str, Pose], start_ns: int,
                 position_sigma_m: float, yaw_sigma_rad: float, speed: float = 1.0, loop: bool = False,
                 rebase: bool = True) -> None:
        self._traj = trajectory
        self._extrinsics = extrinsics
        self._start_ns = start_ns
        self._sigmas = (position_sigma_m, yaw_sigma_rad)
        self._speed = speed
        self._loop = loop
        self._rebase = rebase
        self._next = 0
        self._lap = 0
        self.ended = False

    def poses(self, t_ns: int) -> list[MeasuredPose]:
        out: list[MeasuredPose] = []
        while not self.ended:
            due = self._due_ns(self._next)
            if due > t_ns:
                break
            sample = self._traj[self._next]
            stamp = due if self._rebase else sample.t_ns
            out += chain(stamp, sample.pose, self._extrinsics, *self._sigmas)
            self._advance()
        return out

    def _due_ns(self, k: int) -> int:
        span = self._traj[-1].t_ns - self._traj[0].t_ns
        period = span + (self._traj[1].t_ns - self._traj[0].t_ns if len(self._traj) > 1 else 10**9)
        offset = self._traj[k].t_ns - self._traj[0].t_ns + self._lap * period
        return self._start_ns + int(offset / self._speed)

    def _advance(self) -> None:
        self._next += 1
        if self._next < len(self._traj):
            return
        if self._loop:
            self._next, self._lap = 0, self._lap + 1
        else:
            self.ended = True
            log.warning("TUM trajectory ended after %d poses: not publishing any more", len(self._traj))


class SlamStreamSource:
    """Poses pushed from ``doanet/{site}/slam/{robot_id}``, each published once, never ahead of the tick."""

    kind = "slam"

    def __init__(self, extrinsics: dict[str, Pose], default_position_sigma_m: float,
                 default_yaw_sigma_rad: float, timeout_s: float) -> None:
        self._extrinsics = extrinsics
        self._defaults = (default_position_sigma_m, default_yaw_sigma_rad)
        self._timeout_ns = int(timeout_s * 1e9)
        self._pending: list[SensorPose] = []
        self._last_t_ns: int | None = None
        self._last_recv_ns: int | None = None
        self.lost = True

    def push(self, msg: SensorPose, t_recv_ns: int) -> bool:
        """Queue one SLAM pose; an older stamp than the last one accepted is refused (returns False)."""
        if self._last_t_ns is not None and msg.t_ns <= self._last_t_ns:
            return False
        self._last_t_ns, self._last_recv_ns = msg.t_ns, t_recv_ns
        self._pending.append(msg)
        return True

    def poses(self, t_ns: int) -> list[MeasuredPose]:
        due = [m for m in self._pending if m.t_ns <= t_ns]
        self._pending = [m for m in self._pending if m.t_ns > t_ns]
        self._check_alive(t_ns, bool(due))
        out: list[MeasuredPose] = []
        for m in due:
            pos_sigma = m.position_sigma_m if m.position_sigma_m is not None else self._defaults[0]
            yaw_sigma = m.yaw_sigma_rad if m.yaw_sigma_rad is not None else self._defaults[1]
            out += chain(m.t_ns, Pose(m.position_m, m.orientation_xyzw), self._extrinsics, pos_sigma, yaw_sigma)
        return out

    def _check_alive(self, t_ns: int, got: bool) -> None:
        if got:
            if self.lost:
                log.info("SLAM stream: receiving poses")
            self.lost = False
        elif not self.lost and (self._last_recv_ns is None or t_ns - self._last_recv_ns > self._timeout_ns):
            log.warning("SLAM stream lost: no pose for %.1f s; not publishing until it resumes",
                        self._timeout_ns / 1e9)
            self.lost = True
