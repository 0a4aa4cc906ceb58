"""Camera intrinsics from a standard OpenCV calibration YAML.

Two layouts are read, both as written by the usual tools:

* OpenCV ``cv::FileStorage`` (``%YAML:1.0``, ``camera_matrix: !!opencv-matrix {rows, cols, dt, data}``),
  as saved by OpenCV's ``calibration`` sample;
* ROS ``camera_calibration`` (``camera_matrix: {rows, cols, data}``, ``distortion_coefficients: ...``).

Keys: ``camera_matrix`` (3x3, pixels), ``distortion_coefficients`` (OpenCV order k1 k2 p1 p2 [k3 ...]),
``image_width`` and ``image_height`` (pixels). Anything missing or malformed raises a
:class:`CameraFileError` that names the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
REQUIRED_KEYS = ("camera_matrix", "distortion_coefficients", "image_width", "image_height")


class CameraFileError(ValueError):
    """An intrinsics file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class CameraModel:
    """Pinhole camera with OpenCV distortion.

    ``matrix`` is K (3, 3) in pixels, ``distortion`` the OpenCV coefficients (k1, k2, p1, p2[, k3, ...]),
    ``size_px`` the image (width, height) in pixels. The camera frame is OpenCV's optical frame:
    +x right, +y down, +z forward along the optical axis.
    """

    matrix: FloatArray
    distortion: FloatArray
    size_px: tuple[int, int]

    @property
    def focal_px(self) -> float:
        return float(0.5 * (self.matrix[0, 0] + self.matrix[1, 1]))


def kinect_rgb_camera() -> CameraModel:
    """The Kinect v1 RGB camera at 640x480 (the usual ROS defaults: f = 525 px, no distortion)."""
    k = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])
    return CameraModel(k, np.zeros(5), (640, 480))


def load_camera(path: str | Path) -> CameraModel:
    """Read a calibration YAML (OpenCV FileStorage or ROS camera_info layout).

    Raises
    ------
    CameraFileError
        The file is missing, is not YAML, or lacks or mangles one of ``REQUIRED_KEYS``.
    """
    path = Path(path)
    data = _read_yaml(path)
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise CameraFileError(f"camera file {str(path)!r} lacks {missing}; an OpenCV calibration YAML has "
                              f"{list(REQUIRED_KEYS)}")
    k = _matrix(data["camera_matrix"], path, "camera_matrix")
    dist = _matrix(data["distortion_coefficients"], path, "distortion_coefficients").reshape(-1)
    if k.shape != (3, 3) or k[0, 0] <= 0 or k[1, 1] <= 0 or k[2, 2] != 1.0:
        raise CameraFileError(f"camera file {str(path)!r}: camera_matrix must be 3x3 [[fx,0,cx],[0,fy,cy],[0,0,1]] "
                              f"with fx, fy > 0, got {k.tolist()}")
    if dist.size not in (4, 5, 8, 12, 14):
        raise CameraFileError(f"camera file {str(path)!r}: distortion_coefficients must have 4, 5, 8, 12 or 14 "
                              f"values, got {dist.size}")
    size = (_positive_int(data["image_width"], path, "image_width"),
            _positive_int(data["image_height"], path, "image_height"))
    return CameraModel(k, dist.astype(float), size)


def save_camera(camera: CameraModel, path: str | Path) -> None:
    """Write ``camera`` in the OpenCV FileStorage YAML layout that :func:`load_camera` reads."""
    lines = ["%YAML:1.0", "---", f"image_width: {camera.size_px[0]}", f"image_height: {camera.size_px[1]}"]
    for key, m in (("camera_matrix", camera.matrix), ("distortion_coefficients", camera.distortion.reshape(1, -1))):
        values = ", ".join(repr(float(x)) for x in m.reshape(-1))
        lines += [f"{key}: !!opencv-matrix", f"   rows: {m.shape[0]}", f"   cols: {m.shape[1]}", "   dt: d",
                  f"   data: [ {values} ]"]
    Path(path).write_text("\n".join(lines) + "\n")


def _read_yaml(path: Path) -> dict[str, Any]:
    """The top-level calibration keys of ``path`` as numbers or matrices (via ``cv2.FileStorage``)."""
    if not path.is_file():
        raise CameraFileError(f"camera file {str(path)!r} does not exist")
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_FORMAT_YAML)
    except (cv2.error, SystemError) as exc:  # OpenCV's parser reports through either
        raise CameraFileError(f"camera file {str(path)!r} is not a valid OpenCV/ROS YAML: {_first_line(exc)}") from None
    try:
        if not storage.isOpened() or not storage.root().isMap():
            raise CameraFileError(f"camera file {str(path)!r} is not a YAML mapping of calibration keys")
        return {key: _node_value(storage.getNode(key)) for key in _keys(storage.root())}
    finally:
        storage.release()


def _node_value(node: cv2.FileNode) -> Any:
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return float(node.real())
    if node.isString():
        return node.string()
    if node.isMap():
        mat = _opencv_mat(node)
        if mat is not None:
            return {"rows": mat.shape[0], "cols": mat.shape[1], "data": mat.reshape(-1).tolist()}
        return {key: _node_value(node.getNode(key)) for key in _keys(node)}
    if node.isSeq():
        return [_node_value(node.at(i)) for i in range(node.size())]
    return None


def _opencv_mat(node: cv2.FileNode) -> FloatArray | None:
    """The matrix of an ``!!opencv-matrix`` node (which has a ``dt`` key), else None."""
    if "dt" not in _keys(node):
        return None
    try:
        mat = node.mat()
    except cv2.error:
        return None
    return None if mat is None else np.asarray(mat, dtype=float)


def _keys(node: cv2.FileNode) -> list[str]:
    return list(node.keys())  # a FileNode is not a dict: its keys come as a sequence


def _first_line(exc: BaseException) -> str:
    exc = exc.__cause__ or exc.__context__ or exc  # cv2 wraps its parser error in a SystemError
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[-1] if lines else type(exc).__name__


def _matrix(node: Any, path: Path, key: str) -> FloatArray:
    if not isinstance(node, dict) or "data" not in node:
        raise CameraFileError(f"camera file {str(path)!r}: {key} must be a matrix with rows, cols and data")
    try:
        data = np.asarray(node["data"], dtype=float).reshape(-1)
        rows, cols = int(node.get("rows", 1)), int(node.get("cols", data.size))
        m = data.reshape(rows, cols)
    except (TypeError, ValueError) as exc:
        raise CameraFileError(f"camera file {str(path)!r}: {key} is malformed: {exc}") from None
    if not np.all(np.isfinite(m)):
        raise CameraFileError(f"camera file {str(path)!r}: {key} has non-finite values")
    return m


def _positive_int(value: Any, path: Path, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise CameraFileError(f"camera file {str(path)!r}: {key} must be a positive integer, got {value!r}")
    return value
