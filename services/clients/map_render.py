"""A top-down picture of a site: sensors, their latest bearings, estimates with uncertainty, truth.

Drawn with OpenCV into an image array; ``doanet view`` writes it to a PNG as the
data arrives. World x points right and y up in the picture.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose, direction_from_angles
from doanet.services.clients.site_state import SiteState

Image = NDArray[np.uint8]
BG, GRID, ROOM = (250, 250, 250), (225, 225, 225), (90, 90, 90)
SENSOR, RAY, ESTIMATE, TRUTH = (200, 90, 20), (235, 170, 120), (30, 30, 210), (40, 150, 40)
TRACK_COLOURS = [(30, 30, 210), (160, 40, 160), (0, 140, 200), (120, 80, 0), (60, 60, 60)]
LEGEND_PX, LEGEND_MIN_HEIGHT_PX = 170, 220  # the strip right of the map: legend, then the scale bar
LEGEND = (("sensor", SENSOR, "dot"), ("heading", SENSOR, "arrow"), ("bearing", RAY, "line"),
          ("estimate (#track)", ESTIMATE, "dot"), ("2-sigma ellipse", ESTIMATE, "ellipse"),
          ("track trail", ESTIMATE, "line"), ("truth", TRUTH, "cross"))


class MapCanvas:
    """World (x, y) in metres to pixels for a room of ``size_m``, with a margin and a legend strip on the right."""

    def __init__(self, size_m: tuple[float, float], px_per_m: float = 100.0, margin_m: float = 0.5) -> None:
        self.size_m = size_m
        self.scale = px_per_m
        self.margin = margin_m
        self.map_width = int((size_m[0] + 2 * margin_m) * px_per_m)
        self.width = self.map_width + LEGEND_PX
        self.height = max(int((size_m[1] + 2 * margin_m) * px_per_m), LEGEND_MIN_HEIGHT_PX)

    def px(self, x_m: float, y_m: float) -> tuple[int, int]:
        return (int(round((x_m + self.margin) * self.scale)),
                int(round(self.height - (y_m + self.margin) * self.scale)))

    def background(self) -> Image:
        img = np.full((self.height, self.width, 3), BG, dtype=np.uint8)
        for x in range(int(math.ceil(self.size_m[0])) + 1):
            cv2.line(img, self.px(x, 0), self.px(x, self.size_m[1]), GRID, 1)
        for y in range(int(math.ceil(self.size_m[1])) + 1):
            cv2.line(img, self.px(0, y), self.px(self.size_m[0], y), GRID, 1)
        cv2.rectangle(img, self.px(0, 0), self.px(*self.size_m), ROOM, 2)
        return img

    def decorate(self, img: Image) -> None:
        """Axes (a tick and label every metre), the legend and a 1 m scale bar, over whatever was drawn."""
        img[:, self.map_width:] = BG
        cv2.line(img, (self.map_width, 0), (self.map_width, self.height), GRID, 1)
        for x in range(int(math.floor(self.size_m[0])) + 1):
            u, v = self.px(x, 0)
            cv2.line(img, (u, v), (u, v + 6), ROOM, 1)
            _text(img, str(x), (u - 4, v + 18), ROOM)
        for y in range(int(math.floor(self.size_m[1])) + 1):
            u, v = self.px(0, y)
            cv2.line(img, (u - 6, v), (u, v), ROOM, 1)
            _text(img, str(y), (u - 18, v + 4), ROOM)
        _text(img, "x [m]", (self.px(self.size_m[0], 0)[0] + 12, self.px(0, 0)[1] + 18), ROOM)
        _text(img, "y [m]", (self.px(0, self.size_m[1])[0] + 6, self.px(0, self.size_m[1])[1] - 8), ROOM)
        left, top = self.map_width + 12, 24
        for i, (label, colour, kind) in enumerate(LEGEND):
            v = top + 22 * i
            if kind == "dot":
                cv2.circle(img, (left + 10, v), 5, colour, -1, cv2.LINE_AA)
            elif kind == "cross":
                cv2.drawMarker(img, (left + 10, v), colour, cv2.MARKER_CROSS, 14, 2, cv2.LINE_AA)
            elif kind == "ellipse":
                cv2.ellipse(img, (left + 10, v), (10, 5), 0, 0, 360, colour, 1, cv2.LINE_AA)
            else:
                cv2.line(img, (left, v), (left + 20, v), colour, 2 if kind == "arrow" else 1, cv2.LINE_8)
            _text(img, label, (left + 28, v + 4), ROOM)
        v, bar = top + 22 * len(LEGEND) + 16, int(round(self.scale))
        cv2.line(img, (left, v), (left + bar, v), ROOM, 2)
        for u in (left, left + bar):
            cv2.line(img, (u, v - 5), (u, v + 5), ROOM, 2)
        _text(img, "1 m", (left + bar // 2 - 10, v + 18), ROOM)


def _text(img: Image, text: str, origin: tuple[int, int], colour: tuple[int, int, int]) -> None:
    cv2.putText(img, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)


def render(state: SiteState, canvas: MapCanvas, truths: list[NDArray[np.float64]] | None = None) -> Image:
    """The site as a BGR image: rays from each sensor, estimates with 2-sigma ellipses and trails."""
    img = canvas.background()
    ray_m = float(np.hypot(*canvas.size_m))
    for sensor_id, pose_msg in sorted(state.poses.items()):
        pose = Pose(pose_msg.position_m, pose_msg.orientation_xyzw)
        x, y = pose.position_m[:2]
        frame = state.doas.get(sensor_id)
        for det in frame.detections if frame else ():
            d = pose.rotation.apply(direction_from_angles(det.azimuth_rad, det.elevation_rad))
            cv2.line(img, canvas.px(x, y), canvas.px(x + ray_m * d[0], y + ray_m * d[1]), RAY, 1, cv2.LINE_AA)
        heading = pose.rotation.apply([0.25, 0.0, 0.0])
        cv2.arrowedLine(img, canvas.px(x, y), canvas.px(x + heading[0], y + heading[1]), SENSOR, 2, cv2.LINE_AA)
        cv2.circle(img, canvas.px(x, y), 6, SENSOR, -1, cv2.LINE_AA)
        cv2.putText(img, sensor_id, canvas.px(x + 0.08, y - 0.2), cv2.FONT_HERSHEY_SIMPLEX, 0.4, SENSOR, 1,
                    cv2.LINE_AA)
    for truth in truths or []:
        cx, cy = canvas.px(truth[0], truth[1])
        cv2.drawMarker(img, (cx, cy), TRUTH, cv2.MARKER_CROSS, 18, 2, cv2.LINE_AA)
    for track_id, trail in state.trails.items():
        colour = TRACK_COLOURS[track_id % len(TRACK_COLOURS)]
        pts = np.array([canvas.px(p[0], p[1]) for p in trail], dtype=np.int32)
        cv2.polylines(img, [pts], False, colour, 1, cv2.LINE_AA)
    for src in state.estimates.sources if state.estimates else ():
        colour = TRACK_COLOURS[src.track_id % len(TRACK_COLOURS)]
        _ellipse(img, canvas, src.position_m[:2], np.reshape(src.covariance_m2, (3, 3))[:2, :2], colour)
        cv2.circle(img, canvas.px(*src.position_m[:2]), 5, colour, -1, cv2.LINE_AA)
        cv2.putText(img, f"#{src.track_id}", canvas.px(src.position_m[0] + 0.08, src.position_m[1] + 0.08),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    canvas.decorate(img)
    return img


def _ellipse(img: Image, canvas: MapCanvas, centre: tuple[float, ...], cov: NDArray[np.float64],
             colour: tuple[int, int, int], n_sigma: float = 2.0) -> None:
    if not np.all(np.isfinite(cov)):
        return
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    axes = n_sigma * np.sqrt(np.clip(values, 0.0, None)) * canvas.scale
    angle = -math.degrees(math.atan2(vectors[1, 1], vectors[0, 1]))  # the picture's y points down
    cv2.ellipse(img, canvas.px(centre[0], centre[1]), (max(1, int(axes[1])), max(1, int(axes[0]))), angle, 0, 360,
                colour, 1, cv2.LINE_AA)
