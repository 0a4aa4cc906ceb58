"""The ``sim`` audio source: a DOA agent synthesises its own microphones from the scene.

For each block it takes the sensor's true pose and the positions of the
scene's sources at the block's time, computes the room impulse responses of
the scene's shoebox room (image sources, pyroomacoustics) and convolves each
source's dry signal with them, then adds white sensor noise. Audio never
leaves the agent: only its DOAs do.

Levels: sensor noise is ``noise_dbfs`` on every mic; each source is scaled so
that its direct path 2 m away stands ``snr_db`` above that noise. A source's
dry signal is a seeded loop, the same for every agent, silent outside the
scene's ``active`` intervals; sample ``k`` is wall time ``epoch + k / fs``.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray
from scipy.signal import fftconvolve

from doanet.common.acoustics import Room, make_signal, mic_positions_world, room_impulse_responses
from doanet.common.scene import Scene
from doanet.services.doa_agent.audio import AudioBlock

LOOP_S = 4.0
REFERENCE_M = 2.0
MOVE_TOLERANCE_M = 0.01


class SceneAudio:
    """Blocks of simulated microphone signals for one sensor of a scene, paced to the wall clock."""

    def __init__(self, scene: Scene, sensor_id: str, mic_positions_m: NDArray[np.float64], fs_hz: int,
                 block_s: float, rate_hz: float, snr_db: float = 25.0, noise_dbfs: float = -70.0,
                 max_order: int | None = 12, seed: int = 0) -> None:
        self.fs_hz = fs_hz
        self._scene = scene
        self._sensor_id = sensor_id
        self._mics = np.asarray(mic_positions_m, dtype=float)
        self._n = max(1, round(block_s * fs_hz))
        self._period_ns = int(1e9 / rate_hz)
        self._room = Room(scene.room_m, scene.rt60_s)
        self._max_order = max_order
        self._noise_std = 10.0 ** (noise_dbfs / 20.0)
        self._rng = np.random.default_rng(seed)
        self._loops = {s.source_id: self._loop(s.source_id, s.signal, snr_db) for s in scene.sources}
        self._rir_key: tuple[float, ...] | None = None
        self._rirs: list[list[NDArray[np.float64]]] = []

    def _loop(self, source_id: str, kind: str, snr_db: float) -> NDArray[np.float64]:
        rng = np.random.default_rng(zlib.crc32(source_id.encode()))
        n = round(LOOP_S * self.fs_hz)
        if kind == "clap":
            dry = np.zeros(n)
            for start in range(0, n, n // 4):
                c = make_signal("clap", self.fs_hz, 0.25, rng)[: n - start]
                dry[start : start + c.size] += c
        else:
            dry = np.resize(make_signal(kind, self.fs_hz, LOOP_S, rng), n)
        rms = float(np.sqrt(np.mean(dry**2))) or 1.0
        direct_amplitude = self._noise_std * 10.0 ** (snr_db / 20.0)
        return dry * (direct_amplitude * 4 * np.pi * REFERENCE_M / rms)

    def block_at(self, start_ns: int) -> AudioBlock:
        """The microphone signals (n_mics, n) of the block that starts at wall time ``start_ns``."""
        centre_ns = start_ns + int(self._n / 2 / self.fs_hz * 1e9)
        pose = self._scene.sensor_pose(self._sensor_id, centre_ns)
        mics = mic_positions_world(self._mics, pose.position_m, pose.orientation_xyzw)
        t_s = self._scene.scene_time(centre_ns)
        sources = [(s, s.trajectory.position_at(t_s)) for s in self._scene.sources]
        rirs = self._impulse_responses(mics, [p for _, p in sources])
        k0 = (start_ns - self._scene.epoch_ns) * self.fs_hz // 1_000_000_000
        out = self._rng.normal(0.0, self._noise_std, (self._mics.shape[0], self._n))
        for j, (spec, _) in enumerate(sources):
            tail = max(len(rirs[m][j]) for m in range(len(rirs)))
            dry = self._dry(spec.source_id, k0 - tail + 1, self._n + tail - 1)
            if not dry.any():
                continue
            for m in range(len(rirs)):
                wet = fftconvolve(dry, rirs[m][j])
                out[m] += wet[tail - 1 : tail - 1 + self._n]
        return AudioBlock(centre_ns, out)

    def _dry(self, source_id: str, k_start: int, n: int) -> NDArray[np.float64]:
        """Dry samples ``[k_start, k_start + n)``: the loop, zero where the scene says it is silent."""
        k = np.arange(k_start, k_start + n)
        loop = self._loops[source_id]
        dry = loop[np.mod(k, loop.size)]
        spec = next(s for s in self._scene.sources if s.source_id == source_id)
        if spec.active:
            t_s = np.mod(k / self.fs_hz, self._scene.period_s)
            on = np.zeros(n, dtype=bool)
            for a, b in spec.active:
                on |= (t_s >= a) & (t_s < b)
            dry = np.where(on, dry, 0.0)
        return np.asarray(dry, dtype=float)

    def _impulse_responses(self, mics: NDArray[np.float64], sources: list[NDArray[np.float64]]
                           ) -> list[list[NDArray[np.float64]]]:
        key = tuple(np.round(np.concatenate([mics.ravel(), *sources]) / MOVE_TOLERANCE_M).tolist())
        if key != self._rir_key:
            clipped = [np.clip(p, 0.05, np.asarray(self._room.size_m) - 0.05) for p in sources]
            self._rirs = room_impulse_responses(self._room, mics, clipped, self.fs_hz, self._max_order)
            self._rir_key = key
        return self._rirs

    def blocks(self) -> Iterator[AudioBlock]:
        """One block per period on the wall-clock grid, each delivered once its last sample is 'captured'."""
        next_start = (time.time_ns() // self._period_ns + 1) * self._period_ns
        while True:
            ready_ns = next_start + int(self._n / self.fs_hz * 1e9)
            time.sleep(max(0.0, (ready_ns - time.time_ns()) / 1e9))
            yield self.block_at(next_start)
            next_start += self._period_ns
            behind = (time.time_ns() - next_start) // self._period_ns
            if behind > 0:  # skip blocks we cannot make in time rather than fall further behind
                next_start += behind * self._period_ns

    def close(self) -> None:
        pass
