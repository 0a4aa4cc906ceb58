"""Shared pieces of the localization benchmarks: random scenes (Table 5.1), the Cramér–Rao reference, stats.

Reading of Table 5.1 used throughout: the room is a square/cube of side 10 m with sensors and sources
uniform in it; "max error e_phi [deg]" is the standard deviation of the Gaussian bearing noise (so 5 deg
is sigma = 0.0873 rad, close to the table's sigma_k_sim = 0.1 rad, which is the model sigma GP-DOA is
given; with equal sigmas for all sensors the argmax of eq. 4.5 does not depend on it, so every estimator is
given the true noise sigma); "e_s [m]" is the per-axis standard deviation of the Gaussian sensor-position
error. In 3-D the azimuth and the elevation each get Gaussian noise of that sigma.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import ellipe

from benchmarks.provenance import stamp
from doanet.common.localization.inputs import observations
from doanet.common.localization.model import crb_covariance

RESULTS = Path(__file__).resolve().parent / "results"
ROOM_M = 10.0
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Scene:
    true_sensors_m: FloatArray  # (N, d)
    sensors_m: FloatArray  # (N, d) as known to the estimator (with position error)
    source_m: FloatArray  # (d,)
    azimuth_rad: FloatArray  # (N,)
    elevation_rad: FloatArray | None


def scene(rng: np.random.Generator, n: int, sigma_rad: float, *, dims: int = 2, pos_sigma_m: float = 0.0) -> Scene:
    """Sensors and a source uniform in the room, bearings with Gaussian noise."""
    sensors = rng.uniform(0.0, ROOM_M, (n, dims))
    source = rng.uniform(0.0, ROOM_M, dims)
    d = source - sensors
    az = np.arctan2(d[:, 1], d[:, 0]) + rng.normal(0.0, sigma_rad, n)
    el = None
    if dims == 3:
        el = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) + rng.normal(0.0, sigma_rad, n)
    known = sensors + rng.normal(0.0, pos_sigma_m, sensors.shape) if pos_sigma_m > 0 else sensors
    return Scene(sensors, known, source, az, el)


_UNIT_NORMALS = np.random.default_rng(20150101).standard_normal((4000, 3))


def crb_reference(sc: Scene, sigma_rad: float, pos_sigma_m: float = 0.0) -> tuple[float, float]:
    """(expected distance error, trace) of N(0, CRB) at the true source, for the scene's true geometry.

    With a position sigma the bound is that of the effective-sigma model (an approximation: the sensor
    errors are treated as extra bearing noise, linearised).
    """
    obs = observations(sc.true_sensors_m, sc.azimuth_rad, sigma_rad, elevation_rad=sc.elevation_rad,
                       position_sigma_m=pos_sigma_m if pos_sigma_m > 0 else None)
    cov = crb_covariance(obs.problem(), sc.source_m[None])[0]
    if not np.all(np.isfinite(cov)):
        return float("nan"), float("nan")
    lam = np.clip(np.linalg.eigvalsh(cov), 0.0, None)
    if len(lam) == 2:
        # E|x| for a 2-D Gaussian: sqrt(pi/2) (2/pi) sqrt(l1) E(1 - l2/l1), E the complete elliptic integral.
        mean = np.sqrt(np.pi / 2) * (2 / np.pi) * np.sqrt(lam[1]) * ellipe(1.0 - lam[0] / lam[1])
    else:
        mean = np.mean(np.linalg.norm(_UNIT_NORMALS * np.sqrt(lam), axis=1))
    return float(mean), float(np.sum(lam))


def stats(errors: list[float]) -> dict[str, float]:
    e = np.asarray(errors, dtype=float)
    good = e[np.isfinite(e)]
    if len(good) == 0:
        return {"mean": float("nan"), "median": float("nan"), "var": float("nan"), "rmse": float("nan"),
                "n": 0, "failed": len(e)}
    return {"mean": float(np.mean(good)), "median": float(np.median(good)), "var": float(np.var(good)),
            "rmse": float(np.sqrt(np.mean(good**2))), "n": len(good), "failed": len(e) - len(good)}


def crb_stats(refs: list[tuple[float, float]]) -> dict[str, float]:
    m = np.array([r[0] for r in refs])
    t = np.array([r[1] for r in refs])
    ok = np.isfinite(m)
    return {"mean": float(np.mean(m[ok])), "median": float(np.median(m[ok])), "rmse": float(np.sqrt(np.mean(t[ok]))),
            "n": int(ok.sum())}


def save(name: str, payload: dict[str, Any]) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
               "numpy": np.__version__, **payload}
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(stamp(payload), indent=1, default=float))
    return path
