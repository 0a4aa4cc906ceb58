"""Where a DOA agent's microphone audio comes from: a live device or a recording.

Every source yields ``AudioBlock``s of shape (n_mics, n_samples) in [-1, 1],
stamped with the wall-clock capture time of the block's centre. Channels are
picked with a channel map (``channels[i]`` is the device or file channel of
array microphone ``i``), so the array's mic order never depends on wiring.
"""

from __future__ import annotations

import logging
import queue
import threading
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
        raise AudioError(f"the array has {n_mics} mics but the channel map lists {len(chosen)} channels "
                         f"({','.join(map(str, chosen))}): give one channel per mic, in array order")
    if available < n_mics:
        raise AudioError(f"{what} has {available} channels; the array needs {n_mics}, one per mic: record all "
                         "mics, or choose the array that was recorded (--array)")
    bad = [c for c in chosen if not 0 <= c < available]
    if bad:
        raise AudioError(f"channel {bad[0]} of the channel map {','.join(map(str, chosen))} does not exist: {what} "
                         f"has {available} channels, numbered 0 to {available - 1}; fix --channels")
    if len(set(chosen)) != len(chosen):
        raise AudioError(f"the channel map {','.join(map(str, chosen))} lists a channel twice; each mic needs its own")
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


#: A live stream that delivers nothing for this long is taken as lost (some backends keep a stream of an
#: unplugged USB device "active" but silent).
STALL_S = 3.0
#: While the device is lost, it is looked for by name this often.
REOPEN_S = 2.0


class LiveSource:
    """Capture from a sound device chosen by name, stamped from the audio clock mapped to wall time.

    A device that goes away (unplugged, a driver reset) is looked for again by name every :data:`REOPEN_S`
    and capture resumes once it is back. ``counters`` (optional) counts ``audio_overflows`` (PortAudio lost
    input), ``audio_blocks_dropped`` (the agent fell behind), ``device_lost`` and ``device_reopened``.
    :meth:`blocks` ends when ``stop`` is set or the source is closed.
    """

    def __init__(self, device: str, n_mics: int, fs_hz: int, block_s: float, channels: Sequence[int] = (),
                 counters: Any = None, stop: threading.Event | None = None) -> None:
        self._sd = import_sounddevice()
        self._device, self._n_mics, self._wanted_channels = device, n_mics, tuple(channels)
        self.fs_hz = fs_hz
        self._block = max(1, round(block_s * fs_hz))
        self._queue: queue.Queue[tuple[float, NDArray[np.float32]]] = queue.Queue(maxsize=64)
        self._counters = counters
        self._stop = stop or threading.Event()
        self._closed = False
        self._open()

    def _open(self) -> None:
        """Find the device by name and start a stream on it (``AudioError`` when it is not there)."""
        channels = self._wanted_channels
        index, available = find_device(self._sd, self._device, max(list(channels) or [self._n_mics - 1]) + 1)
        self._channels = channel_map(channels, self._n_mics, available, f"device {self._device!r}")
        self._stream = self._sd.InputStream(device=index, channels=available, samplerate=self.fs_hz,
                                            blocksize=self._block, dtype="float32", callback=self._on_audio)
        self._stream.start()
        # PortAudio's stream clock -> wall clock; re-read once the stream runs.
        self._offset_s = time.time() - float(self._stream.time)
        log.info("capturing %s at %d Hz, channels %s", self._device, self.fs_hz, self._channels)

    def _count(self, name: str) -> None:
        if self._counters is not None:
            self._counters.inc(name)

    def _on_audio(self, indata: NDArray[np.float32], frames: int, time_info: Any, status: Any) -> None:
        if status and getattr(status, "input_overflow", False):
            self._count("audio_overflows")
        adc = float(getattr(time_info, "inputBufferAdcTime", 0.0) or 0.0)
        try:
            self._queue.put_nowait((adc, indata.copy()))
        except queue.Full:
            self._count("audio_blocks_dropped")  # the agent is behind; dropping beats blocking the audio thread

    def blocks(self) -> Iterator[AudioBlock]:
        last_audio = time.monotonic()
        while not (self._closed or self._stop.is_set()):
            if not self._stream.active or time.monotonic() - last_audio > STALL_S:
                self._reopen()
                last_audio = time.monotonic()
                continue
            try:
                adc, data = self._queue.get(timeout=0.5)
            except queue.Empty:
                continue
            last_audio = time.monotonic()
            start_s = adc + self._offset_s if adc > 0 else time.time() - data.shape[0] / self.fs_hz
            centre_ns = int((start_s + data.shape[0] / 2 / self.fs_hz) * 1e9)
            yield AudioBlock(centre_ns, np.ascontiguousarray(data[:, self._channels].T, dtype=np.float64))

    def _reopen(self) -> None:
        """Close the lost stream and look for the device by name until it is back (or the agent stops)."""
        self._count("device_lost")
        log.warning("device %r delivers no audio; looking for it by name every %.0f s", self._device, REOPEN_S)
        self._close_stream()
        port_audio_error = getattr(self._sd, "PortAudioError", OSError)
        while not (self._closed or self._stop.wait(REOPEN_S)):
            try:
                self._open()
            except (AudioError, port_audio_error) as exc:
                log.debug("device %r not back yet: %s", self._device, exc)
                continue
            self._count("device_reopened")
            return

    def _close_stream(self) -> None:
        try:
            self._stream.stop()
            self._stream.close()
        except Exception as exc:  # a stream whose device vanished may refuse to stop; it is dropped either way
            log.debug("closing the stream of %r: %s", self._device, exc)

    def close(self) -> None:
        self._closed = True
        self._close_stream()
