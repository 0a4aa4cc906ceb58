"""The checkerboard: its inner-corner grid, its frame CB_RGB, and where it stands in the world.

Board frame (CB_RGB of thesis fig. 6.3): origin at the reference inner corner, +x along a row of inner
corners, +y along a column, +z = x × y, which points *into* the board, away from a camera that reads it.
The reference corner is the one whose diagonal neighbour square (towards +x, +y) is black; a board with
``cols + rows`` odd (e.g. 9x6 inner corners) tells it apart from the opposite corner, so its pose has no
half-turn ambiguity. Squares are indexed ``(a, b)``, ``a`` in 0..cols, ``b`` in 0..rows; square ``(a, b)``
spans ``x`` in [(a-1)s, a s], ``y`` in [(b-1)s, b s] and is black when ``a + b`` is even.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from doanet.common.geometry import Pose

FloatArray = NDArray[np.float64]
_SIZE = re.compile(r"^\s*(\d+)\s*[xX*]\s*(\d+)\s*$")


@dataclass(frozen=True)
class Board:
    """A chessboard of ``cols`` x ``rows`` inner corners (OpenCV's pattern size) and ``square_m`` squares."""

    cols: int
    rows: int
    square_m: float

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise ValueError(f"a board needs at least 2x2 inner corners, got {self.cols}x{self.rows}")
        if (self.cols + self.rows) % 2 == 0:
            raise ValueError(f"board {self.cols}x{self.rows}: with both inner-corner counts even or both odd the "
                             f"board looks the same after a half turn, so its pose is ambiguous; use one odd and "
                             f"one even count such as 9x6")
        if not (math.isfinite(self.square_m) and self.square_m > 0):
            raise ValueError(f"square size must be > 0 m, got {self.square_m}")

    @property
    def pattern_size(self) -> tuple[int, int]:
        """OpenCV ``patternSize``: (inner corners per row, per column)."""
        return (self.cols, self.rows)

    def object_points(self) -> FloatArray:
        """Inner corners (cols*rows, 3) in the board frame, metres, row by row as OpenCV returns them."""
        i, j = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        pts = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1) * self.square_m
        return pts.astype(np.float64)

    def square_center(self, a: int, b: int) -> tuple[float, float, float]:
        """Centre of square ``(a, b)`` in the board frame, metres."""
        return ((a - 0.5) * self.square_m, (b - 0.5) * self.square_m, 0.0)

    def is_black(self, a: int, b: int) -> bool:
        return (a + b) % 2 == 0

    def center_white_square(self) -> tuple[int, int]:
        """The white square nearest the middle of the board (where the thesis puts the speaker, CB_SPK)."""
        mid = np.array([(self.cols - 1) / 2.0, (self.rows - 1) / 2.0]) * self.square_m
        whites = [(a, b) for a in range(self.cols + 1) for b in range(self.rows + 1) if not self.is_black(a, b)]
        return min(whites, key=lambda ab: float(np.hypot(*(np.array(self.square_center(*ab)[:2]) - mid))))


def parse_board_size(text: str) -> tuple[int, int]:
    """``"9x6"`` -> (9, 6): inner corners per row x per column."""
    match = _SIZE.match(text)
    if not match:
        raise ValueError(f"board size {text!r} must be COLSxROWS of inner corners, e.g. 9x6")
    return int(match.group(1)), int(match.group(2))


def upright_board_pose(x_m: float, y_m: float, z_m: float, facing_yaw_deg: float) -> Pose:
    """``T_world_board`` of a board standing vertically with its reference corner at (x, y, z).

    The board's printed face looks towards world heading ``facing_yaw_deg`` (so a camera reading it stands on
    that side), its +x runs horizontally to the right as seen by that camera and its +y points down, as in
    the thesis' set-up (CB_RGB^y perpendicular to the ground).
    """
    yaw = math.radians(facing_yaw_deg)
    facing = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # -z_board
    down = np.array([0.0, 0.0, -1.0])  # +y_board
    z_axis = -facing
    x_axis = np.cross(down, z_axis)
    rot = np.stack([x_axis, down, z_axis], axis=1)
    quat = Rotation.from_matrix(rot).as_quat()
    return Pose((x_m, y_m, z_m), (float(quat[0]), float(quat[1]), float(quat[2]), float(quat[3])))


def parse_numbers(text: str, what: str) -> tuple[float, ...]:
    """Numbers separated by spaces or commas; ``ValueError`` naming ``what`` otherwise."""
    try:
        values = tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        raise ValueError(f"{what} {text!r} must be numbers separated by spaces") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} {text!r} has non-finite numbers")
    return values


def parse_board_pose(text: str, what: str = "board_pose") -> Pose:
    """``T_world_board`` from ``"x y z facing_yaw_deg"`` (an upright board) or ``"x y z qx qy qz qw"``."""
    return parse_pose_values(parse_numbers(text, what), what)


def parse_pose_values(values: tuple[float, ...], what: str) -> Pose:
    """A pose from numbers: ``x y z facing_yaw_deg`` (an upright board) or ``x y z qx qy qz qw``."""
    if len(values) == 4:
        return upright_board_pose(*values)
    if len(values) == 7:
        quat = np.asarray(values[3:], dtype=float)
        if not np.isfinite(quat).all() or np.linalg.norm(quat) < 1e-6:
            raise ValueError(f"{what}: quaternion {tuple(quat)} is not a rotation")
        return Pose.from_matrix(_matrix(values[:3], quat / np.linalg.norm(quat)))
    raise ValueError(f"{what} must be 4 numbers (x y z facing_yaw_deg) or 7 (x y z qx qy qz qw), got {len(values)}")


def _matrix(position: tuple[float, ...], quat_xyzw: FloatArray) -> FloatArray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    m[:3, 3] = position
    return m
