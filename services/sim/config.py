"""Settings of ``doanet demo`` (light to import, for ``--help``)."""

from __future__ import annotations

from dataclasses import dataclass

from doanet.common.config import ServiceConfig, require, setting
from doanet.common.resources import data_path

DEFAULT_SCENE = data_path("scenes/default.toml")


@dataclass(frozen=True)
class DemoConfig(ServiceConfig):
    scene: str = setting(str(DEFAULT_SCENE), "scene to simulate")
    duration_s: float = setting(20.0, "how long to watch the estimates")
    port: int = setting(0, "router port on 127.0.0.1 (0: a free one)")
    log_dir: str = setting("", "where the services' logs go (default: a temporary folder)")
    doa_source: str = setting("sim", "DOA agents' source: sim (simulated audio) or bearings (geometric)")
    dims: int = setting(2, "localize in 2 or 3 dimensions (3 needs arrays that give elevation: three_d.toml)")
    seed: int = setting(-1, "DOA agents' noise seed (-1: each agent's default); benchmarks/demos.py sets it per run")

    def validate(self) -> None:
        super().validate()
        require(self.duration_s > 0, "duration_s", "must be > 0")
        require(0 <= self.port < 65536, "port", "must be a TCP port")
        require(self.doa_source in ("sim", "bearings"), "doa_source", "must be sim or bearings")
        require(self.dims in (2, 3), "dims", "must be 2 or 3")
