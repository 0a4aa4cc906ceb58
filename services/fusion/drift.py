"""Adrift tracks: a track that moved along a direction its bearings do not see, since they last located it.

Issue 11's ``two_sources`` demo (``benchmarks/demo_audio`` seeds 4, 6, 8-10, traced at 18-21 s): the radio
is heard by kinect-w and the rover only, and as the rover walks back from the east wall it stands almost on
the far end of kinect-w's ray through the radio. The two rays cross at a few degrees, so together they do
not locate the radio along that ray, and the rover's bearings of it are 10-14 deg off (3 of its sigmas, the
walker 3 m from the rover pulling its DOA; ``common/doa``). Where they cross slides along kinect-w's ray as
the rover walks, and the track follows it at 1-2 m/s, 1-4 m from the radio, with a sigma of 0.3-0.8 m: the
filter takes the crossing's motion for the source's velocity. No third sensor hears the radio, so nothing
contests the track (``contest``); the track's bearings are consistent with it wherever it is on the ray.

What is known is where the track's bearings last located it (its *anchor*: a scan whose bearings alone give
it a sigma under ``LOCATED_M`` in every direction). While they do not, its position along the directions
they leave loose comes from its prediction only; once it has moved more than ``DRIFT_M`` along them from the
anchor, its position is not known, and it is held (tracked as before, not published) until a scan locates
it again. A track that moves across its rays (a walker on a near-degenerate pair of sensors) is followed by
the bearings themselves and is not held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from doanet.services.fusion.observations import FloatArray

DRIFT_M = 0.5


@dataclass
class Drift:
    """Where a track's bearings last located it, and whether it has moved from there unseen too far."""

    anchor_m: FloatArray | None = None
    held: bool = False

    def update(self, position_m: FloatArray, unseen: FloatArray) -> None:
        """This scan's updated position (d,) and the (d, k) directions its bearings leave loose (k = 0:
        located, the anchor moves here and the track is let go)."""
        if self.anchor_m is None or unseen.shape[1] == 0:
            self.anchor_m, self.held = position_m.copy(), False
            return
        moved = float(np.linalg.norm(unseen.T @ (position_m - self.anchor_m)))
        self.held = self.held or moved > DRIFT_M
