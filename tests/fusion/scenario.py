"""A small multi-source scenario driver for the fusion core: bearings with noise, misses and clutter.

Static sensors, sources on straight lines (bouncing off nothing: the paths are chosen to stay inside), DOA
frames at a fixed rate pushed through ``Fusion`` exactly as the service does (poses, DOAs, poll). OSPA
(c, p = 2) and identity statistics come with it, so tests state what "tracked" means in numbers.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from doanet.common.counters import Counters
from doanet.common.geometry import Pose, world_point_to_bearing, wrap_angle
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.services.fusion.core import Fusion, FusionSettings

MS = 1_000_000
T0_NS = 1_000_000_000_000


@dataclass(frozen=True)
class Scenario:
    """Sensors (poses), sources (start (3,), velocity (3,)), bearing model and clutter."""

    sensors: dict[str, Pose]
    starts: Sequence[Sequence[float]]
    velocities: Sequence[Sequence[float]]
    sigma_deg: float = 3.0
    pd: float = 0.9
    clutter_per_scan: float = 0.5
    duration_s: float = 10.0
    rate_hz: float = 10.0
    linear: bool = False
    dims: int = 2
    silent_s: tuple[float, float] = (0.0, 0.0)
    ambiguity: str = "none"
    settings: dict[str, object] = field(default_factory=dict)

    def truth(self, t_s: float) -> np.ndarray:
        return np.asarray(self.starts, dtype=float) + t_s * np.asarray(self.velocities, dtype=float)


def ring(n: int, width_m: float = 11.0, depth_m: float = 9.0, heights_m: Sequence[float] = (1.0,)) -> dict[str, Pose]:
    """``n`` sensors on an ellipse around the area's centre, each facing it (heights taken in turn)."""
    out = {}
    for k in range(n):
        a = 2 * math.pi * k / n + 0.3
        x, y = width_m / 2 * (1 + 0.95 * math.cos(a)), depth_m / 2 * (1 + 0.95 * math.sin(a))
        out[f"s{k}"] = Pose.from_xy_yaw(x, y, a + math.pi, heights_m[k % len(heights_m)])
    return out


def facing(points: Sequence[tuple[float, float]], centre: tuple[float, float],
           height_m: float = 1.0) -> dict[str, Pose]:
    """Sensors at ``points``, each facing ``centre``."""
    return {f"s{k}": Pose.from_xy_yaw(x, y, math.atan2(centre[1] - y, centre[0] - x), height_m)
            for k, (x, y) in enumerate(points)}


def _frame(sc: Scenario, sensor: str, pose: Pose, truth: np.ndarray, t_ns: int, k: int,
           rng: np.random.Generator) -> DoaFrame:
    sigma = math.radians(sc.sigma_deg)
    dets = []
    silent = sc.silent_s[0] <= k / sc.rate_hz < sc.silent_s[1]
    for p in truth:
        if silent or rng.random() >= sc.pd:
            continue
        az, el, _ = world_point_to_bearing(pose, p)
        az = float(wrap_angle(az + rng.normal(0, sigma)))
        if sc.linear:
            az = float(wrap_angle(math.pi - az)) if abs(az) > math.pi / 2 else az
        el += rng.normal(0, sigma)
        if sc.ambiguity == "mirror" and rng.random() < 0.5:
            el = -el  # a horizontal planar array: up and down look the same, it reports either
        dets.append(Detection(az, el if sc.dims == 3 else None))
    for _ in range(rng.poisson(sc.clutter_per_scan)):
        span = math.pi / 2 if sc.linear else math.pi
        dets.append(Detection(float(rng.uniform(-span, span)), float(rng.uniform(-0.5, 0.5)) if sc.dims == 3 else None))
    order = rng.permutation(len(dets))
    if sc.ambiguity == "mirror":
        return DoaFrame(sensor, k, t_ns, tuple(dets[i] for i in order), sigma, "mirror", (0.0, 0.0, 1.0))
    return DoaFrame(sensor, k, t_ns, tuple(dets[i] for i in order), sigma, "front_back" if sc.linear else "none")


def run(sc: Scenario, seed: int) -> tuple[list[SourceEstimates], list[np.ndarray], Fusion]:
    """Every estimate message the fusion published, the truth at its time, and the fusion."""
    rng = np.random.default_rng(seed)
    fusion = Fusion(FusionSettings("lab", dims=sc.dims, **sc.settings),  # type: ignore[arg-type]
                    Counters(logging.getLogger("scenario")))
    out = []
    period_ns = int(1e9 / sc.rate_hz)
    for k in range(int(sc.duration_s * sc.rate_hz)):
        t_ns = T0_NS + k * period_ns
        truth = sc.truth(k / sc.rate_hz)
        for name, pose in sc.sensors.items():
            fusion.on_pose(SensorPose(name, k, t_ns, pose.position_m, pose.orientation_xyzw, 0.0, 0.0, "static"))
        for name, pose in sc.sensors.items():
            fusion.on_doa(_frame(sc, name, pose, truth, t_ns + int(rng.uniform(0, 5 * MS)), k, rng), t_ns)
        out += [e.estimates for e in fusion.poll(None)]
    out += [e.estimates for e in fusion.flush()]
    truths = [sc.truth((m.t_ns - T0_NS) / 1e9) for m in out]
    return out, truths, fusion


def ospa(estimates: np.ndarray, truth: np.ndarray, c: float = 2.0, p: float = 2.0) -> float:
    """OSPA distance between two point sets (n, d) and (m, d)."""
    n, m = len(estimates), len(truth)
    if n == 0 and m == 0:
        return 0.0
    if n == 0 or m == 0:
        return c
    dist = np.minimum(np.linalg.norm(estimates[:, None, :] - truth[None, :, :], axis=-1), c) ** p
    rows, cols = linear_sum_assignment(dist)
    total = dist[rows, cols].sum() + c**p * abs(n - m)
    return float((total / max(n, m)) ** (1 / p))


@dataclass(frozen=True)
class Summary:
    ospa: float
    track_ids: int
    id_switches: int
    false_estimates: int


def summarize(out: list[SourceEstimates], truths: list[np.ndarray], dims: int, skip_s: float = 1.0,
              false_m: float = 1.0) -> Summary:
    """Mean OSPA after ``skip_s``, distinct ids, id switches (a source's nearest track changing), far estimates."""
    values, last_id, switches, false, ids = [], {}, 0, 0, set()
    t_start = out[0].t_ns if out else 0
    for msg, truth in zip(out, truths, strict=True):
        if (msg.t_ns - t_start) / 1e9 < skip_s:
            continue
        est = np.array([s.position_m[:dims] for s in msg.sources]).reshape(-1, dims)
        values.append(ospa(est, truth[:, :dims]))
        ids.update(s.track_id for s in msg.sources)
        dist = np.linalg.norm(est[:, None, :] - truth[None, :, :dims], axis=-1)
        matched = set()
        for i, j in zip(*linear_sum_assignment(np.minimum(dist, 1e6)), strict=True):
            if dist[i, j] <= false_m:  # CLEAR-MOT style: a truth's matched track changing is a switch
                matched.add(i)
                tid = msg.sources[i].track_id
                switches += int(j in last_id and last_id[j] != tid)
                last_id[j] = tid
        false += len(msg.sources) - len(matched)
    return Summary(float(np.mean(values)) if values else math.inf, len(ids), switches, false)
