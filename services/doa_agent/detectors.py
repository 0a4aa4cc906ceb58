"""What turns a DOA agent's input into detections: the audio pipeline, or the geometric simulator."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass

from doanet.common.config import ConfigError
from doanet.common.counters import Counters
from doanet.common.doa.arrays import MicArray
from doanet.common.doa.processor import DoaProcessor
from doanet.common.extras import require_extra
from doanet.common.messages import Ambiguity, Detection
from doanet.common.scene import Scene, load_scene
from doanet.services.doa_agent.audio import (
    AudioError,
    AudioSource,
    FileSource,
    LiveSource,
    find_device,
    import_sounddevice,
)
from doanet.services.doa_agent.bearings import BearingSimulator
from doanet.services.doa_agent.config import DoaAgentConfig
from doanet.services.doa_agent.sim_audio import SceneAudio

DEFAULT_SIGMA_DEG = 5.0  # the Kinect's measured accuracy (thesis 6.2)


@dataclass(frozen=True)
class Sensor:
    """What every frame of this agent says about its sensor."""

    sensor_id: str
    sigma_rad: float
    ambiguity: Ambiguity
    mirror_normal: tuple[float, float, float] | None = None  # with ambiguity "mirror": the plane's normal


def audio_detections(processor: DoaProcessor, source: AudioSource) -> Iterator[tuple[int, tuple[Detection, ...]]]:
    """(capture time, detections) of every block of an audio source, through MUSIC/SRP-PHAT."""
    try:
        for block in source.blocks():
            analysis = processor.process(block.samples)
            yield block.t_ns, tuple(Detection(d.azimuth_rad, d.elevation_rad, d.power_db, d.score)
                                    for d in analysis.detections)
    finally:
        source.close()


def _scene(cfg: DoaAgentConfig) -> Scene | None:
    return load_scene(cfg.scene, cfg.scene_epoch_ns) if cfg.scene else None


def sensor_and_array(cfg: DoaAgentConfig) -> tuple[Sensor, MicArray, Scene | None]:
    """The sensor's sigma, ambiguity and array, from config then scene; bad ids stop start-up here."""
    scene = _scene(cfg)
    spec = scene.sensor(cfg.sensor_id)[1] if scene else None
    try:
        array = cfg.mic_array(default=spec.array if spec else "kinect")
    except ValueError as exc:
        raise ConfigError(f"config key 'array': {exc}") from None
    if cfg.sigma_deg > 0:
        sigma = math.radians(cfg.sigma_deg)
    else:
        sigma = spec.sigma_rad if spec else math.radians(DEFAULT_SIGMA_DEG)
    return Sensor(cfg.sensor_id, sigma, *published_ambiguity(array)), array, scene


def published_ambiguity(array: MicArray) -> tuple[Ambiguity, tuple[float, float, float] | None]:
    """The array's ambiguity for its frames, and the mirror plane's normal (sensor frame) with "mirror"."""
    return array.ambiguity, array.mirror_normal


def check_audio(cfg: DoaAgentConfig, array: MicArray) -> None:
    """Stop start-up with a clear message when the file or the device cannot serve this array."""
    if cfg.source == "sim":
        require_extra("pyroomacoustics")
    try:
        if cfg.source == "file":
            FileSource(cfg.file, array.n_mics, cfg.fs_hz, cfg.block_s, cfg.channels).close()
        elif cfg.source == "live":
            find_device(import_sounddevice(), cfg.device, max(list(cfg.channels) or [array.n_mics - 1]) + 1)
    except AudioError as exc:
        raise ConfigError(f"config key {'file' if cfg.source == 'file' else 'device'!r}: {exc}") from None


def make_audio_source(cfg: DoaAgentConfig, array: MicArray, scene: Scene | None, counters: Counters | None = None,
                      stop: threading.Event | None = None) -> AudioSource:
    if cfg.source == "file":
        return FileSource(cfg.file, array.n_mics, cfg.fs_hz, cfg.block_s, cfg.channels, cfg.realtime)
    if cfg.source == "live":
        return LiveSource(cfg.device, array.n_mics, cfg.fs_hz, cfg.block_s, cfg.channels, counters, stop)
    assert scene is not None
    return SceneAudio(scene, cfg.sensor_id, array.positions_m, cfg.fs_hz, cfg.block_s, cfg.rate_hz, cfg.snr_db,
                      cfg.noise_dbfs, cfg.max_order or None, max(cfg.seed, 0))


def make_bearings(cfg: DoaAgentConfig, sensor: Sensor, array: MicArray, scene: Scene) -> BearingSimulator:
    return BearingSimulator(scene, cfg.sensor_id, sensor.sigma_rad, sensor.ambiguity,
                            cfg.elevation and array.measures_elevation, cfg.detection_prob,
                            None if cfg.seed < 0 else cfg.seed)
