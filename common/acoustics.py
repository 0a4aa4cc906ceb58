"""Physically simulated microphone signals: a shoebox room, sources, and one array at a pose.

A library, not a service: the doa-agent's ``sim`` source, the sigma calibration, the DOA tests and the
benchmarks share it. It is not a pure core (it may run espeak-ng and read audio files).

The doa-agent's ``sim`` audio source and the DOA benchmark both call :func:`simulate_array`: the image-source
model of pyroomacoustics gives the room impulse responses (absorption from the RT60 by inverse Sabine), the
source signals are convolved with them, and white sensor noise is added at a given SNR.

Signals (:func:`make_signal`): ``noise`` (a white-noise burst with 5 ms ramps), ``clap`` (a hand-clap-like
decaying band-passed noise transient), ``speech`` (espeak-ng when its binary is on ``PATH``, otherwise the
documented fallback :func:`synthetic_speech`: a voiced/unvoiced formant source-filter model with syllable-rate
envelope), or a mono WAV/FLAC file (:func:`load_signal`).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import soundfile as sf
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, fftconvolve, lfilter, resample_poly, sosfilt
from scipy.spatial.transform import Rotation

from doanet.common.extras import require_extra
from doanet.common.scene import AUDIO_SUFFIXES, SIGNAL_KINDS

FloatArray = NDArray[np.float64]
SPEECH_TEXTS = (
    "the robot heard a sound near the door",
    "please come to the kitchen now",
    "where is the source of that noise",
    "turn left at the next corner and stop",
)


@dataclass(frozen=True)
class Room:
    """A shoebox room: size (x, y, z) in metres and reverberation time RT60 in seconds."""

    size_m: tuple[float, float, float] = (6.0, 5.0, 3.0)
    rt60_s: float = 0.4

    def __post_init__(self) -> None:
        if len(self.size_m) != 3 or min(self.size_m) <= 0:
            raise ValueError(f"room size_m must be three positive lengths, got {self.size_m}")
        if self.rt60_s < 0:
            raise ValueError(f"rt60_s must be >= 0, got {self.rt60_s}")


@dataclass(frozen=True)
class SimSource:
    """A sound source: world position (m), its dry signal (n,) at the simulation rate, start delay (s)."""

    position_m: tuple[float, float, float]
    signal: FloatArray
    delay_s: float = 0.0


def mic_positions_world(
    positions_sensor_m: ArrayLike, position_m: ArrayLike, orientation_xyzw: ArrayLike = (0, 0, 0, 1)
) -> FloatArray:
    """Mic positions (n_mics, 3) in the world frame for an array at pose ``T_world_sensor``."""
    rot = Rotation.from_quat(np.asarray(orientation_xyzw, dtype=float))
    local = np.array(positions_sensor_m, dtype=float)  # a copy: scipy refuses read-only buffers
    return np.asarray(rot.apply(local) + np.asarray(position_m, dtype=float), dtype=float)


def room_impulse_responses(
    room: Room, mics_world_m: FloatArray, sources_m: Sequence[ArrayLike], fs_hz: int, max_order: int | None = None
) -> list[list[FloatArray]]:
    """Image-source RIRs ``rirs[mic][source]`` for the room (free field when ``rt60_s == 0``).

    ``max_order`` caps the image-source order that inverse Sabine asks for (None: no cap); a cap of about 12
    keeps the early reflections that bias a DOA and makes the RIR ~15x cheaper, for real-time simulation.
    Needs pyroomacoustics (the ``sim`` extra), imported here so that the rest of the module works without it.
    """
    pra: Any = require_extra("pyroomacoustics")
    if room.rt60_s > 0:
        absorption, max_order_sabine = pra.inverse_sabine(room.rt60_s, list(room.size_m))
        max_order = max_order_sabine if max_order is None else min(max_order, max_order_sabine)
        shoebox = pra.ShoeBox(list(room.size_m), fs=fs_hz, materials=pra.Material(absorption), max_order=max_order)
    else:
        shoebox = pra.ShoeBox(list(room.size_m), fs=fs_hz, max_order=0)
    for src in sources_m:
        p = np.asarray(src, dtype=float)
        if np.any(p <= 0) or np.any(p >= np.asarray(room.size_m)):
            raise ValueError(f"source {p.tolist()} is outside the room {room.size_m}")
    for src in sources_m:
        shoebox.add_source(list(np.asarray(src, dtype=float)))
    shoebox.add_microphone_array(np.asarray(mics_world_m, dtype=float).T)
    shoebox.compute_rir()
    return [[np.asarray(h, dtype=float) for h in per_mic] for per_mic in shoebox.rir]


def simulate_array(
    room: Room,
    positions_sensor_m: ArrayLike,
    position_m: ArrayLike,
    orientation_xyzw: ArrayLike,
    sources: Sequence[SimSource],
    duration_s: float,
    fs_hz: int = 16000,
    snr_db: float | None = 30.0,
    rng: np.random.Generator | None = None,
) -> FloatArray:
    """Microphone signals (n_mics, round(duration_s * fs_hz)) of an array at a pose in a room.

    ``snr_db`` is the ratio of the mean reverberant source power at the mics, measured over the samples where
    some dry source is active, to the power of independent white sensor noise on every mic (None: no noise).
    The RIRs carry pyroomacoustics' fractional-delay filter latency (about 40 samples, equal on every mic).
    """
    mics = mic_positions_world(positions_sensor_m, position_m, orientation_xyzw)
    if np.any(mics <= 0) or np.any(mics >= np.asarray(room.size_m)):
        raise ValueError("the array is (partly) outside the room")
    n = round(duration_s * fs_hz)
    rirs = room_impulse_responses(room, mics, [s.position_m for s in sources], fs_hz)
    out = np.zeros((mics.shape[0], n))
    active = np.zeros(n, dtype=bool)
    for j, src in enumerate(sources):
        start = round(src.delay_s * fs_hz)
        dry = np.zeros(n)
        seg = np.asarray(src.signal, dtype=float)[: max(0, n - start)]
        dry[start : start + seg.size] = seg
        active[start : start + seg.size] |= np.abs(seg) > 0
        for m in range(mics.shape[0]):  # FFT convolution: ~100x faster than np.convolve on 1 s x 0.4 s RIRs
            out[m] += fftconvolve(dry, rirs[m][j])[:n]
    if snr_db is None:
        return out
    return add_sensor_noise(out, snr_db, active, rng or np.random.default_rng())


def add_sensor_noise(
    signals: FloatArray, snr_db: float, active: NDArray[np.bool_], rng: np.random.Generator
) -> FloatArray:
    """Add independent white noise to every mic (n_mics, n) at ``snr_db`` re the power over ``active`` samples."""
    sig_power = float(np.mean(signals[:, active] ** 2)) if active.any() else float(np.mean(signals**2))
    noise_power = sig_power / 10.0 ** (snr_db / 10.0)
    return np.asarray(signals + rng.normal(0.0, np.sqrt(noise_power), signals.shape), dtype=float)


def noise_burst(fs_hz: int, duration_s: float, rng: np.random.Generator) -> FloatArray:
    """White Gaussian noise burst, unit variance, with 5 ms raised-cosine on/off ramps."""
    x = rng.normal(size=round(duration_s * fs_hz))
    ramp = min(int(0.005 * fs_hz), x.size // 2)
    if ramp > 0:
        env = 0.5 - 0.5 * np.cos(np.pi * np.arange(ramp) / ramp)
        x[:ramp] *= env
        x[x.size - ramp :] *= env[::-1]
    return x


def clap(fs_hz: int, rng: np.random.Generator) -> FloatArray:
    """Hand-clap-like transient: 1 ms attack, ~8 ms exponential decay, band-passed 500-5000 Hz noise."""
    n = int(0.04 * fs_hz)
    t = np.arange(n) / fs_hz
    env = np.minimum(t / 0.001, 1.0) * np.exp(-t / 0.008)
    hi = min(5000.0, 0.45 * fs_hz)
    sos = butter(4, [500.0, hi], btype="bandpass", fs=fs_hz, output="sos")
    x = sosfilt(sos, rng.normal(size=n)) * env
    return np.asarray(x / np.max(np.abs(x)), dtype=float)


def synthetic_speech(fs_hz: int, duration_s: float, rng: np.random.Generator) -> FloatArray:
    """Speech-like fallback when espeak-ng is absent (deterministic for a given ``rng``).

    A glottal pulse train (f0 gliding 100-220 Hz) and, for ~25 % of the syllables, white noise (fricatives)
    excite three formant resonators (F1 300-800, F2 900-2300, F3 2400-3000 Hz) that change every syllable;
    a 4 Hz syllable envelope with short pauses shapes the result.
    """
    n = round(duration_s * fs_hz)
    out = np.zeros(n)
    syl = int(0.25 * fs_hz)
    for start in range(0, n, syl):
        m = min(syl, n - start)
        voiced = rng.random() > 0.25
        if voiced:
            f0 = rng.uniform(100.0, 220.0) * np.linspace(1.0, rng.uniform(0.8, 1.2), m)
            phase = np.cumsum(f0 / fs_hz)
            src = (np.diff(np.floor(phase), prepend=0.0) > 0).astype(float)
        else:
            src = 0.3 * rng.normal(size=m)
        for lo, hi in ((300, 800), (900, 2300), (2400, 3000)):
            f = min(rng.uniform(lo, hi), 0.45 * fs_hz)
            r = np.exp(-np.pi * 100.0 / fs_hz)
            a = [1.0, -2.0 * r * np.cos(2.0 * np.pi * f / fs_hz), r * r]
            src = src + 0.5 * lfilter([1.0 - r], a, src)
        env = np.sin(np.pi * np.arange(m) / m) ** 2 * (rng.random() > 0.1)
        out[start : start + m] = src * env
    peak = np.max(np.abs(out))
    return np.asarray(out / peak if peak > 0 else out, dtype=float)


def espeak_speech(text: str, fs_hz: int, speed_wpm: int = 160, pitch: int = 50) -> FloatArray | None:
    """Speech for ``text`` synthesised by the espeak-ng binary, resampled to ``fs_hz``; None if absent."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "speech.wav"
        cmd = [exe, "-s", str(speed_wpm), "-p", str(pitch), "-w", str(wav), text]
        subprocess.run(cmd, check=True, capture_output=True, timeout=30)
        data, rate = sf.read(str(wav), dtype="float64", always_2d=True)
    x = resample_poly(data[:, 0], fs_hz, int(rate))
    peak = np.max(np.abs(x))
    return np.asarray(x / peak if peak > 0 else x, dtype=float)


