"""The fusion's own latency in real time, in-process: the service loop fed at the pipeline benchmark's pace.

The input of :mod:`benchmarks.fusion_scale` (N bearings sensors at 10 Hz, 1 Hz static poses, one source),
stamped on this host's clock, is put into the service's real ``Inbox`` by a feeder thread at its block
times, and the service's real ``Loop`` drains, polls and "publishes" in this thread, its heap frozen as
``service.run`` freezes it (``--no-freeze``: each case without, too). The feeder lets go of the GIL after
each sample, as zenoh's callback threads take it once per sample (``--feeder burst``: a block in one go).
Reported over the blocks after ``warmup``: the fusion's latency as its status reports it (last DOA of a
group into the inbox -> estimate out, ``latency_ms``; from the block time, ``age_ms``), loop passes a
second, the process CPU (feeder included), how groups closed, and the full garbage collections (count,
longest). No zenoh, router or publisher processes: what is left is the fusion's own cost and scheduling.

    python -m benchmarks.fusion_loop [--sensors 500] [--duration 12] [--warmup 4] [--batch 2000]
        [--repeat 1] [--no-freeze] [--feeder sample|burst|both] [--out NAME]
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import threading
import time
from typing import Any

from benchmarks.fusion_scale import RESULTS, S, blocks
from benchmarks.pipeline_load import SITE
from benchmarks.provenance import stamp
from doanet.common.counters import Counters
from doanet.services.fusion.config import FusionConfig
from doanet.services.fusion.core import Fusion
from doanet.services.fusion.intake import Intake
from doanet.services.fusion.metrics import Collections, Percentiles
from doanet.services.fusion.service import Loop
from doanet.services.runtime import Envelope, Inbox

log = logging.getLogger("doanet.fusion.bench")


def config(n_sensors: int, batch: int) -> FusionConfig:
    """The pipeline benchmark's fusion settings (``benchmarks.pipeline.fusion_env``)."""
    return FusionConfig(site=SITE, window_s=0.06, pose_tolerance_s=1.5, max_sensors=max(64, n_sensors + 64),
                        clock_deadband_s=30.0, clock_max_offset_s=60.0, batch=batch)


def payloads(n_sensors: int, duration_s: float, start_ns: int) -> list[tuple[int, list[tuple[str, str, bytes]]]]:
    """Per block its time and its (tag, key, payload): plain tuples of strings and bytes, which the garbage
    collector stops tracking, so the run's input (held by the publishers in the real pipeline) does not
    lengthen the fusion's collections."""
    return [(b.t_ns, [(e.tag, e.key, e.payload) for e in b.envelopes])
            for b in blocks(n_sensors, duration_s, start_ns=start_ns)]


def feed(inbox: Inbox, input_blocks: list[tuple[int, list[tuple[str, str, bytes]]]], per_sample: bool) -> None:
    """Put every block's envelopes at its time, stamped with their arrival as the subscriber callback does.

    ``per_sample``: let go of the GIL after every sample and take it again, as zenoh's callback threads do
    (one ``with_gil`` per sample), so the loop takes a block sample by sample, a pass each; else the block
    goes in as one burst (this thread keeps the GIL for its switch interval).
    """
    for t_ns, samples in input_blocks:
        time.sleep(max(0.0, (t_ns - time.time_ns()) / 1e9))
        for tag, key, payload in samples:
            inbox.put(Envelope(tag, key, payload, time.time_ns()))
            if per_sample:
                time.sleep(0)


def run(n_sensors: int, duration_s: float, warmup_s: float, batch: int, freeze: bool = True,
        per_sample: bool = True) -> dict[str, Any]:
    cfg = config(n_sensors, batch)
    fusion = Fusion(cfg.settings(), Counters(log))
    inbox = Inbox(fusion.counters)
    published: list[bytes] = []
    stop = threading.Event()
    loop = Loop(fusion, cfg, inbox, None, published.append, stop, Intake(fusion, cfg.intake()))  # type: ignore[arg-type]
    start_ns = (time.time_ns() // S + 2) * S
    input_blocks = payloads(n_sensors, duration_s, start_ns)
    gc.collect()
    loop.collections = Collections()
    if freeze:
        loop.collections.freeze()  # as ``service.run`` does
    else:
        gc.unfreeze()
    feeder = threading.Thread(target=feed, args=(inbox, input_blocks, per_sample), daemon=True)
    feeder.start()
    warm_ns, end_ns = start_ns + int(warmup_s * S), start_ns + int((duration_s + 1.0) * S)
    while time.time_ns() < warm_ns:
        loop.once(0.01)
    loop.latency_ms, loop.age_ms = Percentiles(), Percentiles()  # count only the sustained part
    loop.collections.close()
    loop.collections = Collections()
    c0 = time.process_time()
    passes = 0
    while time.time_ns() < end_ns:
        loop.once(0.01)
        passes += 1
    cpu_s = time.process_time() - c0
    feeder.join()
    loop.collections.close()
    snap = fusion.counters.snapshot()
    return {"sensors": n_sensors, "batch": batch, "freeze": freeze, "per_sample": per_sample,
            "latency_ms": loop.latency_ms.summary(),
            "gc": loop.collections.summary(),
            "age_ms": loop.age_ms.summary(), "passes_per_s": round(passes / ((end_ns - warm_ns) / S)),
            "cpu_share": round(cpu_s / ((end_ns - warm_ns) / S), 3),
            "closed": {k: v for k, v in snap.items() if k.startswith("closed_")},
            "estimates": snap.get("estimates", 0), "rejected": snap["rejected"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensors", type=int, nargs="+", default=[500])
    parser.add_argument("--duration", type=float, default=12.0)
    parser.add_argument("--warmup", type=float, default=4.0)
    parser.add_argument("--batch", type=int, nargs="+", default=[FusionConfig.batch])
    parser.add_argument("--repeat", type=int, default=1, help="runs of each case, alternated")
    parser.add_argument("--no-freeze", action="store_true", help="also run every case without freezing the heap")
    parser.add_argument("--feeder", choices=("sample", "burst", "both"), default="sample",
                        help="the GIL let go per sample (as zenoh's callbacks) or kept through a block's burst")
    parser.add_argument("--out", default="")
    args = parser.parse_args()
    freezes = (True, False) if args.no_freeze else (True,)
    feeders = {"sample": (True,), "burst": (False,), "both": (True, False)}[args.feeder]
    rows = [run(n, args.duration, args.warmup, b, f, p) for _ in range(args.repeat) for n in args.sensors
            for b in args.batch for f in freezes for p in feeders]
    result = {"duration_s": args.duration, "warmup_s": args.warmup, "rows": rows}
    if args.out:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / f"{args.out}.json").write_text(json.dumps(stamp(result), indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
