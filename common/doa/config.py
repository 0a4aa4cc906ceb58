"""The DOA core's one configuration object, :class:`DoaConfig` (re-exported by :mod:`common.doa.processor`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy as np

Method = Literal["srp", "music"]
Weighting = Literal["onset", "none"]


@dataclass(frozen=True)
class DoaConfig:
    """Processing parameters; validated on construction (``ValueError`` names the bad key).

    Attributes
    ----------
    fs_hz : sample rate of the blocks, Hz.
    nfft, hop : STFT frame length and advance, samples.
    band_hz : analysed band (lo, hi), Hz; ``hi <= fs_hz / 2``.
    method : ``"srp"`` (SRP-PHAT, default: most accurate in reverberant rooms) or ``"music"`` (NormMUSIC).
    weighting : ``"onset"`` (direct-path bins only, :mod:`common.doa.weighting`) or ``"none"``.
    grid_step_deg, elevation_step_deg : direction grid steps, degrees; arrays that give elevation search a
        coarser grid, ``elevation_step_deg`` in both angles (refinement recovers sub-degree accuracy).
    max_sources : at most this many detections per block.
    min_separation_deg : minimum angle between two detections, degrees.
    min_relative : a further source's peak, in the spectrum of the bins the sources found so far do not explain
        (:mod:`common.doa.multi`), must rise above that spectrum's median by this share of the first peak's rise
        above the full spectrum's median. 0.3 tuned on seeds 4 and 5 (two sources 30-90 degrees apart: both
        found within 10 degrees in 85% of 1 s blocks; one source: a spurious second in 18% of 1 s and of 0.1 s
        blocks, against 5% and 14% with the rule before, which found both in 35%).
    min_prominence : a further source's residual peak that rises less than ``min_relative`` is still a source
        when it stands above that spectrum's median by this many of the spectrum's own standard deviations over
        the grid: a quieter real source concentrates its bins in one lobe, while the first source's leftovers
        (its reverberation and images) spread over many directions. 2.3 tuned on seeds 4 and 5
        (``benchmarks/doa_conditions.py`` cases: two noise bursts both found 21 -> 24 of 30, speech 29 of 30
        unchanged; in one-source cases a residual peak accepted 30 -> 39 of 128, babble at 0 dB aside); a very
        large value turns it off.
    threshold_db, hysteresis_db : event gate on band power, dBFS (:mod:`common.doa.events`).
    onset_decay, onset_ratio, snr_ratio : onset weighting parameters (:func:`~common.doa.weighting.onset_weights`).
    onset_full_ratio : an onset bin weighs ``min(1, rise / onset_full_ratio)`` (its ``full_ratio``): the first
        frames of a rise, before the floor and ceiling images arrive, count most; <= ``onset_ratio``: every onset
        weighs 1. 100 tuned on seeds 4 and 5 (Kinect, RT60 0.4 s, 30 and 20 dB: the bias toward broadside of
        noise bursts and claps -0.4 to -0.7 -> -0.13 to -0.35 degrees, mean error about -40%; 10 and 0 dB
        within +-0.1 degrees but for one cell each way).
    onset_run_weight : an onset bin whose bin was an onset in the frame before too weighs this much more lightly
        (:func:`~common.doa.weighting.later_in_run`): the later frames of an onset also hold the floor and
        ceiling images. 0.2 tuned on seeds 4 and 5 (``benchmarks/results/doa_tuning.json``); 1: no change.
    noise_rise_db_s : over a stream the noise estimate follows a quieter block at once and a louder one by at
        most this many dB per second, so a long event does not pass for noise. Bins of digital silence (a muted
        device) tell nothing of the noise and leave the estimate as it was.
    near_field_ranges_m : SRP-PHAT also steers spherical waves from these source ranges, m, and takes each
        direction's best (:class:`~common.doa.spectra.SrpSpectrum`); empty: plane waves only. MUSIC ignores it.
    """

    fs_hz: int = 16000
    nfft: int = 512
    hop: int = 128
    band_hz: tuple[float, float] = (300.0, 7800.0)
    method: Method = "srp"
    weighting: Weighting = "onset"
    grid_step_deg: float = 1.0
    elevation_step_deg: float = 4.0
    max_sources: int = 1
    min_separation_deg: float = 20.0
    min_relative: float = 0.3
    min_prominence: float = 2.3
    threshold_db: float = -60.0
    hysteresis_db: float = 6.0
    onset_decay: float = 0.7
    onset_ratio: float = 2.5
    snr_ratio: float = 3.0
    onset_full_ratio: float = 100.0
    noise_rise_db_s: float = 3.0
    near_field_ranges_m: tuple[float, ...] = (0.35, 0.5, 0.8, 1.5)
    onset_run_weight: float = 0.2

    def __post_init__(self) -> None:
        checks = {
            "fs_hz": self.fs_hz > 0,
            "nfft": self.nfft >= 16 and self.nfft % 2 == 0,
            "hop": 0 < self.hop <= self.nfft,
            "band_hz": len(self.band_hz) == 2 and 0 <= self.band_hz[0] < self.band_hz[1] <= self.fs_hz / 2,
            "method": self.method in ("srp", "music"),
            "weighting": self.weighting in ("onset", "none"),
            "grid_step_deg": 0.05 <= self.grid_step_deg <= 30,
            "elevation_step_deg": 0.05 <= self.elevation_step_deg <= 30,
            "max_sources": self.max_sources >= 1,
            "min_separation_deg": self.min_separation_deg >= 0,
            "min_relative": 0 <= self.min_relative <= 1,
            "min_prominence": self.min_prominence > 0,
            "threshold_db": bool(np.isfinite(self.threshold_db)),
            "hysteresis_db": self.hysteresis_db >= 0,
            "onset_decay": 0 < self.onset_decay < 1,
            "onset_ratio": self.onset_ratio >= 1,
            "snr_ratio": self.snr_ratio >= 1,
            "onset_full_ratio": self.onset_full_ratio >= 0,
            "onset_run_weight": 0 < self.onset_run_weight <= 1,
            "noise_rise_db_s": self.noise_rise_db_s >= 0,
            "near_field_ranges_m": all(np.isfinite(r) and r > 0 for r in self.near_field_ranges_m),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            values = {f.name: getattr(self, f.name) for f in fields(self) if f.name in bad}
            raise ValueError(f"invalid DOA config: {values}")
