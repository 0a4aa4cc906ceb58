"""The e2e two-source test in-process: how often its stable-ids criterion fails at start-up, and why.

``tests/e2e/test_fusion_system.py::test_two_sources_and_a_moving_robot_are_tracked_with_stable_ids`` runs the
``two_sources`` scene as processes (``--source bearings`` agents, scene clock from the test's start) and
asserts two track ids, one per source, over the ~6 s after the first message with two sources, and a median
error under 0.3 m. On a loaded machine it failed about 1 run in 5-10. This script makes the same bearings
in-process (``pipeline_scene``: every sensor hears both sources, sigma from the scene), starts the scene at
a seeded phase of 0-0.75 s, drops each DOA frame with probability ``--drop`` (a busy machine's late frames:
the group closes without them), feeds ``Fusion`` at its defaults and applies the test's criterion.

    python -m benchmarks.demo_startup --seeds 0 1 2 3 --drop 0.3
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.demo_audio import EPOCH_NS, fusion_settings
from benchmarks.pipeline_scene import scene_messages
from benchmarks.provenance import stamp
from doanet.common.counters import Counters
from doanet.common.messages import DoaFrame, SourceEstimates
from doanet.common.resources import data_path
from doanet.common.scene import load_scene
from doanet.services.fusion.core import Fusion

RESULTS = Path(__file__).resolve().parent / "results"
SCORED = 60  # messages after the first with two sources: the test's ~4 s more, and some


def estimates(seed: int, drop: float, duration_s: float = 12.0) -> list[SourceEstimates]:
    """The fusion's messages for one seed: bearings noise, start phase and dropped frames all from it."""
    scene = load_scene(data_path("scenes/two_sources.toml"), EPOCH_NS)
    rng = np.random.default_rng(seed + 1000)
    start = EPOCH_NS + int((seed % 4) * 0.25e9)
    fusion = Fusion(fusion_settings(2), Counters(logging.getLogger("demo_startup")))
    out = []
    for m in scene_messages(scene, start, duration_s, seed=seed):
        if isinstance(m.message, DoaFrame):
            if rng.random() < drop:
                continue
            fusion.on_doa(m.message, m.arrival_ns)
        else:
            fusion.on_pose(m.message)
        out += [e.estimates for e in fusion.poll()]
    return out


def score(seed: int, drop: float) -> dict[str, Any]:
    """The e2e test's criterion on one seed: ids -> sources they came nearest, median and far errors."""
    scene = load_scene(data_path("scenes/two_sources.toml"), EPOCH_NS)
    msgs = estimates(seed, drop)
    first = next((i for i, e in enumerate(msgs) if len(e.sources) == 2), None)
    if first is None:
        return {"seed": seed, "ok": False, "why": "never two sources"}
    ids: dict[int, set[int]] = {}
    errors = []
    for e in msgs[first:first + SCORED]:
        truths = [p for _, p in scene.active_sources(e.t_ns)]
        for s in e.sources:
            d = [float(np.linalg.norm(np.subtract(s.position_m[:2], t[:2]))) for t in truths]
            ids.setdefault(s.track_id, set()).add(int(np.argmin(d)))
            errors.append(min(d))
    ok = len(ids) == 2 and all(len(v) == 1 for v in ids.values()) and float(np.median(errors)) < 0.3
    return {"seed": seed, "ok": ok, "ids": {str(k): sorted(v) for k, v in ids.items()},
            "median_m": round(float(np.median(errors)), 3), "far": int(np.sum(np.array(errors) > 1.0)),
            "first_two_s": round(scene.scene_time(msgs[first].t_ns), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(24)))
    ap.add_argument("--drop", type=float, default=0.3, help="probability that a DOA frame is lost")
    ap.add_argument("--out", default=str(RESULTS / "demo_startup.json"))
    args = ap.parse_args()
    runs = []
    for seed in args.seeds:
        runs.append(score(seed, args.drop))
        if not runs[-1]["ok"]:
            print("FAIL", runs[-1], flush=True)
    failed = sum(not r["ok"] for r in runs)
    far = sum(r.get("far", 0) for r in runs)
    print(f"drop {args.drop}: {failed} of {len(runs)} runs fail the e2e criterion; {far} estimates > 1 m off")
    Path(args.out).write_text(json.dumps(stamp({"drop": args.drop, "failed": failed, "runs": runs}), indent=1) + "\n")


if __name__ == "__main__":
    main()
