"""The doa-agent's audio path: files, live devices (their failures), the scene simulation, over zenoh."""

from __future__ import annotations

import builtins
import json
import math
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import soundfile as sf
import zenoh

from doanet.common import keys
from doanet.common.codec import decode
from doanet.common.config import load_config
from doanet.common.doa.arrays import get_array
from doanet.common.geometry import world_point_to_bearing
from doanet.common.messages import DoaFrame
from doanet.common.scene import load_scene
from doanet.services.doa_agent import audio
from doanet.services.doa_agent import service as doa_service
from doanet.services.doa_agent.audio import AudioError, FileSource
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.doa_agent.sim_audio import SceneAudio
from doanet.services.sim.config import DEFAULT_SCENE
from tests.conftest import Collector, zenoh_config

SCENE = load_scene(DEFAULT_SCENE)
KINECT = get_array("kinect")


def _recording(path: Path, sensor_id: str = "kinect-sw", seconds: float = 1.0, fs: int = 16000,
               extra_channels: int = 0) -> float:
    """A WAV of what ``sensor_id`` hears in the default scene from scene time 1 s; returns the true azimuth."""
    sim = SceneAudio(SCENE, sensor_id, KINECT.positions_m, fs, 0.1, 10, snr_db=30, seed=1)
    blocks = [sim.block_at(int(1e9) + i * 100_000_000).samples for i in range(int(seconds * 10))]
    data = np.concatenate(blocks, axis=1)
    if extra_channels:
        data = np.vstack([data, np.zeros((extra_channels, data.shape[1]))])
    sf.write(path, (data / np.abs(data).max() * 0.5).T, fs)
    t = int(1.5e9)
    az, _, _ = world_point_to_bearing(SCENE.sensor_pose(sensor_id, t), SCENE.active_sources(t)[0][1])
    return az


def test_scene_audio_is_heard_from_the_true_direction() -> None:
    sim = SceneAudio(SCENE, "kinect-se", KINECT.positions_m, 16000, 0.1, 10, snr_db=25, seed=0)
    from doanet.common.doa.processor import DoaProcessor
    proc = DoaProcessor(KINECT)
    errors = []
    for i in range(8):
        block = sim.block_at(int(1e9) + i * 100_000_000)
        az, _, _ = world_point_to_bearing(SCENE.sensor_pose("kinect-se", block.t_ns),
                                          SCENE.active_sources(block.t_ns)[0][1])
        errors += [abs(math.degrees(det.azimuth_rad - az)) for det in proc.process(block.samples).detections]
    assert len(errors) >= 6  # the stream opens amid the sound: its first block has no quiet to measure noise by
    assert np.median(errors) < 4.0
    silent = sim.block_at(int(5.3e9))  # the speaker is moving, silent: noise only, no event
    assert proc.process(silent.samples).detections == ()


