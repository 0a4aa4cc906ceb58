"""ML-DOA stays in its search box (GP-DOA's) and returns the likelihood's maximum there, at high noise too.

The scenes are two of ``localization_accuracy``'s simulation 3 trials at 45 deg noise (seed 2015, trials 35
and 102, rounded). On them the near-sensor ray search (``ml._on_rays``) used to return a point metres
outside the box (chi^2 1 and 3 lower than the best in the box), which Levenberg–Marquardt and GP-DOA are
confined to. See ``benchmarks/localization_exact_ml.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from doanet.common.localization import localize
from doanet.common.localization.inputs import observations
from doanet.common.localization.ml import robust_start
from doanet.common.localization.model import chi2

SIGMA45 = float(np.radians(45.0))
SCENES = {
    35: ([[5.869, 2.418], [7.725, 3.663], [3.583, 2.688], [4.914, 3.085], [8.572, 0.788], [3.798, 6.578],
          [8.704, 8.372], [9.013, 3.153], [1.178, 3.35], [4.014, 7.673]],
         [-1.257, -1.4937, -2.2446, -1.1129, -1.6538, -0.5907, -1.6245, -1.3128, 0.2584, -0.5816]),
    102: ([[3.042, 9.228], [8.468, 7.359], [7.308, 7.071], [2.897, 0.806], [8.738, 3.197], [0.769, 6.925],
           [1.173, 5.453], [5.469, 3.3], [3.011, 8.41], [3.837, 5.395]],
          [-0.1458, -0.4549, -0.7353, -1.0006, -1.1629, -1.1892, -0.0812, -0.556, -1.0037, -0.0987]),
}


def _box_and_grid_minimum(sensors: np.ndarray, az: np.ndarray, step_m: float = 0.05) -> tuple[
        np.ndarray, float]:
    """Lower corner (2,) of ML's box (side 10 m around WLS-DOA) and the smallest chi^2 on a grid over it
    (an upper bound of the chi^2 at the likelihood's maximum in the box)."""
    p = observations(sensors, az, SIGMA45).problem()
    lo = robust_start(p)[1][0] - 5.0
    g = np.arange(0.5 * step_m, 10.0, step_m)
    pts = np.stack([a.ravel() for a in np.meshgrid(lo[0] + g, lo[1] + g)], axis=1)
    return lo, float(chi2(p.select(np.zeros(len(pts), dtype=np.intp)), pts).min())


@pytest.mark.parametrize("trial", sorted(SCENES))
def test_ml_reaches_the_maximum_in_its_box_of_a_multimodal_likelihood(trial: int) -> None:
    sensors, az = (np.array(v, dtype=float) for v in SCENES[trial])
    lo, grid_min = _box_and_grid_minimum(sensors, az)
    est = localize(sensors, az, SIGMA45)
    assert np.all(est.position_m >= lo - 1e-9) and np.all(est.position_m <= lo + 10.0 + 1e-9), est.position_m
    assert est.chi2 <= grid_min + 1e-9
