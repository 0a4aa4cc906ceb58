"""Where checkerboard images come from: a camera or video (``cv2.VideoCapture``), a folder, or simulation.

Every frame source returns, when asked at tick time ``t_ns``, a time-stamped frame (``Frame``: capture time
in UNIX-epoch ns and the image) or ``None`` when it has no new frame. Real sources stamp their own capture
time; the simulated camera renders the scene at ``t_ns``. A source that cannot start (no such camera, an
empty folder) raises :class:`FrameSourceError` with the device or path and what to check; one unreadable
image inside a folder is a per-frame :class:`FrameError`, which the caller logs and skips.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose
from doanet.services.pose_agent.board import Board
from doanet.services.pose_agent.camera import CameraModel
from doanet.services.pose_agent.render import RenderNoise, render_board

log = logging.getLogger("doanet.pose_agent.frames")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")


class FrameSourceError(RuntimeError):
    """A frame source that cannot be used at all (says which device or path, and what to check)."""


class FrameError(RuntimeError):
    """One frame that cannot be read (e.g. a corrupt image file)."""


@dataclass(frozen=True)
class Frame:
    t_ns: int
    image: NDArray[np.uint8]


class FrameSource(Protocol):
    description: str

    def read(self, t_ns: int) -> Frame | None: ...

    def close(self) -> None: ...


def read_image(path: str | Path) -> NDArray[np.uint8]:
    """An image file as a grey ``uint8`` array; :class:`FrameError` if it is missing or does not decode."""
    path = Path(path)
    if not path.is_file():
        raise FrameError(f"image {str(path)!r} does not exist")
    data = np.fromfile(str(path), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    if image is None:
        raise FrameError(f"image {str(path)!r} cannot be decoded (corrupt or not an image)")
    return np.asarray(image, dtype=np.uint8)


class VideoFrames:
    """Frames from ``cv2.VideoCapture``: a device index (``0``), a device path or a video file."""

    def __init__(self, device: int | str) -> None:
        self.description = f"camera {device!r}"
        if isinstance(device, str) and not device.startswith(("/dev/", "rtsp:", "http:", "https:")) \
                and not Path(device).exists():
            raise FrameSourceError(f"cannot open {self.description}: no such file")
        self._capture = cv2.VideoCapture(device)
        if not self._capture.isOpened():
            self._capture.release()
            hint = "check that it is plugged in, that /dev/video* exists and that you may read it (group 'video')" \
                if isinstance(device, int) or str(device).startswith("/dev/") else "check the file or URL"
            raise FrameSourceError(f"cannot open {self.description}: {hint}")
        self._ended = False

    def read(self, t_ns: int) -> Frame | None:
        ok, image = self._capture.read()
        t_ns = time.time_ns()  # capture time: the grab just returned
        if not ok or image is None:
            if not self._ended:
                log.warning("%s gives no more frames", self.description)
                self._ended = True
            return None
        self._ended = False
        return Frame(t_ns, np.asarray(image, dtype=np.uint8))

    def close(self) -> None:
        self._capture.release()


class FolderFrames:
    """The images of a folder in name order, one per ``read``; a numeric file stem is its time in seconds."""

    def __init__(self, folder: str | Path, loop: bool = False) -> None:
        self.description = f"image folder {str(folder)!r}"
        path = Path(folder)
        if not path.is_dir():
            raise FrameSourceError(f"{self.description} does not exist")
        self._files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self._files:
            raise FrameSourceError(f"{self.description} has no images ({', '.join(IMAGE_SUFFIXES)})")
        self._loop = loop
        self._next = 0

    def read(self, t_ns: int) -> Frame | None:
        if self._next >= len(self._files):
            if not self._loop:
                return None
            self._next = 0
        path = self._files[self._next]
        self._next += 1
        return Frame(_stem_time_ns(path) or time.time_ns(), read_image(path))

    def close(self) -> None:
        pass


class SimFrames:
    """Rendered images of the board from a known camera motion ``T_world_cam(t_ns)`` (simulation)."""

    def __init__(self, board: Board, camera: CameraModel, T_world_board: Pose, truth: Callable[[int], Pose],
                 noise: RenderNoise, seed: int | None = None) -> None:
        self.description = "simulated camera"
        self._board, self._camera, self._T_world_board = board, camera, T_world_board
        self._truth = truth
        self._noise = noise
        self._rng = np.random.default_rng(seed)

    def read(self, t_ns: int) -> Frame | None:
        T_cam_board = self._truth(t_ns).inverse().compose(self._T_world_board)
        return Frame(t_ns, render_board(self._board, self._camera, T_cam_board, self._noise, self._rng))

    def close(self) -> None:
        pass


def _stem_time_ns(path: Path) -> int | None:
    try:
        seconds = float(path.stem)
    except ValueError:
        return None
    return round(seconds * 1e9) if seconds > 0 else None
