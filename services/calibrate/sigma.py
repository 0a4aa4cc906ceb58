"""``doanet calibrate sigma``: how accurate is a DOA sensor? The experiment of thesis section 6.2.

Pairs of (DOA, checkerboard pose) with the speaker at CB_SPK on the board come from an in-process
simulation (``source=sim``), from zenoh (``source=live``: a checkerboard pose-agent and the sensor's
doa-agent running) or from a pairs file (``source=file``, written by ``save_pairs``). For each pair e_phi
is computed by the plane-normal method of eq. 6.1; the report (JSON on stdout and in ``out_dir``) gives its
mean, variance and distribution, the per-angle-class errors, figs. 6.5/6.6 as PNG, and the sigma to
configure (``sigma_deg`` of the doa-agent or the scene).
"""

from __future__ import annotations

import json
import logging
import math
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from doanet.common.calibration import angle_classes, error_stats
from doanet.common.config import ConfigError
from doanet.common.zenoh_session import open_session
from doanet.services.calibrate import plots
from doanet.services.calibrate.config import SigmaConfig
from doanet.services.calibrate.live import collect
from doanet.services.calibrate.pairs import Pair, Pairer, front_mask, load_pairs, pair_errors, save_pairs
from doanet.services.calibrate.simulate import SimSetup, simulate
from doanet.services.runtime import setup_logging, stop_event

log = logging.getLogger("doanet.calibrate")
BIAS_WARNING = 0.5  # warn when |bias| exceeds this fraction of sigma


def gather(cfg: SigmaConfig) -> tuple[list[Pair], dict[str, Any]]:
    """The pairs of the configured source, and what the source says about itself."""
    if cfg.source == "file":
        try:
            return [p for p in load_pairs(cfg.pairs_file) if p.sensor_id == cfg.sensor_id], {}
        except ValueError as exc:
            raise ConfigError(f"config key 'pairs_file': {exc}") from None
    if cfg.source == "sim":
        audio = cfg.sim_doa == "audio"
        setup = SimSetup(cfg.board_model(), cfg.T_world_board(), cfg.speaker_world(), cfg.sim_sigma_deg,
                         cfg.stops, cfg.seed, rt60_s=cfg.sim_rt60_s if audio else None)
        result = simulate(setup)
        true = error_stats(result.true_errors_rad)
        sim = {"sim_doa": "audio", "rt60_s": cfg.sim_rt60_s} if audio else {"true_sigma_deg": cfg.sim_sigma_deg}
        return result.pairs, {"stops": result.stops, "boards_found": result.boards_found, **sim,
                              "true_spread_deg": math.degrees(true.std_rad),
                              "true_rms_deg": math.degrees(true.sigma_rad)}
    pairer = Pairer(cfg.sensor_id, int(cfg.max_gap_s * 1e9))
    with open_session(cfg) as session:
        counters = collect(session, cfg.site, pairer, cfg.duration_s, stop_event(), cfg.max_pairs)
    return pairer.pairs, {"counters": counters.snapshot(), "dropped": dict(pairer.dropped)}


def analyse(cfg: SigmaConfig, pairs: list[Pair], extra: dict[str, Any]) -> dict[str, Any]:
    """The report: statistics of e_phi (degrees), angle classes, the sigma to configure, figures written."""
    speaker = cfg.speaker_world()
    keep = front_mask(pairs, speaker) if cfg.front_only else np.ones(len(pairs), bool)
    used = [p for p, k in zip(pairs, keep, strict=True) if k]
    errors = pair_errors(used, speaker)
    stats = error_stats(errors)  # raises ValueError with < 2 pairs
    estimated = np.array([p.azimuth_rad for p in used])
    width = math.radians(cfg.class_deg)
    classes = angle_classes(estimated, errors, width)
    sigma_deg = round(math.degrees(stats.sigma_rad), 3)
    report: dict[str, Any] = {
        "sensor_id": cfg.sensor_id, "source": cfg.source, "pairs": len(pairs), "used": len(used),
        "behind_sensor": int(len(pairs) - len(used)), "speaker_world_m": speaker,
        "e_phi_deg": _stats_deg(stats), "classes": [_class_deg(c) for c in classes],
        "sigma_to_configure": {"sigma_deg": sigma_deg, "doa_agent": f"sigma_deg = {sigma_deg}",
                               "scene_sensor": f"sigma_deg = {sigma_deg}"},
        **extra,
    }
    if "true_spread_deg" in extra:
        report["reported_vs_true_spread"] = round(sigma_deg / extra["true_spread_deg"] - 1.0, 4)
    if abs(stats.bias_rad) > BIAS_WARNING * stats.sigma_rad:
        report["warning"] = (f"e_phi has a bias of {math.degrees(stats.bias_rad):.2f} deg: check the camera->array "
                             f"extrinsic and the speaker position CB_SPK before trusting sigma")
    if cfg.plots:
        report["figures"] = _figures(cfg, used, estimated, errors, classes, width)
    return report


def _figures(cfg: SigmaConfig, used: list[Pair], estimated: np.ndarray, errors: np.ndarray, classes: list[Any],
             width: float) -> list[str]:
    out = Path(cfg.out_dir)
    T_board_world = cfg.T_world_board().inverse()
    positions = np.array([T_board_world.transform_points(p.pose.position_m) for p in used]).reshape(-1, 3)
    plots.fig65(out / "fig65.png", estimated, errors, positions)
    plots.fig66(out / "fig66.png", estimated, errors, classes, width)
    return [str(out / "fig65.png"), str(out / "fig66.png")]


def _stats_deg(stats: Any) -> dict[str, Any]:
    d = asdict(stats)
    return {
        "n": d["n"], "mean_abs": math.degrees(d["mean_abs_rad"]), "variance_deg2": math.degrees(1) ** 2 *
        d["mean_square_rad2"], "bias": math.degrees(d["bias_rad"]), "std": math.degrees(d["std_rad"]),
        "robust_sigma": math.degrees(d["robust_sigma_rad"]), "sigma": math.degrees(d["sigma_rad"]),
        "sigma_ci95": [math.degrees(x) for x in d["sigma_ci95_rad"]],
    }


def _class_deg(c: Any) -> dict[str, Any]:
    return {"center_deg": math.degrees(c.center_rad), "n": c.n, "mean_abs_deg": math.degrees(c.mean_abs_rad),
            "rms_deg": math.degrees(c.rms_rad)}


def _rounded(value: Any) -> Any:
    """Floats to 4 decimals, recursively (degrees and metres: finer digits are noise)."""
    if isinstance(value, float):
        return round(value, 4)
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_rounded(v) for v in value]
    return value


def main(cfg: SigmaConfig) -> int:
    setup_logging(cfg.log_level)
    pairs, extra = gather(cfg)
    if cfg.save_pairs:
        save_pairs(pairs, cfg.save_pairs)
    try:
        if cfg.plots:
            Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
        report = analyse(cfg, pairs, extra)
    except (ValueError, RuntimeError) as exc:
        print(f"doanet calibrate sigma: {exc} ({len(pairs)} pairs; is the board in view and the speaker heard?)",
              file=sys.stderr)
        return 1
    text = json.dumps(_rounded(report), indent=2)
    if cfg.plots:
        (Path(cfg.out_dir) / "sigma_report.json").write_text(text + "\n")
    print(text)
    return 0

