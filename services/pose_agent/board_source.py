"""The ``checkerboard`` pose source: one frame per tick, the board's pose, the chain to every DOA sensor.

It only ever publishes what it measured in the frame it just read: when the board is not found it logs
"board lost" once (with the reason), publishes nothing, and logs again when the board is back.
"""

from __future__ import annotations

import logging

from doanet.common.counters import Counters
from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.board_tracker import BoardTracker
from doanet.services.pose_agent.camera import CameraModel
from doanet.services.pose_agent.chain import board_chain
from doanet.services.pose_agent.checkerboard import BoardNotFound
from doanet.services.pose_agent.frames import FrameError, FrameSource
from doanet.services.pose_agent.sources import MeasuredPose

log = logging.getLogger("doanet.pose_agent.checkerboard")


class CheckerboardSource:
    """``T_world_sensor`` of each sensor from the board seen by one camera.

    ``T_world_board`` is the board's pose in the world, ``extrinsics`` maps sensor ids to ``T_cam_sensor``
    (camera optical frame to sensor frame).
    """

    kind = "checkerboard"

    def __init__(self, frames: FrameSource, board: Board, camera: CameraModel, T_world_board: Pose,
                 extrinsics: dict[str, Pose], counters: Counters | None = None) -> None:
        self._frames = frames
        self._tracker = BoardTracker(board, camera)  # searches last frame's board region first
        self._T_world_board = T_world_board
        self._extrinsics = extrinsics
        self._counters = counters or Counters(log)
        self.tracking: bool | None = None  # None until the first frame
        self.lost_reason: str | None = None
        self.last_rms_px: float | None = None

    def poses(self, t_ns: int) -> list[MeasuredPose]:
        try:
            frame = self._frames.read(t_ns)
        except FrameError as exc:
            self._counters.reject("bad_frame", self._frames.description, str(exc))
            return []
        if frame is None:
            self._lose(f"{self._frames.description} gave no frame")
            return []
        self._counters.inc("frames")
        try:
            detection = self._tracker.detect(frame.image)
        except BoardNotFound as exc:
            self._lose(exc.reason)
            return []
        if self.tracking is not True:
            log.info("board found: publishing poses (reprojection RMS %.2f px)", detection.rms_px)
        self.tracking, self.lost_reason = True, None
        self._counters.inc("boards")
        self.last_rms_px = detection.rms_px
        return board_chain(frame.t_ns, detection.rvec, detection.tvec, detection.covariance, self._T_world_board,
                           self._extrinsics)

    def close(self) -> None:
        self._frames.close()

    def _lose(self, reason: str) -> None:
        self._counters.inc("board_lost_frames")
        if self.tracking is not False:
            log.warning("board lost (%s): not publishing poses until it is seen again", reason)
        self.tracking, self.lost_reason = False, reason