def make_signal(kind: str, fs_hz: int, duration_s: float, rng: np.random.Generator) -> FloatArray:
    """A dry source signal of ``kind`` in :data:`SIGNAL_KINDS` (speech: espeak-ng, else the fallback), or
    the first ``duration_s`` of an audio file when ``kind`` is its path (looped if the file is shorter)."""
    if Path(kind).suffix.lower() in AUDIO_SUFFIXES:
        return np.resize(load_signal(kind, fs_hz), round(duration_s * fs_hz))
    if kind == "noise":
        return noise_burst(fs_hz, duration_s, rng)
    if kind == "clap":
        return clap(fs_hz, rng)
    if kind == "speech":
        text = SPEECH_TEXTS[int(rng.integers(len(SPEECH_TEXTS)))]
        speech = espeak_speech(text, fs_hz, int(rng.integers(140, 190)), int(rng.integers(25, 75)))
        if speech is None:
            return synthetic_speech(fs_hz, duration_s, rng)
        return speech[: round(duration_s * fs_hz)]
    raise ValueError(f"unknown signal kind {kind!r}; choose one of {SIGNAL_KINDS} or an audio file's path")


def load_signal(path: str | Path, fs_hz: int) -> FloatArray:
    """A mono source signal from a WAV/FLAC file (first channel), resampled to ``fs_hz``."""
    data, rate = sf.read(str(path), dtype="float64", always_2d=True)
    x = data[:, 0]
    return np.asarray(x if int(rate) == fs_hz else resample_poly(x, fs_hz, int(rate)), dtype=float)
