"""The doa-agent's settings, shared by the service and ``doanet doa analyze``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from doanet.common import keys
from doanet.common.config import ConfigError, ServiceConfig, require, setting

if TYPE_CHECKING:
    from doanet.common.doa.arrays import MicArray
    from doanet.common.doa.processor import DoaConfig

SOURCES = ("bearings", "sim", "file", "live")
METHODS = ("srp", "music")
# common.doa.arrays.ARRAYS, spelled out so that --help does not import the DOA pipeline (a test keeps them equal).
ARRAYS = ("composite_3d", "kinect", "nao_v4", "respeaker_4mic", "respeaker_6mic")


def _nfft(fs_hz: int) -> int:
    """STFT frame length for a sample rate: 32 ms at 16 kHz."""
    return 512 if fs_hz <= 24000 else 1024


@dataclass(frozen=True)
class ProcessingConfig(ServiceConfig):
    """Array and processing settings (MUSIC/SRP-PHAT), common to every audio path."""

    array: str = setting("", f"array geometry: {', '.join(sorted(ARRAYS))} or custom (default: the scene's)")
    mic_positions_m: tuple[float, ...] = setting((), "array=custom: x,y,z of every mic in the sensor frame")
    fs_hz: int = setting(16000, "sample rate of the audio")
    block_s: float = setting(0.1, "length of one analysed block")
    method: str = setting("srp", "spatial spectrum: srp (SRP-PHAT) or music (normalised MUSIC)")
    band: tuple[float, ...] = setting((300.0, 7800.0), "analysed band LO HI, Hz", nargs=2)
    hop: int = setting(0, "STFT frame advance, samples (0: a quarter frame; half a frame is faster, less accurate)")
    weighting: str = setting("onset", "time-frequency weighting: onset (direct-path bins) or none")
    max_sources: int = setting(2, "at most this many DOAs per block (each further one >= 20 deg from the others)")
    threshold_db: float = setting(-60.0, "sound-event gate on band power, dBFS (audio_signal_power_threshold)")
    hysteresis_db: float = setting(6.0, "the gate closes this far below the threshold")
    grid_step_deg: float = setting(1.0, "direction grid step")

    def validate(self) -> None:
        super().validate()
        require(self.array in ("", "custom", *ARRAYS), "array", f"must be one of {sorted(ARRAYS)} or custom")
        require(self.array != "custom" or (len(self.mic_positions_m) % 3 == 0 and len(self.mic_positions_m) >= 6),
                "mic_positions_m", "array=custom needs x,y,z for at least two mics")
        require(self.block_s > 0 and self.fs_hz > 0, "block_s", "block_s and fs_hz must be > 0")
        require(len(self.band) == 2, "band", "must be two frequencies LO HI")
        require(0 <= self.hop <= _nfft(self.fs_hz), "hop", f"must be in [0, nfft = {_nfft(self.fs_hz)}] samples")
        require(self.method in METHODS, "method", f"{self.method!r}: choose one of {', '.join(METHODS)}")
        require(self.weighting in ("onset", "none"), "weighting", f"{self.weighting!r}: choose onset or none")
        lo, hi = (self.band[0], self.band[1]) if len(self.band) == 2 else (0.0, 0.0)
        require(0 <= lo < hi, "band", f"{lo:g} {hi:g}: give LO HI in Hz with 0 <= LO < HI")
        require(hi <= self.fs_hz / 2, "band", f"{hi:g} Hz is above the Nyquist frequency {self.fs_hz / 2:g} Hz of "
                f"fs_hz={self.fs_hz}: lower the band's top (e.g. --band {lo:g} {self.fs_hz * 0.4875:g})")
        require(0.05 <= self.grid_step_deg <= 30, "grid_step_deg", "must be in [0.05, 30] degrees")
        require(self.max_sources >= 1 and self.hysteresis_db >= 0, "max_sources/hysteresis_db", "must be >= 1, >= 0")
        try:
            self.processing()
        except ValueError as exc:
            raise ConfigError(f"config key 'method' or 'band': {exc}") from None

    # The DOA pipeline (numpy, scipy) is imported when a config is used, not when --help is printed.
    def mic_array(self, default: str = "kinect") -> MicArray:
        import numpy as np

        from doanet.common.doa.arrays import custom, get_array

        if self.array == "custom":
            return custom(np.reshape(self.mic_positions_m, (-1, 3)))
        return get_array(self.array or default)

    def processing(self) -> DoaConfig:
        from doanet.common.doa.processor import DoaConfig

        nfft = _nfft(self.fs_hz)
        return DoaConfig(fs_hz=self.fs_hz, nfft=nfft, hop=self.hop or nfft // 4,
                         band_hz=(self.band[0], self.band[1]), method=self.method, weighting=self.weighting,  # type: ignore[arg-type]
                         grid_step_deg=self.grid_step_deg, max_sources=self.max_sources,
                         threshold_db=self.threshold_db, hysteresis_db=self.hysteresis_db)


@dataclass(frozen=True)
class DoaAgentConfig(ProcessingConfig):
    sensor_id: str = setting("sensor", "id of the microphone array this agent runs")
    source: str = setting("bearings", f"DOA source: {', '.join(SOURCES)}")
    rate_hz: float = setting(10.0, "analysed blocks per second (bearings, sim)")
    sigma_deg: float = setting(0.0, "bearing sigma published with every frame (0: the scene's, else 5)")
    scene: str = setting("", "scene file (bearings, sim)")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    file: str = setting("", "source=file: WAV/FLAC recording")
    realtime: bool = setting(True, "source=file: replay at recorded speed (else as fast as possible)")
    device: str = setting("", "source=live: part of the input device's name, e.g. 'Kinect USB Audio'")
    channels: tuple[int, ...] = setting((), "device/file channel of each mic, in array order (default 0..n-1)")
    snr_db: float = setting(25.0, "source=sim: source level 2 m away over the sensor noise")
    noise_dbfs: float = setting(-70.0, "source=sim: white sensor noise level")
    max_order: int = setting(12, "source=sim: image-source order cap (0: what the RT60 asks for)")
    elevation: bool = setting(False, "source=bearings: also report elevation")
    detection_prob: float = setting(1.0, "source=bearings: probability that a sounding source is heard")
    seed: int = setting(-1, "noise seed (-1: random)")

    def validate(self) -> None:
        super().validate()
        require(keys.is_valid_id(self.sensor_id), "sensor_id", "not a valid id")
        require(self.source in SOURCES, "source", f"must be one of {SOURCES}")
        require(0 < self.rate_hz <= 1000, "rate_hz", "must be in (0, 1000]")
        require(0 <= self.sigma_deg <= 180, "sigma_deg", "must be in [0, 180]")
        require(self.source not in ("bearings", "sim") or bool(self.scene), "scene",
                f"source={self.source} needs a scene file")
        require(self.source != "file" or bool(self.file), "file", "source=file needs a file")
        require(self.source != "live" or bool(self.device), "device", "source=live needs a device name")
        require(self.source != "sim" or self.rate_hz * self.block_s <= 1.0, "rate_hz",
                "source=sim: blocks of block_s at rate_hz would overlap")
        require(0 <= self.detection_prob <= 1, "detection_prob", "must be in [0, 1]")


@dataclass(frozen=True)
class AnalyzeConfig(ProcessingConfig):
    file: str = setting("", "WAV/FLAC recording with one channel per mic", positional=True)
    channels: tuple[int, ...] = setting((), "file channel of each mic, in array order (default 0..n-1)")
    sensor_id: str = setting("file", "sensor_id written into each line")
    sigma_deg: float = setting(5.0, "sigma_rad written into each line")

    def validate(self) -> None:
        super().validate()
        require(bool(self.file), "file", "give the recording to analyse")
