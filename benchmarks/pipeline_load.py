"""The load half of the pipeline benchmark: a real router, N emulated bearings sensors, the fusion, a subscriber.

Sensors are emulated by a few publisher processes (``spawn``: zenoh breaks after ``fork``), each owning a
share of the sensors: at every block of the shared rate grid it publishes one ``DoaFrame`` per sensor
(the true bearing of the source plus Gaussian noise, as ``services/doa_agent/bearings.py`` makes them,
stamped with the block time) and, once a second, each sensor's static ``SensorPose``, and notes when it
put the last DOA of every block. The benchmark process subscribes to the estimates and, for the raw
hop, to the DOAs of a sample of the sensors (all of them would load the two shared cores twice).
"""

from __future__ import annotations

import math
import multiprocessing as mp
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import zenoh

from doanet.common import keys
from doanet.common.codec import decode, encode
from doanet.common.config import ServiceConfig
from doanet.common.geometry import Pose
from doanet.common.messages import Detection, DoaFrame, SensorPose, SourceEstimates
from doanet.common.zenoh_session import open_session

SITE = "bench"


@dataclass(frozen=True)
class Layout:
    """Where the sensors and the source are: a square site of ``side_m``, seeded."""

    n_sensors: int
    side_m: float = 20.0
    sigma_rad: float = math.radians(3.0)
    seed: int = 7

    def sensors(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        return rng.uniform(0, self.side_m, (self.n_sensors, 2)), rng.uniform(-math.pi, math.pi, self.n_sensors)

    def source(self) -> np.ndarray:
        return np.array([0.45 * self.side_m, 0.55 * self.side_m])


def sensor_id(i: int) -> str:
    return f"s{i:04d}"


def encoded_blocks(layout: Layout, share: list[int], rate_hz: float, start_ns: int,
                   stop_ns: int) -> list[tuple[int, list[bytes], list[bytes]]]:
    """Per block of the grid: its time, its DOA payloads (one per sensor of ``share``) and, once a second,
    its pose payloads. Made before the run: a real sensor encodes on its own CPU, not on the two cores the
    router and the fusion share here."""
    positions, yaws = layout.sensors()
    src = layout.source()
    rng = np.random.default_rng(share[0] if share else 0)
    period = int(1e9 / rate_hz)
    out = []
    k = 0
    while (t := start_ns + k * period) < stop_ns:
        poses = []
        if k % max(1, round(rate_hz)) == 0:
            for i in share:
                p = Pose.from_xy_yaw(positions[i, 0], positions[i, 1], yaws[i])
                poses.append(encode(SensorPose(sensor_id(i), k, t, p.position_m, p.orientation_xyzw, 0.0, 0.0,
                                               "static")))
        d = src - positions[share]
        az = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaws[share] + rng.normal(0, layout.sigma_rad,
                                                                                            len(share)))))
        doas = [encode(DoaFrame(sensor_id(i), k, t, (Detection(float(az[j]), None, 60.0, 1.0),), layout.sigma_rad))
                for j, i in enumerate(share)]
        out.append((t, doas, poses))
        k += 1
    return out


def publish(endpoint: str, layout: Layout, share: list[int], rate_hz: float, start_ns: int,
            stop_ns: int) -> tuple[int, dict[int, int]]:
    """One publisher process: DOAs of its ``share`` of sensors at ``rate_hz`` on the grid from ``start_ns``.

    Returns the number of DOAs sent and, per block time, when its last DOA of that block was put (ns).
    """
    blocks = encoded_blocks(layout, share, rate_hz, start_ns, stop_ns)
    with open_session(ServiceConfig(connect=(endpoint,))) as session:
        doa_pubs = [session.declare_publisher(keys.doa(SITE, sensor_id(i)),
                                              congestion_control=zenoh.CongestionControl.BLOCK) for i in share]
        pose_pubs = [session.declare_publisher(keys.pose(SITE, sensor_id(i))) for i in share]
        sent, last_put = 0, {}
        for t, doas, poses in blocks:
            time.sleep(max(0.0, (t - time.time_ns()) / 1e9))
            for pub, payload in zip(pose_pubs if poses else [], poses, strict=True):
                pub.put(payload)
            for pub, payload in zip(doa_pubs, doas, strict=True):
                pub.put(payload)
            last_put[t] = time.time_ns()
            sent += len(doas)
        for pub in [*doa_pubs, *pose_pubs]:
            pub.undeclare()
    return sent, last_put


@dataclass
class Arrivals:
    """What the benchmark saw: when each block's last DOA was put, the probed DOAs' hops, estimates' arrivals."""

    last_put: dict[int, int] = field(default_factory=dict)
    received: int = 0
    hops_ns: list[int] = field(default_factory=list)
    estimates: list[tuple[SourceEstimates, int]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_doa(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        frame = decode(sample.payload.to_bytes(), DoaFrame)
        with self.lock:
            self.received += 1
            self.hops_ns.append(now - frame.t_ns)

    def on_estimate(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        with self.lock:
            self.estimates.append((decode(sample.payload.to_bytes(), SourceEstimates), now))


def run_publishers(endpoint: str, layout: Layout, processes: int, rate_hz: float, start_ns: int,
                   duration_s: float, arrivals: Arrivals, probe_every: int) -> int:
    """Start the publisher processes (spawned) and wait for them; returns the number of DOAs they sent."""
    ctx = mp.get_context("spawn")
    shares = [sorted(range(p, layout.n_sensors, processes), key=lambda i: (i % probe_every != 0, i))
              for p in range(processes)]  # probed sensors first in every block: their hop is not queued
    with ctx.Pool(processes) as pool:
        results = [pool.apply_async(publish, (endpoint, layout, share, rate_hz, start_ns,
                                              start_ns + int(duration_s * 1e9))) for share in shares]
        sent = 0
        for r in results:
            n, last_put = r.get(timeout=duration_s + 120)
            sent += n
            for t, put_ns in last_put.items():
                arrivals.last_put[t] = max(put_ns, arrivals.last_put.get(t, 0))
        return sent


def percentiles_ms(values_ns: list[int] | np.ndarray) -> dict[str, float]:
    v = np.asarray(values_ns, dtype=float) / 1e6
    if not len(v):
        return {"n": 0}
    p50, p90, p99 = np.percentile(v, [50, 90, 99])
    return {"n": len(v), "p50": round(float(p50), 3), "p90": round(float(p90), 3), "p99": round(float(p99), 3),
            "max": round(float(v.max()), 3)}


def pipeline_latencies(arrivals: Arrivals, skip_before_ns: int) -> tuple[list[int], int]:
    """Per estimate: its arrival minus the put of the last DOA of its group; and how many had no such block."""
    out, missing = [], 0
    with arrivals.lock:
        for est, t_recv in arrivals.estimates:
            if est.t_ns < skip_before_ns:
                continue
            put_ns = arrivals.last_put.get(est.t_ns)
            if put_ns is None:
                missing += 1
                continue
            out.append(t_recv - put_ns)
    return out, missing

