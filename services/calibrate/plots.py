"""The figures of thesis section 6.2.2 as PNG files.

``fig65``: (a) every estimated angle phi_i, (b) the sensor positions around the board (top view, board
frame), (c) |e_phi| per sample with its mean as a red dotted line, (d) e_phi over the sensor positions.
``fig66``: |e_phi| by estimated-angle class, the class means linked by a red dotted line.
matplotlib (Agg) is imported only here, when a figure is asked for.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.calibration import AngleClass

FloatArray = NDArray[np.float64]


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RuntimeError("the calibration figures need matplotlib: pip install matplotlib") from None
    return plt


def fig65(path: str | Path, estimated_rad: FloatArray, errors_rad: FloatArray, sensor_board_m: FloatArray) -> None:
    """Thesis fig. 6.5 (a-d). ``sensor_board_m`` (n, 3): sensor positions in the board frame."""
    plt = _pyplot()
    est, err = np.degrees(estimated_rad), np.degrees(errors_rad)
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax[0, 0].plot(est, ".", ms=3)
    ax[0, 0].set(title="(a) estimated angles $\\phi_i$", xlabel="sample i", ylabel="$\\phi_i$ [deg]")
    ax[0, 1].plot(sensor_board_m[:, 0], -sensor_board_m[:, 2], ".", ms=3)
    ax[0, 1].plot([0.0], [0.0], "ks", label="board origin CB_RGB")
    ax[0, 1].set(title="(b) sensor positions (top view, board frame)", xlabel="board x [m]",
                 ylabel="distance in front of the board [m]", aspect="equal")
    ax[0, 1].legend(loc="best", fontsize=8)
    ax[1, 0].plot(np.abs(err), ".", ms=3)
    ax[1, 0].axhline(float(np.mean(np.abs(err))), color="r", ls=":",
                     label=f"mean |e| = {np.mean(np.abs(err)):.2f} deg")
    ax[1, 0].set(title="(c) absolute angle error $|e_\\phi|$", xlabel="sample i", ylabel="[deg]")
    ax[1, 0].legend(loc="upper right", fontsize=8)
    sc = ax[1, 1].scatter(sensor_board_m[:, 0], -sensor_board_m[:, 2], c=err, cmap="coolwarm", s=10,
                          vmin=-3 * np.std(err), vmax=3 * np.std(err))
    fig.colorbar(sc, ax=ax[1, 1], label="$e_\\phi$ [deg]")
    ax[1, 1].set(title="(d) $e_\\phi$ over the sensor positions", xlabel="board x [m]",
                 ylabel="distance in front of the board [m]", aspect="equal")
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)


def fig66(path: str | Path, estimated_rad: FloatArray, errors_rad: FloatArray, classes: list[AngleClass],
          width_rad: float) -> None:
    """Thesis fig. 6.6: |e_phi| against the estimated-angle class; red dotted line through the class means."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 5))
    centres = np.rint(np.asarray(estimated_rad) / width_rad) * width_rad
    ax.plot(np.degrees(centres), np.degrees(np.abs(errors_rad)), "o", ms=3, alpha=0.4, label="|e_phi| per DOA")
    ax.plot([math.degrees(c.center_rad) for c in classes], [math.degrees(c.mean_abs_rad) for c in classes],
            "r:o", ms=4, label="class mean")
    for c in classes:
        ax.annotate(str(c.n), (math.degrees(c.center_rad), math.degrees(c.mean_abs_rad)), fontsize=7,
                    textcoords="offset points", xytext=(0, 6), ha="center")
    ax.set(xlabel=f"estimated angle class [deg] (width {math.degrees(width_rad):g} deg, n above the mean)",
           ylabel="$|e_\\phi|$ [deg]", title="absolute angle error by estimated angle class")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
