"""A top-down picture of a site: sensors, their latest bearings, estimates with uncertainty, truth.

Drawn with OpenCV into an image array; ``doanet view`` writes it to a PNG as the
data arrives. World x points right and y up in the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from doanet.common.geometry import Pose, direction_from_angles
from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates

Image = NDArray[np.uint8]
BG, GRID, ROOM = (250, 250, 250), (225, 225, 225), (90, 90, 90)
SENSOR, RAY, ESTIMATE, TRUTH = (200, 90, 20), (235, 170, 120), (30, 30, 210), (40, 150, 40)
TRACK_COLOURS = [(30, 30, 210), (160, 40, 160), (0, 140, 200), (120, 80, 0), (60, 60, 60)]


@dataclass
class SiteState:
    """The latest of everything the view has heard."""

    poses: dict[str, SensorPose] = field(default_factory=dict)
    doas: dict[str, DoaFrame] = field(default_factory=dict)
    estimates: SourceEstimates | None = None
    trails: dict[int, list[tuple[float, float]]] = field(default_factory=dict)

    def add_estimates(self, msg: SourceEstimates, trail_len: int = 40) -> None:
        self.estimates = msg
        live = {s.track_id for s in msg.sources}
        for gone in set(self.trails) - live:
            del self.trails[gone]
        for s in msg.sources:
            trail = self.trails.setdefault(s.track_id, [])
            trail.append((s.position_m[0], s.position_m[1]))
            del trail[:-trail_len]


class MapCanvas:
    """World (x, y) in metres to pixels for a room of ``size_m``, with a margin."""

    def __init__(self, size_m: tuple[float, float], px_per_m: float = 100.0, margin_m: float = 0.5) -> None:
        self.size_m = size_m
        self.scale = px_per_m
        self.margin = margin_m
        self.width = int((size_m[0] + 2 * margin_m) * px_per_m)
        self.height = int((size_m[1] + 2 * margin_m) * px_per_m)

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
        pts = np.array([canvas.px(x, y) for x, y in trail], dtype=np.int32)
        cv2.polylines(img, [pts], False, colour, 1, cv2.LINE_AA)
    for src in state.estimates.sources if state.estimates else ():
        colour = TRACK_COLOURS[src.track_id % len(TRACK_COLOURS)]
        _ellipse(img, canvas, src.position_m[:2], np.reshape(src.covariance_m2, (3, 3))[:2, :2], colour)
        cv2.circle(img, canvas.px(*src.position_m[:2]), 5, colour, -1, cv2.LINE_AA)
        cv2.putText(img, f"#{src.track_id}", canvas.px(src.position_m[0] + 0.08, src.position_m[1] + 0.08),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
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
