"""``doanet watch``: prints a site's source estimates as a live table.

With ``--scene`` it also shows the true position of the nearest sounding
source and the error, and ends with a summary (count, mean/median/max error,
latency, the track ids seen on each source, ghost estimates), which is what
``make demo`` shows.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.counters import Counters
from doanet.common.messages import SourceEstimates
from doanet.common.scene import Scene, load_scene
from doanet.services.clients.config import WatchConfig
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.watch")
GHOST_M = 1.0  # an estimate farther than this from every sounding source is a ghost (summary)


@dataclass
class Tally:
    """Errors and latencies of the estimates seen so far."""

    errors_m: list[float] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    count: int = 0
    sensors: set[str] = field(default_factory=set)
    tracks: dict[str, set[int]] = field(default_factory=dict)
    ghosts: int = 0
    coasting: int = 0

    def add_truth(self, source_id: str, track_id: int, error_m: float) -> None:
        """One estimate against its nearest sounding source; farther than ``GHOST_M`` it is a ghost."""
        self.errors_m.append(error_m)
        if error_m > GHOST_M:
            self.ghosts += 1
        else:
            self.tracks.setdefault(source_id, set()).add(track_id)

    def summary(self) -> dict[str, float | int | dict[str, list[int]] | None]:
        def stat(values: list[float], fn: str) -> float | None:
            return round(float(getattr(np, fn)(values)), 4) if values else None

        return {
            "estimates": self.count, "sensors": len(self.sensors),
            "mean_error_m": stat(self.errors_m, "mean"), "median_error_m": stat(self.errors_m, "median"),
            "latency_p50_ms": stat(self.latencies_ms, "median"),
            "latency_p95_ms": round(float(np.percentile(self.latencies_ms, 95)), 2) if self.latencies_ms else None,
            "max_error_m": stat(self.errors_m, "max"), "coasting": self.coasting,
            "tracks_per_source": {k: sorted(v) for k, v in sorted(self.tracks.items())}, "ghost_estimates": self.ghosts,
        }


class Table:
    """Formats estimates (and their errors against the scene) as table rows; heights too for 3-D estimates.

    The header is printed with the first row, once the estimates' dimension is known.
    """

    def __init__(self, scene: Scene | None, out: TextIO) -> None:
        self.scene = scene
        self.out = out
        self.tally = Tally()
        self._header_dims = 0

    @staticmethod
    def header(dims: int) -> str:
        z, true_z = (f" {'z_m':>6}", f" {'true_z':>6}") if dims == 3 else ("", "")
        return (f"{'time':>12} {'track':>16} {'x_m':>6} {'y_m':>6}{z} {'sd_m':>5} {'n':>2} "
                f"{'true_x':>6} {'true_y':>6}{true_z} {'err_m':>6} {'lat_ms':>6}")

    def add(self, msg: SourceEstimates, t_recv_ns: int) -> None:
        latency_ms = (t_recv_ns - msg.t_ns) / 1e6
        truths = self.scene.active_sources(msg.t_ns) if self.scene else []
        dims = msg.dims
        if msg.sources and dims != self._header_dims:
            print(self.header(dims), file=self.out, flush=True)
            self._header_dims = dims
        for src in msg.sources:
            p = np.asarray(src.position_m)
            sd = math.sqrt(max(0.0, (src.covariance_m2[0] + src.covariance_m2[4]) / 2))
            z = f" {p[2]:6.2f}" if dims == 3 else ""
            row = f"{time.strftime('%H:%M:%S', time.localtime(msg.t_ns / 1e9))}.{msg.t_ns // 1_000_000 % 1000:03d}" \
                  f" {src.track_id:>16} {p[0]:6.2f} {p[1]:6.2f}{z} {sd:5.2f} {src.n_sensors:>2}"
            self.tally.count += 1
            self.tally.latencies_ms.append(latency_ms)
            self.tally.sensors.update(src.sensor_ids)
            self.tally.coasting += src.coasting
            if truths:
                source_id, truth = min(truths, key=lambda t: float(np.linalg.norm(t[1][:dims] - p[:dims])))
                err = float(np.linalg.norm(truth[:dims] - p[:dims]))
                self.tally.add_truth(source_id, src.track_id, err)
                true_z = f" {truth[2]:6.2f}" if dims == 3 else ""
                row += f" {truth[0]:6.2f} {truth[1]:6.2f}{true_z} {err:6.2f}"
            else:
                row += f" {'-':>6}" * (4 if dims == 3 else 3)  # no truth: true_x, true_y[, true_z], err_m
            print(f"{row} {latency_ms:6.1f}", file=self.out, flush=True)

    def print_summary(self) -> dict[str, float | int | dict[str, list[int]] | None]:
        s = self.tally.summary()
        print("\nsummary: " + ", ".join(f"{k}={v}" for k, v in s.items()), file=self.out, flush=True)
        return s


def run(session: object, cfg: WatchConfig, stop: threading.Event, out: TextIO = sys.stdout,
        scene: Scene | None = None) -> Table:
    """Print every estimate ``cfg.site`` publishes until ``stop`` or ``cfg.duration_s``; ``scene`` (loaded
    before connecting, so a bad scene file stops start-up) gives the truth to score against."""
    if scene is None and cfg.scene:
        scene = load_scene(cfg.scene, cfg.scene_epoch_ns)
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "watch", inbox)  # type: ignore[arg-type]
    inbox.subscribe(session, keys.sources(cfg.site), "sources")  # type: ignore[arg-type]
    table = Table(scene, out)
    print(f"watching {keys.sources(cfg.site)}", file=out, flush=True)
    deadline = time.monotonic() + cfg.duration_s if cfg.duration_s else math.inf
    try:
        while not stop.is_set() and time.monotonic() < deadline:
            envelope = inbox.get(0.1)
            if envelope is None:
                continue
            if envelope.query is not None:
                presence.reply(envelope, counters.snapshot)
                continue
            try:
                table.add(decode(envelope.payload, SourceEstimates), envelope.t_recv_ns)
            except DecodeError as exc:
                counters.reject(exc.reason, envelope.key, exc.detail)
    finally:
        presence.close()
        inbox.close()
    return table


def main(cfg: WatchConfig) -> int:
    scene = load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None  # a bad file: before connecting
    table = serve(cfg, lambda session, cfg, stop: run(session, cfg, stop, scene=scene))
    summary = table.print_summary()
    if cfg.summary_json:
        with open(cfg.summary_json, "w") as fh:
            json.dump(summary, fh, indent=2)
    return 0 if table.tally.count or not cfg.duration_s else 1

