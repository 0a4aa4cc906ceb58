"""Live capture against a fake PortAudio: channel map, timestamps, and a device that is unplugged and back."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from doanet.common.counters import Counters
from doanet.services.doa_agent import audio

FS_HZ = 16000


class FakeSd:
    """What LiveSource uses of sounddevice: a device list and callback InputStreams fed by a thread."""

    class PortAudioError(Exception):
        pass

    def __init__(self) -> None:
        self.plugged = True
        self.streams: list[FakeSd.InputStream] = []
        sd = self

        class InputStream:
            def __init__(self, device: int, channels: int, samplerate: int, blocksize: int, dtype: str,
                         callback: Any) -> None:
                if not sd.plugged:
                    raise FakeSd.PortAudioError("device unavailable")
                self.channels, self.blocksize, self.callback = channels, blocksize, callback
                self.active, self.silent, self.time = False, False, 100.0
                sd.streams.append(self)

            def start(self) -> None:
                self.active = True
                threading.Thread(target=self._run, daemon=True).start()

            def _run(self) -> None:
                n = 0
                while self.active:
                    if not self.silent:
                        data = np.tile(np.arange(self.channels, dtype=np.float32) / 10, (self.blocksize, 1))
                        self.callback(data, self.blocksize, SimpleNamespace(inputBufferAdcTime=self.time), None)
                        n += 1
                        self.time += self.blocksize / FS_HZ
                    time.sleep(self.blocksize / FS_HZ)

            def stop(self) -> None:
                self.active = False

            def close(self) -> None:
                self.active = False

        self.InputStream = InputStream

    def query_devices(self) -> list[dict[str, Any]]:
        mic = {"name": "ReSpeaker 4 Mic Array (UAC1.0)", "max_input_channels": 6}
        return [{"name": "HDA Intel", "max_input_channels": 2}] + ([mic] if self.plugged else [])


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> Iterator[FakeSd]:
    sd = FakeSd()
    monkeypatch.setattr(audio, "import_sounddevice", lambda: sd)
    monkeypatch.setattr(audio, "REOPEN_S", 0.05)
    monkeypatch.setattr(audio, "STALL_S", 0.3)
    yield sd
    for stream in sd.streams:
        stream.active = False


def _take(blocks: Iterator[audio.AudioBlock], n: int) -> list[audio.AudioBlock]:
    return [next(blocks) for _ in range(n)]


def test_blocks_follow_the_channel_map_and_the_audio_clock(fake: FakeSd) -> None:
    source = audio.LiveSource("respeaker", 4, FS_HZ, 0.01, channels=(1, 2, 3, 4))
    first, second = _take(source.blocks(), 2)
    source.close()
    assert first.samples.shape == (4, 160) and np.allclose(first.samples[:, 0], [0.1, 0.2, 0.3, 0.4])
    assert abs(first.t_ns / 1e9 - time.time()) < 1.0
    assert second.t_ns - first.t_ns == pytest.approx(10_000_000, abs=1000)  # 160 samples at 16 kHz


@pytest.mark.parametrize("how", ["stream ends", "stream falls silent"])
def test_an_unplugged_device_is_found_again_by_name(fake: FakeSd, how: str) -> None:
    counters = Counters(audio.log)
    source = audio.LiveSource("respeaker", 4, FS_HZ, 0.01, counters=counters)
    blocks = source.blocks()
    _take(blocks, 3)
    fake.plugged = False
    if how == "stream ends":
        fake.streams[-1].active = False
    else:
        fake.streams[-1].silent = True
    threading.Timer(0.5, lambda: setattr(fake, "plugged", True)).start()
    after = _take(blocks, 3)  # waits through the outage, then capture resumes on a new stream
    source.close()
    assert len(fake.streams) == 2 and counters.get("device_lost") == 1 and counters.get("device_reopened") == 1
    assert after[0].samples.shape == (4, 160)


def test_stop_ends_the_wait_for_a_lost_device(fake: FakeSd) -> None:
    stop = threading.Event()
    source = audio.LiveSource("respeaker", 4, FS_HZ, 0.01, stop=stop)
    blocks = source.blocks()
    _take(blocks, 1)
    fake.plugged = False
    fake.streams[-1].active = False
    threading.Timer(0.3, stop.set).start()
    t0 = time.monotonic()
    rest = list(blocks)  # ends once stop is set, though the device never came back
    assert time.monotonic() - t0 < 2.0 and len(rest) <= 64
    source.close()
