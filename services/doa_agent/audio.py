"""Where a DOA agent's microphone audio comes from: a live device or a recording.

Every source yields ``AudioBlock``s of shape (n_mics, n_samples) in [-1, 1],
stamped with the wall-clock capture time of the block's centre. Channels are
picked with a channel map (``channels[i]`` is the device or file channel of
array microphone ``i``), so the array's mic order never depends on wiring.
"""

from __future__ import annotations

import logging
import queue
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

log = logging.getLogger("doanet.doa_agent")


class AudioError(RuntimeError):
    """Audio that cannot be used: a missing library or device, or a file that does not fit the array."""


@dataclass(frozen=True, eq=False)
class AudioBlock:
    t_ns: int  # wall-clock capture time of the block's centre
    samples: NDArray[np.float64]  # (n_mics, n_samples)


class AudioSource(Protocol):
    fs_hz: int

    def blocks(self) -> Iterator[AudioBlock]: ...

    def close(self) -> None: ...


def channel_map(channels: Sequence[int], n_mics: int, available: int, what: str) -> list[int]:
    """Validate a channel map (empty: the first ``n_mics`` channels in order)."""
    chosen = list(channels) or list(range(n_mics))
    if len(chosen) != n_mics:
        raise AudioError(f"the array has {n_mics} mics but the channel map lists {len(chosen)} channels")
    if available < max(chosen) + 1 or min(chosen) < 0:
        raise AudioError(f"{what} has {available} channels; the array needs {n_mics} "
                         f"(channel map {chosen})")
    return chosen


class FileSource:
    """Replay of a WAV/FLAC recording, at real time or as fast as possible."""

    def __init__(self, path: str | Path, n_mics: int, fs_hz: int, block_s: float,
                 channels: Sequence[int] = (), realtime: bool = False, start_ns: int | None = None) -> None:
        import soundfile as sf

        try:
            info = sf.info(str(path))
        except Exception as exc:
            raise AudioError(f"cannot read audio file {str(path)!r}: {exc}") from None
        if info.samplerate != fs_hz:
            raise AudioError(f"{str(path)!r} is sampled at {info.samplerate} Hz; this array is configured for "
                             f"{fs_hz} Hz (set fs_hz, or resample the file)")
        self._channels = channel_map(channels, n_mics, info.channels, repr(str(path)))
        self._path = str(path)
        self.fs_hz = fs_hz
        self._block = max(1, round(block_s * fs_hz))
        self._realtime = realtime
        self._start_ns = time.time_ns() if start_ns is None else start_ns

    def blocks(self) -> Iterator[AudioBlock]:
        import soundfile as sf

        t0 = time.monotonic()
        for i, data in enumerate(sf.blocks(self._path, blocksize=self._block, dtype="float64", always_2d=True)):
            if data.shape[0] < self._block // 2:
                break  # a short tail carries too little to analyse
            centre_s = (i * self._block + data.shape[0] / 2) / self.fs_hz
            if self._realtime:
                time.sleep(max(0.0, t0 + (i + 1) * self._block / self.fs_hz - time.monotonic()))
            yield AudioBlock(self._start_ns + int(centre_s * 1e9), np.ascontiguousarray(data[:, self._channels].T))

    def close(self) -> None:
        pass


def import_sounddevice() -> Any:
    """sounddevice, or an ``AudioError`` that says how to install PortAudio."""
    try:
        import sounddevice
    except OSError as exc:
        raise AudioError(
            f"live capture needs the PortAudio library, which was not found ({exc}). Install it: "
            "'sudo apt-get install libportaudio2' (Debian/Ubuntu), 'brew install portaudio' (macOS), "
            "or run 'make demo' / 'make test' as root, which installs it") from None
    return sounddevice


def find_device(sd: Any, name: str, n_channels: int) -> tuple[int, int]:
    """(index, channel count) of the first input device whose name contains ``name`` (case-insensitive)."""
    devices = list(sd.query_devices())
    inputs = [(i, d) for i, d in enumerate(devices) if d.get("max_input_channels", 0) > 0]
    for i, d in inputs:
        if name.lower() in str(d["name"]).lower() and d["max_input_channels"] >= n_channels:
            return i, int(d["max_input_channels"])
    listing = "; ".join(f"{d['name']!r} ({d['max_input_channels']} ch)" for _, d in inputs) or "none"
    raise AudioError(f"no input device matching {name!r} with >= {n_channels} channels. "
                     f"Input devices available: {listing}. Set device to a part of one of these names.")


class LiveSource:
    """Capture from a sound device chosen by name, stamped from the audio clock mapped to wall time."""

    def __init__(self, device: str, n_mics: int, fs_hz: int, block_s: float, channels: Sequence[int] = ()) -> None:
        sd = import_sounddevice()
        wanted = max(list(channels) or [n_mics - 1]) + 1
        index, available = find_device(sd, device, wanted)
        self._channels = channel_map(channels, n_mics, available, f"device {device!r}")
        self.fs_hz = fs_hz
        self._queue: queue.Queue[tuple[float, NDArray[np.float32]]] = queue.Queue(maxsize=64)
        self._block = max(1, round(block_s * fs_hz))
        self._stream = sd.InputStream(device=index, channels=available, samplerate=fs_hz, blocksize=self._block,
                                      dtype="float32", callback=self._on_audio)
        self._stream.start()
        # PortAudio's stream clock -> wall clock; re-read once the stream runs.
        self._offset_s = time.time() - float(self._stream.time)
        log.info("capturing %s at %d Hz, channels %s", device, fs_hz, self._channels)

    def _on_audio(self, indata: NDArray[np.float32], frames: int, time_info: Any, status: Any) -> None:
        adc = float(getattr(time_info, "inputBufferAdcTime", 0.0) or 0.0)
        try:
            self._queue.put_nowait((adc, indata.copy()))
        except queue.Full:
            pass  # the agent is behind; dropping audio beats blocking the audio thread

    def blocks(self) -> Iterator[AudioBlock]:
        while self._stream.active:
            try:
                adc, data = self._queue.get(timeout=1.0)
            except queue.Empty:
                continue
            start_s = adc + self._offset_s if adc > 0 else time.time() - data.shape[0] / self.fs_hz
            centre_ns = int((start_s + data.shape[0] / 2 / self.fs_hz) * 1e9)
            yield AudioBlock(centre_ns, np.ascontiguousarray(data[:, self._channels].T, dtype=np.float64))

    def close(self) -> None:
        self._stream.stop()
        self._stream.close()
