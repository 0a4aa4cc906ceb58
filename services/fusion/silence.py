"""Why the fusion publishes nothing: a reason read off its counters, for its log and its status.

Pure: counter snapshots in, a sentence out (no zenoh, no clock). A fusion that publishes nothing for a while
says so once per reason (fewer live sensors than it needs, DOAs without elevation for ``dims=3``, DOAs with
no pose near their time), so one robot alone or a 3-D fusion on 2-D arrays is not a silent mystery.
"""

from __future__ import annotations

from collections.abc import Mapping

_WATCHED = ("doas", "estimates", "stale_pose", "used", "groups")


def _counts(snapshot: Mapping[str, object]) -> dict[str, int]:
    rejected = snapshot.get("rejected", {})
    out = {name: int(snapshot.get(name, 0)) for name in _WATCHED}  # type: ignore[call-overload]
    out["no_elevation"] = int(rejected.get("no_elevation", 0)) if isinstance(rejected, dict) else 0
    return out


def silence_reason(delta: Mapping[str, int], live_sensors: int, min_sensors: int, dims: int) -> str | None:
    """The reason no estimate came out over an interval whose counter increments are ``delta``; None if some did."""
    if delta.get("estimates", 0):
        return None
    if not delta.get("doas", 0):
        return "no DOA frames arrive: is a doa-agent running on this site and router?"
    if dims == 3 and delta.get("no_elevation", 0):
        return (f"dims=3 but {delta['no_elevation']} DOA frames carried no elevation: use arrays that measure "
                "elevation (e.g. scene three_d.toml), or --dims 2")
    if delta.get("stale_pose", 0) and not delta.get("used", 0):
        return (f"{delta['stale_pose']} DOA frames had no pose within pose_tolerance_s of their time: "
                "is a pose-agent running for their sensors, with clocks in sync?")
    if live_sensors < min_sensors:
        return (f"only {live_sensors} live DOA sensor(s), fewer than min_sensors={min_sensors}: a position "
                "needs bearings from at least that many sensors")
    return "bearings arrive but no source was located from them (they do not intersect within the gate)"


class Silence:
    """Tracks the counters between looks and keeps the current reason for silence (None while publishing)."""

    def __init__(self, min_sensors: int, dims: int) -> None:
        self._min_sensors, self._dims = min_sensors, dims
        self._last: dict[str, int] | None = None
        self.reason: str | None = None

    def update(self, snapshot: Mapping[str, object], live_sensors: int) -> str | None:
        """Look at the counters again; returns the reason when it changed to a new one (to log once)."""
        now = _counts(snapshot)
        previous, self._last = self._last, now
        if previous is None:
            return None
        delta = {k: now[k] - previous[k] for k in now}
        reason = silence_reason(delta, live_sensors, self._min_sensors, self._dims)
        changed = reason is not None and reason != self.reason
        self.reason = reason
        return reason if changed else None
