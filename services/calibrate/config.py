"""Settings of ``doanet calibrate sigma`` (light to import, for ``--help``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from doanet.common import keys
from doanet.common.config import ConfigError, ServiceConfig, require, setting
from doanet.services.pose_agent.config import DEFAULT_BOARD_POSE

if TYPE_CHECKING:
    from doanet.common.geometry import Pose
    from doanet.services.pose_agent.board import Board

SENSOR_ID = "kinect"


@dataclass(frozen=True)
class SigmaConfig(ServiceConfig):
    source: str = setting("sim", "where pairs come from: sim (in-process), live (zenoh) or file")
    sensor_id: str = setting(SENSOR_ID, "the DOA sensor being calibrated")
    board: str = setting("9x6", "checkerboard inner corners COLSxROWS")
    square_m: float = setting(0.1, "checkerboard square size in metres")
    board_pose: str = setting(DEFAULT_BOARD_POSE, "T_world_board: 'x y z facing_yaw_deg' (an upright board) "
                                                  "or 'x y z qx qy qz qw'")
    speaker_board_m: str = setting("", "CB_SPK in the board frame, 'x y z' in metres (default: the centre of "
                                       "the white square nearest the board centre)")
    duration_s: float = setting(60.0, "source=live: how long to collect")
    max_pairs: int = setting(0, "source=live: stop after this many pairs (0: run for duration_s)")
    pairs_file: str = setting("", "source=file: pairs (JSON lines) to analyse")
    save_pairs: str = setting("", "also write the pairs to this JSON-lines file")
    max_gap_s: float = setting(0.15, "a DOA is paired only between two poses at most this far apart")
    class_deg: float = setting(5.0, "width of the estimated-angle classes (fig. 6.6)")
    front_only: bool = setting(True, "drop pairs whose speaker is behind the sensor (linear arrays)")
    out_dir: str = setting("calibration", "folder for sigma_report.json, fig65.png and fig66.png")
    plots: bool = setting(True, "write the figures")
    stops: int = setting(400, "source=sim: cart stops (the thesis had n = 400)")
    sim_sigma_deg: float = setting(5.0, "source=sim: true sigma of the simulated DOAs (sim_doa=bearings)")
    sim_doa: str = setting("bearings", "source=sim: DOAs from the bearings simulator, or audio: the Kinect's mics "
                           "simulated in a room around the setup, through the DOA pipeline")
    sim_rt60_s: float = setting(0.4, "source=sim, sim_doa=audio: the room's reverberation time")
    seed: int = setting(0, "source=sim: random seed")

    def validate(self) -> None:
        super().validate()
        require(self.source in ("sim", "live", "file"), "source", "must be sim, live or file")
        require(keys.is_valid_id(self.sensor_id), "sensor_id", "not a valid id")
        require(self.source != "file" or bool(self.pairs_file), "pairs_file", "source=file needs a pairs file")
        require(self.duration_s > 0 and self.max_gap_s > 0 and self.class_deg > 0, "duration_s/max_gap_s/class_deg",
                "must be > 0")
        require(self.stops >= 2 and self.sim_sigma_deg > 0, "stops/sim_sigma_deg", "need >= 2 stops, sigma > 0")
        require(self.sim_doa in ("bearings", "audio"), "sim_doa", "must be bearings or audio")
        require(self.sim_rt60_s >= 0, "sim_rt60_s", "must be >= 0")
        try:
            self.board_model()
            self.T_world_board()
            self.speaker_world()
        except ValueError as exc:
            raise ConfigError(f"config key 'board' / 'board_pose' / 'speaker_board_m': {exc}") from None

    # The parsers (numpy, scipy) are imported when a config is checked, not when --help is printed.
    def board_model(self) -> Board:
        from doanet.services.pose_agent.board import Board, parse_board_size

        return Board(*parse_board_size(self.board), self.square_m)

    def T_world_board(self) -> Pose:
        from doanet.services.pose_agent.board import parse_board_pose

        return parse_board_pose(self.board_pose)

    def speaker_world(self) -> tuple[float, float, float]:
        """CB_SPK in the world frame, metres."""
        import numpy as np

        from doanet.services.pose_agent.board import parse_numbers

        board = self.board_model()
        local = parse_numbers(self.speaker_board_m, "speaker_board_m") or board.square_center(
            *board.center_white_square())
        if len(local) != 3:
            raise ValueError(f"speaker_board_m {self.speaker_board_m!r} must be 3 numbers x y z")
        p = self.T_world_board().transform_points(np.asarray(local, dtype=float))
        return (float(p[0]), float(p[1]), float(p[2]))
