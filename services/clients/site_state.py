"""What a picture-drawing client knows about a site: the latest pose and DOAs of each sensor, the latest
estimates and each live track's trail. Pure: pushed messages in, read by ``map_render`` and ``foxglove_scene``."""

from __future__ import annotations

from dataclasses import dataclass, field

from doanet.common.messages import DoaFrame, SensorPose, SourceEstimates

#: How many past positions a track's trail keeps.
TRAIL_LEN = 40


@dataclass
class SiteState:
    """The latest of everything a client has heard."""

    poses: dict[str, SensorPose] = field(default_factory=dict)
    doas: dict[str, DoaFrame] = field(default_factory=dict)
    estimates: SourceEstimates | None = None
    trails: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)

    def add_estimates(self, msg: SourceEstimates, trail_len: int = TRAIL_LEN) -> list[int]:
        """Keep ``msg`` and extend the trails; returns the track ids that ended (no longer estimated)."""
        self.estimates = msg
        live = {s.track_id for s in msg.sources}
        gone = sorted(set(self.trails) - live)
        for track_id in gone:
            del self.trails[track_id]
        for s in msg.sources:
            trail = self.trails.setdefault(s.track_id, [])
            trail.append((s.position_m[0], s.position_m[1], s.position_m[2]))
            del trail[:-trail_len]
        return gone
