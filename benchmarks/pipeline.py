"""End-to-end pipeline benchmark on real zenoh: throughput with nothing lost, latency against the raw hop.

A router and the fusion run as their real ``doanet`` processes; N emulated bearings sensors publish at
``--rate`` from ``--publishers`` spawned processes (see :mod:`benchmarks.pipeline_load`); this process
subscribes to the DOAs and the estimates. Reported, for the sustained part of the run:

* DOA messages/s offered, received by the fusion (its ``doas`` counter) and lost (none, for the target);
* pipeline latency: an estimate's arrival at this subscriber minus the moment the last DOA of its group
  was put by its publisher (so two zenoh hops through the router plus the fusion), p50/p99, against
  the grouping window;
* the raw zenoh hop (block time stamp -> router -> subscriber) measured in the same run on sampled sensors,
  and how far behind its block time each publisher put a block's last DOA (``publisher_behind_ms``: when
  the load generator itself cannot keep up on a busy machine, every latency includes that lag);
* a robot moving at 1 m/s with 30 Hz poses against the static case (:mod:`benchmarks.pipeline_motion`).

Targets: 500 sensors x 10 DOAs/s with zero loss; p99 latency within 5 ms beyond the window; moving <= 1.10x.

    python -m benchmarks.pipeline [--sensors 500] [--rate 10] [--duration 20] [--publishers 4] [--no-motion]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from benchmarks.pipeline_load import (
    SITE,
    Arrivals,
    Layout,
    percentiles_ms,
    pipeline_latencies,
    run_publishers,
    sensor_id,
)
from benchmarks.pipeline_motion import compare
from benchmarks.provenance import stamp
from doanet.common import keys
from doanet.common.config import ServiceConfig
from doanet.common.zenoh_session import open_session
from doanet.services.clients.status import query_status
from doanet.services.sim.launcher import ProcessGroup, ProcessSpec

RESULTS = Path(__file__).resolve().parent / "results"
WINDOW_S = 0.06
WARMUP_S = 2.0
PROBE_EVERY = 25  # the raw hop is measured on every 25th sensor's DOAs


def fusion_env(endpoint: str, n_sensors: int = 64) -> dict[str, str]:
    """Default fusion settings, but static 1 Hz poses need a pose tolerance above a second, and a site of
    ``n_sensors`` needs the per-site sensor cap (64 by default, against floods of fake ids) raised above it:
    a site at its cap counts as full and listens to its known sensors one subscription each (subscriptions.py).
    Every emulated sensor stamps with this host's clock, so no clock is off: on a busy machine one publisher
    process falls behind another by hundreds of ms, which the clock check (clocks.py) would take for clock
    offsets, shift those sensors' stamps and refuse some. The deadband and bound are raised out of its way."""
    return {"DOANET_SITE": SITE, "DOANET_CONNECT": endpoint, "DOANET_WINDOW_S": str(WINDOW_S),
            "DOANET_POSE_TOLERANCE_S": "1.5", "DOANET_LOG_LEVEL": "WARNING", "DOANET_SERVICE_ID": "bench",
            "DOANET_MAX_SENSORS": str(max(64, n_sensors + 64)), "DOANET_CLOCK_DEADBAND_S": "30",
            "DOANET_CLOCK_MAX_OFFSET_S": "60"}