def test_doa_analyze_prints_one_json_line_per_block(tmp_path: Path) -> None:
    wav = tmp_path / "rec.wav"
    truth = _recording(wav)
    out = subprocess.run([sys.executable, "-m", "doanet", "doa", "analyze", str(wav), "--array", "kinect",
                          "--band", "300", "7800", "--method", "srp"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = [json.loads(line) for line in out.stdout.splitlines()]
    assert len(lines) == 10
    assert {"v", "sensor_id", "seq", "t_ns", "detections", "sigma_rad", "ambiguity"} <= set(lines[0])
    assert all(line["onset_bins"] > 0 and line["active_frames"] == line["n_frames"] == 9 for line in lines)
    assert lines[0]["ambiguity"] == "front_back" and lines[1]["t_ns"] - lines[0]["t_ns"] == 100_000_000
    azimuths = [d["azimuth_rad"] for line in lines for d in line["detections"]]
    assert len(azimuths) >= 8
    assert abs(math.degrees(float(np.median(azimuths)) - truth)) < 4.0


def test_wrong_channel_count_or_rate_is_refused(tmp_path: Path) -> None:
    wav = tmp_path / "two.wav"
    sf.write(wav, np.zeros((1600, 2)), 16000)
    with pytest.raises(AudioError, match="has 2 channels; the array needs 4"):
        FileSource(wav, 4, 16000, 0.1)
    wav48 = tmp_path / "rate.wav"
    sf.write(wav48, np.zeros((4800, 4)), 48000)
    with pytest.raises(AudioError, match="48000 Hz"):
        FileSource(wav48, 4, 16000, 0.1)
    with pytest.raises(AudioError, match="cannot read"):
        FileSource(tmp_path / "missing.wav", 4, 16000, 0.1)
    out = subprocess.run([sys.executable, "-m", "doanet", "doa", "analyze", str(wav)], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2 and "has 2 channels" in out.stderr and "Traceback" not in out.stderr


def test_channel_map_picks_the_array_channels(tmp_path: Path) -> None:
    wav = tmp_path / "six.wav"
    _recording(wav, seconds=0.2, extra_channels=2)
    src = FileSource(wav, 4, 16000, 0.1, channels=(0, 1, 2, 3))
    [first, *_] = list(src.blocks())
    assert first.samples.shape == (4, 1600)
    with pytest.raises(AudioError, match="channel map lists 3"):
        FileSource(wav, 4, 16000, 0.1, channels=(0, 1, 2))


def test_missing_portaudio_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    real_import = builtins.__import__

    def fake_import(name: str, *args: Any, **kwargs: Any) -> Any:
        if name == "sounddevice":
            raise OSError("PortAudio library not found")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(AudioError, match="libportaudio2"):
        audio.import_sounddevice()


def test_missing_device_lists_what_is_there() -> None:
    class FakeSd:
        @staticmethod
        def query_devices() -> list[dict[str, Any]]:
            return [{"name": "HDA Intel PCH: ALC3246 Analog", "max_input_channels": 2},
                    {"name": "HDMI output", "max_input_channels": 0},
                    {"name": "ReSpeaker 4 Mic Array (UAC1.0)", "max_input_channels": 6}]

    assert audio.find_device(FakeSd, "respeaker", 4) == (2, 6)
    with pytest.raises(AudioError, match="no input device matching 'Kinect USB Audio'") as info:
        audio.find_device(FakeSd, "Kinect USB Audio", 4)
    assert "ALC3246" in str(info.value) and "HDMI" not in str(info.value)


def test_file_replay_through_the_real_agent_over_zenoh(tmp_path: Path, router_endpoint: str, client: zenoh.Session,
                                                       collect: Callable[[str, Callable[[bytes], Any]], Collector]
                                                       ) -> None:
    wav = tmp_path / "rec.wav"
    truth = _recording(wav)
    frames = collect(keys.doa("lab", "k1"), lambda b: decode(b, DoaFrame))
    cfg = load_config(DoaAgentConfig, env={"DOANET_CONNECT": router_endpoint, "DOANET_SENSOR_ID": "k1",
                                           "DOANET_SOURCE": "file", "DOANET_FILE": str(wav),
                                           "DOANET_REALTIME": "false", "DOANET_ARRAY": "kinect"})
    stop = threading.Event()
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        # the agent ends by itself at the end of the file
        worker = threading.Thread(target=doa_service.run, args=(session, cfg, stop))
        worker.start()
        frames.wait_for(lambda items: len(items) >= 10, 20.0)
        worker.join(10)
    assert [f.seq for f in frames.items[:10]] == list(range(1, 11))
    azimuths = [d.azimuth_rad for f in frames.items for d in f.detections]
    assert abs(math.degrees(float(np.median(azimuths)) - truth)) < 4.0
    assert frames.items[0].sigma_rad == pytest.approx(math.radians(5.0))


def test_agent_with_no_such_device_stops_at_start_up_naming_it() -> None:
    out = subprocess.run([sys.executable, "-m", "doanet", "doa-agent", "--source", "live", "--device",
                          "Kinect USB Audio", "--sensor-id", "k1", "--connect", "tcp/127.0.0.1:1"],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 2, out.stderr
    assert "config key 'device'" in out.stderr and "Kinect USB Audio" in out.stderr
    assert "Traceback" not in out.stderr
