"""Published track ids: unique across restarts and replicas, and still a function of the input alone.

The tracker numbers its confirmed tracks 1, 2, ... inside one process, so a restarted fusion would reuse
ids for different sources. ``TrackIds`` maps each local id, the first time it is published, to a 64-bit id
with a time prefix: the message time of that first estimate in milliseconds, shifted left by
``SEQ_BITS``, plus a counter for ids made within the same millisecond. Message times move forward, so a
restarted fusion never hands out an id it handed out before; and since only message times are used, the
same input gives the same ids (a replay, or a standby replica that follows the same input). About 53 bits
are used: the ids stay exact as msgpack ints and as JavaScript numbers. Consumers compare them by
equality only. A replica that takes over adopts the ids its predecessor published (``adopt``).
"""

from __future__ import annotations

import dataclasses

from doanet.common.messages import SourceEstimates

SEQ_BITS = 12
NS_PER_MS = 1_000_000
# A mapping not used for this long (message time) belongs to a deleted track: forget it.
FORGET_NS = 600 * 1_000_000_000


class TrackIds:
    """Local tracker id -> published id; local id 0 (an untracked estimate) stays 0."""

    def __init__(self, forget_ns: int = FORGET_NS) -> None:
        self._map: dict[int, int] = {}
        self._seen_ns: dict[int, int] = {}
        self._last = 0
        self._forget_ns = forget_ns

    def __len__(self) -> int:
        return len(self._map)

    def get(self, local_id: int) -> int | None:
        return self._map.get(local_id)

    def published(self, local_id: int, t_ns: int) -> int:
        """The published id of ``local_id`` at message time ``t_ns``, made on first use."""
        if local_id == 0:
            return 0
        self._seen_ns[local_id] = t_ns
        known = self._map.get(local_id)
        if known is not None:
            return known
        new = max((max(t_ns, 0) // NS_PER_MS) << SEQ_BITS, self._last + 1)
        self._last = new
        self._map[local_id] = new
        return new

    def adopt(self, local_id: int, published_id: int, t_ns: int) -> None:
        """Publish ``local_id`` as ``published_id`` from now on (a predecessor's id for the same track)."""
        if local_id == 0 or published_id <= 0 or self._map.get(local_id) == published_id:
            return
        for other, pid in list(self._map.items()):
            if pid == published_id and other != local_id:  # ours by accident: that track gets a fresh id
                del self._map[other]
        self._map[local_id] = published_id
        self._seen_ns[local_id] = t_ns
        self._last = max(self._last, published_id)

    def relabel(self, estimates: SourceEstimates) -> SourceEstimates:
        """``estimates`` with every local track id replaced by its published id."""
        sources = tuple(dataclasses.replace(s, track_id=self.published(s.track_id, estimates.t_ns))
                        for s in estimates.sources)
        self._forget(estimates.t_ns)
        return dataclasses.replace(estimates, sources=sources)

    def _forget(self, now_ns: int) -> None:
        for local_id, seen in list(self._seen_ns.items()):
            if now_ns - seen > self._forget_ns:
                del self._seen_ns[local_id]
                self._map.pop(local_id, None)