def load(n_sensors: int, rate_hz: float, duration_s: float, publishers: int) -> dict[str, Any]:
    """One run of the load test; every number of the report but the motion ratio."""
    group = ProcessGroup(Path(tempfile.mkdtemp(prefix="doanet-bench-")))
    arrivals = Arrivals()
    try:
        endpoint = group.start_router(env={"DOANET_LOG_LEVEL": "WARNING"})
        group.start(ProcessSpec("fusion", ("fusion",), fusion_env(endpoint, n_sensors)))
        with open_session(ServiceConfig(connect=(endpoint,))) as session:
            probes = range(0, n_sensors, PROBE_EVERY)
            subs = [session.declare_subscriber(keys.sources(SITE), arrivals.on_estimate),
                    *(session.declare_subscriber(keys.doa(SITE, sensor_id(i)), arrivals.on_doa) for i in probes)]
            _wait_alive(session)
            # Publishers spawn and encode their whole run meanwhile (pipeline_load.encoded_blocks).
            start_ns = (time.time_ns() // 1_000_000_000 + 3 + int(duration_s / 2)) * 1_000_000_000
            sent = run_publishers(endpoint, Layout(n_sensors), publishers, rate_hz, start_ns, duration_s, arrivals,
                                  PROBE_EVERY)
            status = _drained_status(session, sent)
            for sub in subs:
                sub.undeclare()
        assert group.dead() == [], f"died: {group.dead()}"
    finally:
        group.stop()
    return report(arrivals, status, sent, n_sensors, rate_hz, duration_s, publishers, start_ns)


def _drained_status(session: zenoh.Session, sent: int, timeout_s: float = 300.0) -> dict[str, Any]:
    """The fusion's status once it has taken in everything that reached it: its ``doas_arrived`` count equals
    what was sent, or stays the same over two replies (300 s at most). A fusion behind its input answers late (the query
    waits in its inbox behind the samples), so a loss figure from a single early query would count the
    backlog as lost; the latencies show the backlog."""
    deadline = time.monotonic() + timeout_s
    time.sleep(1.5)  # the last groups close on the idle timeout
    last: dict[str, Any] = {}
    while time.monotonic() < deadline:
        status = next(iter(query_status(session, SITE, "fusion", "bench", timeout_s=10.0)), {})
        arrived = status.get("doas_arrived")
        if arrived is not None and arrived in (sent, last.get("doas_arrived")):
            return status
        last = status if arrived is not None else last
        time.sleep(1.0)
    return last


def _wait_alive(session: zenoh.Session, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in session.liveliness().get(keys.alive(SITE, "fusion", "**"), timeout=1.0)):
            return
        time.sleep(0.1)
    raise TimeoutError("the fusion did not come up")


def report(arrivals: Arrivals, status: dict[str, Any], sent: int, n_sensors: int, rate_hz: float,
           duration_s: float, publishers: int, start_ns: int) -> dict[str, Any]:
    skip = start_ns + int(WARMUP_S * 1e9)
    latencies, missing = pipeline_latencies(arrivals, skip)
    with arrivals.lock:
        received_here = arrivals.received
        hops = list(arrivals.hops_ns)
        behind = [put - t for t, put in arrivals.last_put.items() if t >= skip]  # publishers behind their grid
    lost = sent - int(status.get("doas_arrived", 0))  # arrived at the intake (clock probation is not loss)
    pipeline = percentiles_ms(latencies)
    return {
        "sensors": n_sensors, "rate_hz": rate_hz, "duration_s": duration_s, "publisher_processes": publishers,
        "offered_msgs_per_s": round(sent / duration_s, 1), "doas_sent": sent,
        "doas_received_by_fusion": status.get("doas_arrived"), "doas_fused": status.get("doas"),
        "doas_on_clock_probation": status.get("clock_probation", 0), "doas_lost": lost,
        "probe_doas_received": received_here, "fusion_rejected": status.get("rejected"),
        "fusion_late": status.get("late", 0), "groups": status.get("groups"), "estimates": status.get("estimates"),
        "groups_closed": {k: v for k, v in status.items() if k.startswith("closed_")},
        "estimates_without_doas": missing,
        "pipeline_latency_ms": pipeline, "raw_hop_ms": percentiles_ms(hops),
        "publisher_behind_ms": percentiles_ms(behind), "load_average_1m": round(os.getloadavg()[0], 2),
        "fusion_latency_ms": status.get("latency_ms"), "fusion_gc": status.get("gc"), "window_ms": WINDOW_S * 1e3,
        "target_p99_ms": WINDOW_S * 1e3 + 5.0,
        "meets_zero_loss": lost == 0 and not status.get("rejected"),
        "meets_p99": bool(pipeline.get("p99", 1e9) <= WINDOW_S * 1e3 + 5.0),
    }


def plot(result: dict[str, Any], latencies_png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    names = ["raw_hop_ms", "pipeline_latency_ms"]
    for i, name in enumerate(names):
        stats = result["load"][name]
        ax.bar([i - 0.2, i + 0.2], [stats.get("p50", 0), stats.get("p99", 0)], width=0.35,
               color=["tab:blue", "tab:orange"])
    ax.axhline(result["load"]["target_p99_ms"], color="red", ls="--", label="target p99 (window + 5 ms)")
    ax.set_xticks(range(len(names)), ["raw zenoh hop", "last DOA -> estimate"])
    ax.set_ylabel("ms (left p50, right p99)")
    ax.set_title(f"{result['load']['sensors']} sensors x {result['load']['rate_hz']:g} Hz = "
                 f"{result['load']['offered_msgs_per_s']:.0f} msg/s, lost {result['load']['doas_lost']}")
    ax.legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(latencies_png, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensors", type=int, default=500)
    parser.add_argument("--rate", type=float, default=10.0)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--publishers", type=int, default=2)
    parser.add_argument("--no-motion", action="store_true", help="skip the moving-robot accuracy comparison")
    parser.add_argument("--out", default="pipeline", help="results/<out>.json and .png")
    args = parser.parse_args()
    result: dict[str, Any] = {"load": load(args.sensors, args.rate, args.duration, args.publishers)}
    if not args.no_motion:
        result["motion"] = compare()
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(stamp(result), indent=2))
    plot(result, RESULTS / f"{args.out}.png")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
