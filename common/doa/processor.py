"""From a block of multichannel audio to directions of arrival: the core the doa-agent calls.

``DoaProcessor(array, config).analyze(block)`` runs STFT -> power-gated event detection -> direct-path
(onset) bin weighting -> spatial spectrum (SRP-PHAT or NormMUSIC) on the array's direction grid -> up to
``max_sources`` peaks with sub-degree refinement, and returns a :class:`BlockAnalysis`. A block with too little
direct-path evidence (fewer onset bins than :data:`MIN_ONSET_FRAMES` frames' worth: a reverberant tail, noise)
gives no detection rather than a bearing of the reverberation. Everything is pure numpy; streaming state (event
open, onset memory, noise estimate) is an explicit :class:`StreamState` passed in and returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from doanet.common.doa.arrays import MicArray
from doanet.common.doa.config import DoaConfig
from doanet.common.doa.events import detect_events, frame_power_db
from doanet.common.doa.grid import fold_into_half_space, make_grid
from doanet.common.doa.multi import residual_weights
from doanet.common.doa.peaks import median, prefer_direct_path, refine_on_row, refine_peak, select_peaks
from doanet.common.doa.spectra import Scorer, SpatialSpectrum, music_spectrum_for, srp_spectrum_for
from doanet.common.doa.srp import mic_pairs, pair_tdoa_s
from doanet.common.doa.stft import as_slice, band_bins, bin_frequencies_hz, stft
from doanet.common.doa.weighting import bin_power, later_in_run, noise_power, onset_weights
from doanet.common.geometry import unit_vector, wrap_angle

FloatArray = NDArray[np.floating[Any]]  # float32 on the fast path, float64 accepted
#: Grid peaks refined per wanted source (plus one), then ranked by their refined scores.
CANDIDATES_PER_SOURCE = 2
#: The first source's grid candidates must rise above the median by this share of the top one's rise.
FIRST_CANDIDATE_RELATIVE = 0.5
#: Grid peaks closer than this are one candidate; a floor or ceiling image can lie 10-20 degrees from its source.
CANDIDATE_SEPARATION_DEG = 5.0
#: A linear array's peak this close in score, farther from broadside, is the direct path (:func:`prefer_direct_path`).
IMAGE_SCORE_RATIO = 0.8
#: A block needs onset bins worth this many frames' bins (in the band) to give a detection.
MIN_ONSET_FRAMES = 0.25
#: Bin power below this is digital silence (16-bit quantisation noise alone is ~1e-8 at full scale 1).
SILENT_BIN_POWER = 1e-12


@dataclass(frozen=True)
class DoaDetection:
    """One direction of arrival in the sensor frame (the fields of ``common.messages.Detection``).

    ``azimuth_rad`` in (-pi, pi]; ``elevation_rad`` in [-pi/2, pi/2] or None when the array gives none;
    ``power_db`` the event's band power in dBFS; ``score`` in [0, 1], the normalised spatial spectrum at the
    peak (1: a perfect plane wave in every voting bin).
    """

    azimuth_rad: float
    elevation_rad: float | None
    power_db: float
    score: float


@dataclass(frozen=True, eq=False)
class StreamState:
    """What one block hands to the next: whether an event is open, the onset memory and noise power (n_bins,)."""

    event_active: bool = False
    onset_hold: FloatArray | None = None
    noise: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class BlockAnalysis:
    """Result of one block: detections (strongest first), block band power, gate and onset counts, next state."""

    detections: tuple[DoaDetection, ...]
    power_db: float
    active_frames: int
    n_frames: int
    state: StreamState = field(default_factory=StreamState)
    onset_bins: int = 0


class DoaProcessor:
    """Analyses blocks for one array; precomputes the grid, steering and lag tables once.

    The only mutable attribute is :attr:`state`, used by :meth:`process` for streaming; :meth:`analyze`
    is a pure function of its arguments.
    """

    def __init__(self, array: MicArray, config: DoaConfig | None = None) -> None:
        self.array = array
        self.config = config or DoaConfig()
        cfg = self.config
        self.bins = band_bins(cfg.nfft, cfg.fs_hz, cfg.band_hz)
        self.band = as_slice(self.bins)
        self.freqs_hz = bin_frequencies_hz(cfg.nfft, cfg.fs_hz)[self.bins]
        az_step = max(cfg.grid_step_deg, cfg.elevation_step_deg) if array.measures_elevation else cfg.grid_step_deg
        self.grid = make_grid(array, az_step, cfg.elevation_step_deg)
        build = srp_spectrum_for if cfg.method == "srp" else music_spectrum_for
        self.spectrum: SpatialSpectrum = build(array, self.grid, self.freqs_hz, self.bins, cfg)
        self.directions = self.grid.directions()  # (n_dirs, 3), the order of the spectrum's values
        self.pairs = mic_pairs(array)
        self.state = StreamState()

    def process(self, block: FloatArray) -> BlockAnalysis:
        """Analyse the next block of a stream, carrying :attr:`state` from the previous one."""
        result = self.analyze(block, self.state)
        self.state = result.state
        return result

    def analyze(self, block: FloatArray, state: StreamState | None = None) -> BlockAnalysis:
        """Detections in one (n_mics, n_samples) block of samples in [-1, 1] at ``config.fs_hz``.

        Raises ``ValueError`` for a block of the wrong shape, shorter than a frame, or with NaN or inf among
        the analysed samples (those of the STFT frames: a NaN or inf reaches every bin of its frames, so the
        check is made on the frame powers, without another pass over the samples).
        """
        x = self._validated(block)
        cfg = self.config
        state = state or StreamState()
        with np.errstate(invalid="ignore", over="ignore"):  # bad samples are reported just below
            spec = stft(x, cfg.nfft, cfg.hop)[:, :, self.band]
            power = bin_power(spec)
            frame_db = frame_power_db(power, cfg.nfft)
        if not np.isfinite(frame_db).all():
            raise ValueError("block contains NaN or inf samples (or samples too large for single precision)")
        gate, active_end = detect_events(frame_db, cfg.threshold_db, cfg.hysteresis_db, state.event_active)
        weights, hold, noise = self._weights(power, gate, state)
        next_state = StreamState(active_end, hold, noise)
        n_active = int(np.count_nonzero(gate))
        n_onset = int(np.count_nonzero(weights)) if cfg.weighting == "onset" else 0
        block_db = float(10 * np.log10((10 ** ((frame_db[gate] if n_active else frame_db) / 10)).mean()))
        if n_active == 0 or (cfg.weighting == "onset" and n_onset < MIN_ONSET_FRAMES * power.shape[1]):
            return BlockAnalysis((), block_db, n_active, int(gate.size), next_state, n_onset)
        detections = self._detections(spec, weights, block_db)
        return BlockAnalysis(detections, block_db, n_active, int(gate.size), next_state, n_onset)

    def _validated(self, block: FloatArray) -> FloatArray:
        x = np.asarray(block)
        if x.ndim != 2 or x.shape[0] != self.array.n_mics:
            raise ValueError(f"block must have shape ({self.array.n_mics}, n_samples) for {self.array.name}, "
                             f"got {x.shape}")
        if x.shape[1] < self.config.nfft:
            raise ValueError(f"block of {x.shape[1]} samples is shorter than one frame ({self.config.nfft})")
        return x

    def _weights(
        self, power: FloatArray, gate: NDArray[np.bool_], state: StreamState
    ) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """Per-bin weights inside the event gate, the onset memory and the noise estimate to carry on."""
        cfg = self.config
        if cfg.weighting == "none":
            return _gated(gate, power), None, None
        noise = noise_power(power, self.array.n_mics)
        if state.noise is not None:  # a stream: the block's own estimate only where it is not a louder event
            seconds = power.shape[0] * cfg.hop / cfg.fs_hz
            carried = state.noise * power.dtype.type(10 ** (cfg.noise_rise_db_s * seconds / 10))
            silent, known = noise < SILENT_BIN_POWER, state.noise >= SILENT_BIN_POWER
            noise = np.where(silent, state.noise, np.where(known, np.minimum(noise, carried), noise))
        weights, new_hold = onset_weights(power, noise, cfg.onset_decay, cfg.onset_ratio, cfg.snr_ratio,
                                          state.onset_hold, cfg.onset_full_ratio if self._graded() else None)
        weights[~gate] = 0.0
        return later_in_run(weights, cfg.onset_run_weight), new_hold, noise

    def _refine(
        self, values: FloatArray, scorer: Scorer, candidates: list[tuple[int, int]]
    ) -> list[tuple[float, float, float]]:
        """(azimuth, elevation, score) of every grid peak (ie, ia) refined, best first.

        Azimuth-only arrays: by a parabola through the grid ``values`` (:func:`refine_on_row`); arrays that give
        elevation: by local search with the exact scorer.
        """
        az = self.grid.azimuth_rad[[ia for _, ia in candidates]]
        if not self.array.measures_elevation:
            step = self.grid.step_rad
            offsets = refine_on_row(values, [ia for _, ia in candidates], self.grid.wraps)
            refined = [(float(a) + d * step, 0.0, s) for a, (d, s) in zip(az, offsets, strict=True)]
        else:
            el_step = np.deg2rad(self.config.elevation_step_deg)
            refined = [refine_peak(scorer, float(a), float(self.grid.elevation_rad[ie]), self.grid.step_rad, el_step)
                       for a, (ie, _) in zip(az, candidates, strict=True)]
        return sorted(refined, key=lambda peak: -peak[2])

    def _direction(self, az_raw: float, el_raw: float) -> tuple[FloatArray, float, float]:
        """Unit vector, azimuth and elevation of a refined peak, folded into the searched half-space."""
        u = np.array(unit_vector(az_raw, el_raw))
        if self.array.half_space is None and not self.array.measures_elevation:
            return u, float(wrap_angle(az_raw)), 0.0
        u = fold_into_half_space(u, self.array.half_space)
        return u, float(wrap_angle(math.atan2(u[1], u[0]))), math.asin(min(1.0, max(-1.0, float(u[2]))))

    def _peaks(self, spec: NDArray[np.complexfloating[Any, Any]], weights: FloatArray
               ) -> tuple[FloatArray, list[tuple[float, float, float]]]:
        """Grid values of the spectrum and its refined candidate peaks, best (or the direct path) first."""
        values, scorer = self.spectrum.evaluate(spec, weights)
        candidates = select_peaks(values.reshape(self.grid.shape), self.grid, CANDIDATES_PER_SOURCE + 1,
                                  math.radians(CANDIDATE_SEPARATION_DEG), FIRST_CANDIDATE_RELATIVE)
        peaks = self._refine(values, scorer, candidates) if candidates else []
        if self.array.ambiguity == "front_back" and not self.array.measures_elevation:
            peaks = prefer_direct_path(peaks, IMAGE_SCORE_RATIO)
        return values, peaks

    def _detections(
        self, spec: NDArray[np.complexfloating[Any, Any]], weights: FloatArray, block_db: float
    ) -> tuple[DoaDetection, ...]:
        """The strongest peak of the spectrum (grid candidates refined, :meth:`_refine`, re-ranked), then each
        further source in the spectrum of the bins the found ones do not explain (:meth:`_next_source`).

        With graded onset weights (``onset_full_ratio``) the first source's bearing comes from them and the
        further sources are searched with every onset bin weighing 1: graded weights leave the residual
        spectrum few effective frames, and the agent's 0.1 s two-source demo had more far estimates with them
        (seed 0: 17 -> 27).
        """
        values, peaks = self._peaks(spec, weights)
        if not peaks:
            return ()
        found = [(*self._direction(peaks[0][0], peaks[0][1]), peaks[0][2])]
        if self.config.max_sources > 1 and self._graded():
            weights = (weights > 0).astype(weights.dtype)
            values, peaks = self._peaks(spec, weights)
            peaks = peaks or [(found[0][1], found[0][2], found[0][3])]
        rise = peaks[0][2] - median(values)
        while len(found) < self.config.max_sources:
            units = np.array([f[0] for f in found])
            further = self._next_source(spec, weights, units, rise) or self._next_peak(peaks[1:], units)
            if further is None:
                break
            found.append(further)
        return tuple(DoaDetection(az, el if self.array.measures_elevation else None, block_db,
                                  min(1.0, max(0.0, score))) for _, az, el, score in found)

    def _graded(self) -> bool:
        """Whether the onset weights are graded (not all 1): ``onset_full_ratio`` above ``onset_ratio``."""
        return self.config.weighting == "onset" and self.config.onset_full_ratio > self.config.onset_ratio

    def _next_peak(self, peaks: list[tuple[float, float, float]], found: FloatArray
                   ) -> tuple[FloatArray, float, float, float] | None:
        """The strongest further peak of the full spectrum (candidates rising half the first's rise), or None.

        The fallback where the residual search has too few bins left or finds no peak: in the agent's 0.1 s
        blocks the onset bins that remain once the first source's are set aside are often too few, and
        without it a quieter second talker was almost never reported (2-18 of 360 blocks per array in the
        two-source demo scene, against 63-125 with the full-spectrum rule alone).
        """
        for az_raw, el_raw, score in peaks:
            u, az, el = self._direction(az_raw, el_raw)
            if self._apart(found, u):
                return u, az, el, score
        return None

    def _apart(self, found: FloatArray, u: FloatArray) -> NDArray[np.bool_]:
        """Whether each direction ``u`` ((3,) or (k, 3)) is at least ``min_separation_deg`` from every ``found``
        one (n, 3)."""
        nearest = np.arccos(np.clip(u @ found.T, -1.0, 1.0)).min(axis=-1)
        return np.asarray(nearest >= math.radians(self.config.min_separation_deg))

    def _next_source(
        self, spec: NDArray[np.complexfloating[Any, Any]], weights: FloatArray, found: FloatArray, rise: float
    ) -> tuple[FloatArray, float, float, float] | None:
        """Unit vector, azimuth, elevation and score of the next source, or None (:mod:`common.doa.multi`).

        The bins the ``found`` (n, 3) directions explain are set aside; the remaining spectrum's best peak at
        least ``min_separation_deg`` from every found direction is a source when it rises above that
        spectrum's median by ``min_relative`` times the first peak's ``rise`` above the full spectrum's, or by
        ``min_prominence`` standard deviations of that spectrum over the grid.
        """
        cfg = self.config
        rest = residual_weights(spec, weights, self.pairs, self.freqs_hz, pair_tdoa_s(self.array, self.pairs, found))
        if np.count_nonzero(rest) < MIN_ONSET_FRAMES * rest.shape[1]:
            return None
        values, scorer = self.spectrum.evaluate(spec, rest)
        far = self._apart(found, self.directions)
        candidates = select_peaks(np.where(far, values, -np.inf).reshape(self.grid.shape), self.grid,
                                  CANDIDATES_PER_SOURCE + 1, math.radians(CANDIDATE_SEPARATION_DEG), 0.0)
        base = median(values)
        need = min(cfg.min_relative * rise, cfg.min_prominence * float(np.std(values)))
        for az_raw, el_raw, score in self._refine(values, scorer, candidates) if candidates else []:
            if score - base < need:
                break  # best first: no later one rises enough
            u, az, el = self._direction(az_raw, el_raw)
            if self._apart(found, u):
                return u, az, el, score
        return None


def _gated(gate: NDArray[np.bool_], power: FloatArray) -> FloatArray:
    """Weight 1 for every bin of the frames inside the event gate, shape of ``power`` (a read-only view)."""
    return np.broadcast_to(gate[:, None].astype(power.dtype), power.shape)


def analyze_block(
    block: FloatArray, array: MicArray, config: DoaConfig | None = None, state: StreamState | None = None
) -> BlockAnalysis:
    """One-shot :meth:`DoaProcessor.analyze` (rebuilds the tables each call; keep a processor for streams)."""
    return DoaProcessor(array, config).analyze(block, state)
