"""Settings of the clients (watch, view, status, record, replay, foxglove): light to import, for ``--help``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from doanet.common.config import ServiceConfig, require, setting
from doanet.common.keys import is_valid_id

STREAMS = ("doa", "pose", "slam")  # the recorded streams replay can publish


@dataclass(frozen=True)
class WatchConfig(ServiceConfig):
    scene: str = setting("", "scene file: also show truth and error")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    duration_s: float = setting(0.0, "stop after this many seconds (0: until Ctrl-C)")
    summary_json: str = setting("", "also write the summary to this JSON file")

    def validate(self) -> None:
        super().validate()
        require(self.duration_s >= 0, "duration_s", "must be >= 0")


@dataclass(frozen=True)
class ViewConfig(ServiceConfig):
    out: str = setting("doanet-view.png", "PNG file the picture is written to")
    room_m: tuple[float, ...] = setting((6.0, 5.0), "size of the area shown, x,y (default: the scene's room)")
    scene: str = setting("", "scene file: also show the true source positions")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    fps: float = setting(2.0, "at most this many redraws per second")
    duration_s: float = setting(0.0, "stop after this many seconds (0: until Ctrl-C)")

    def validate(self) -> None:
        super().validate()
        require(len(self.room_m) == 2 and min(self.room_m) > 0, "room_m", "must be two positive lengths x,y")
        require(0 < self.fps <= 30, "fps", "must be in (0, 30]")
        require(self.out.lower().endswith(".png"), "out", "must be a .png file")


@dataclass(frozen=True)
class StatusConfig(ServiceConfig):
    timeout_s: float = setting(2.0, "how long to wait for answers")
    expect: str = setting("", "ROLE or ROLE/ID (e.g. doa-agent/kinect-sw): exit 1 unless it is alive; a "
                              "container health check")

    def validate(self) -> None:
        super().validate()
        require(self.timeout_s > 0, "timeout_s", "must be > 0")
        role, _, service_id = self.expect.partition("/")
        require(not self.expect or (is_valid_id(role) and (not service_id or is_valid_id(service_id))), "expect",
                f"{self.expect!r} must be ROLE or ROLE/ID")


@dataclass(frozen=True)
class RecordConfig(ServiceConfig):
    file: str = setting("", "MCAP file to write", positional=True)
    duration_s: float = setting(0.0, "stop after this many seconds (0: until Ctrl-C)")
    sources: bool = setting(True, "also record the fusion's estimates (doanet/{site}/sources)")
    scene: str = setting("", "scene file: also record the true sources and robots in the 3-D scene")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")

    def validate(self) -> None:
        super().validate()
        require(bool(self.file), "file", "give the MCAP file to write")
        require(Path(self.file).parent.is_dir(), "file", f"folder of {self.file!r} does not exist")
        require(self.duration_s >= 0, "duration_s", "must be >= 0")


@dataclass(frozen=True)
class ReplayConfig(ServiceConfig):
    file: str = setting("", "MCAP file written by doanet record", positional=True)
    speed: float = setting(1.0, "playback speed: 1 as recorded, 10 ten times faster, 0 as fast as possible")
    streams: tuple[str, ...] = setting(("doa", "pose"), "which recorded streams to publish: doa, pose, slam")
    wait_s: float = setting(0.5, "pause after declaring publishers, so that routes to subscribers exist")

    def validate(self) -> None:
        super().validate()
        require(Path(self.file).is_file(), "file", f"no such recording {self.file!r}")
        require(self.speed >= 0, "speed", "must be >= 0 (0: as fast as possible)")
        require(set(self.streams) <= set(STREAMS), "streams", f"must be among {sorted(STREAMS)}")
        require(self.wait_s >= 0, "wait_s", "must be >= 0")


@dataclass(frozen=True)
class FoxgloveConfig(ServiceConfig):
    port: int = setting(8765, "WebSocket port of the Foxglove server (0: a free one)")
    host: str = setting("127.0.0.1", "address the server binds (0.0.0.0 exposes it to the network)")
    scene: str = setting("", "scene file: also show the true sources and robots")
    scene_epoch_ns: int = setting(0, "wall time (ns) at which scene time is 0")
    duration_s: float = setting(0.0, "stop after this many seconds (0: until Ctrl-C)")

    def validate(self) -> None:
        super().validate()
        require(0 <= self.port < 65536, "port", "must be a TCP port (0: a free one)")
        require(bool(self.host), "host", "give the address to bind, e.g. 127.0.0.1")
        require(self.duration_s >= 0, "duration_s", "must be >= 0")
