"""Multi-target tracking metrics for ``benchmarks/tracking.py``: OSPA per scan and CLEAR-MOT identity scoring.

Pure numpy/scipy, no tracker inside: a run is a list of scans, each the true positions (labelled by truth
index) and the published estimates (labelled by track id). Definitions:

* OSPA (Schuhmacher et al. 2008) with cut-off ``c`` (m) and order ``p``; 0 when both sets are empty.
* Identity matching (CLEAR-MOT, Bernardin & Stiefelhagen 2008): at each scan a correspondence made at the
  scan before is kept while its distance stays within ``c``; the remaining truths and tracks are paired by
  least total distance (Hungarian) among pairs within ``c``. An ID switch is a truth paired with a track
  other than the one it was last paired with.
* A track break: a truth that was paired at the scan before and is unpaired now (while it still exists).
* A false track: a track id that is paired with a truth in fewer than half of the scans it is published in.
* Time to confirmation: per truth, seconds from its first scan to its first pairing (``nan`` if never).
* RMSE: over every paired (truth, estimate) position error, m.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

FloatArray = NDArray[np.float64]


def ospa(truth_m: FloatArray, estimates_m: FloatArray, c: float = 2.0, p: float = 2.0) -> float:
    """OSPA distance between two point sets, (n, d) and (m, d) in m; ``c`` cut-off (m), ``p`` order."""
    n, m = len(truth_m), len(estimates_m)
    if n == 0 and m == 0:
        return 0.0
    if n == 0 or m == 0:
        return float(c)
    d = np.minimum(_distances(truth_m, estimates_m), c) ** p
    rows, cols = linear_sum_assignment(d)
    total = float(d[rows, cols].sum()) + c**p * abs(n - m)
    return float((total / max(n, m)) ** (1.0 / p))


def _distances(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1), dtype=float)


@dataclass(frozen=True)
class Scan:
    """One scan: time (s), truths (ids (n,), positions (n, d)) and estimates (track ids (m,), positions (m, d))."""

    t_s: float
    truth_ids: tuple[int, ...]
    truth_m: FloatArray
    track_ids: tuple[int, ...]
    estimates_m: FloatArray


@dataclass
class _State:
    last: dict[int, int] = field(default_factory=dict)
    paired_prev: set[int] = field(default_factory=set)
    first_seen: dict[int, float] = field(default_factory=dict)
    first_paired: dict[int, float] = field(default_factory=dict)
    track_scans: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    track_paired: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    errors: list[float] = field(default_factory=list)
    switches: int = 0
    breaks: int = 0


def pair(scan: Scan, keep: dict[int, int], c: float) -> dict[int, int]:
    """CLEAR-MOT correspondences truth id -> track id of one scan, keeping ``keep``'s pairs while within ``c``."""
    d = _distances(scan.truth_m, scan.estimates_m) if len(scan.truth_ids) and len(scan.track_ids) else None
    if d is None:
        return {}
    t_index = {t: i for i, t in enumerate(scan.truth_ids)}
    k_index = {k: j for j, k in enumerate(scan.track_ids)}
    out = {t: k for t, k in keep.items() if t in t_index and k in k_index and d[t_index[t], k_index[k]] <= c}
    free_t = [i for i, t in enumerate(scan.truth_ids) if t not in out]
    used = set(out.values())
    free_k = [j for j, k in enumerate(scan.track_ids) if k not in used]
    if free_t and free_k:
        sub = d[np.ix_(free_t, free_k)]
        rows, cols = linear_sum_assignment(np.where(sub <= c, sub, 1e9))
        for r, col in zip(rows, cols, strict=True):
            if sub[r, col] <= c:
                out[scan.truth_ids[free_t[r]]] = scan.track_ids[free_k[col]]
    return out


def score(scans: list[Scan], c: float = 2.0, p: float = 2.0) -> dict[str, float | int | list[float]]:
    """Every metric of a run (see the module docstring); ``ospa_per_scan`` keeps the curve."""
    st = _State()
    curve = [ospa(s.truth_m, s.estimates_m, c, p) for s in scans]
    for s in scans:
        _score_scan(s, st, c)
    confirm = [st.first_paired.get(t, float("nan")) - t0 for t, t0 in st.first_seen.items()]
    false = [k for k, n in st.track_scans.items() if st.track_paired.get(k, 0) < 0.5 * n]
    return {
        "ospa_m": float(np.mean(curve)) if curve else float("nan"),
        "ospa_per_scan": [round(v, 4) for v in curve],
        "rmse_m": float(np.sqrt(np.mean(np.square(st.errors)))) if st.errors else float("nan"),
        "id_switches": st.switches, "track_breaks": st.breaks, "false_tracks": len(false),
        "track_ids": len(st.track_scans),
        "time_to_confirm_s": float(np.nanmean(confirm)) if confirm and np.isfinite(confirm).any() else float("nan"),
        "never_confirmed": int(np.sum(~np.isfinite(confirm))),
    }


def _score_scan(s: Scan, st: _State, c: float) -> None:
    pairs = pair(s, st.last, c)
    t_index = {t: i for i, t in enumerate(s.truth_ids)}
    k_index = {k: j for j, k in enumerate(s.track_ids)}
    for t in s.truth_ids:
        st.first_seen.setdefault(t, s.t_s)
        if t in st.paired_prev and t not in pairs:
            st.breaks += 1
    for k in s.track_ids:
        st.track_scans[k] += 1
    for t, k in pairs.items():
        st.first_paired.setdefault(t, s.t_s)
        if t in st.last and st.last[t] != k:
            st.switches += 1
        st.last[t] = k
        st.track_paired[k] += 1
        st.errors.append(float(np.linalg.norm(s.truth_m[t_index[t]] - s.estimates_m[k_index[k]])))
    st.paired_prev = set(pairs)
