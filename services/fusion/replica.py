"""Fusion replicas: several fusions follow one site's input, the senior live one publishes.

Every replica subscribes to the same DOAs and poses and runs the same deterministic core, so a standby
holds the same tracks as the active one at every moment; it only does not publish. Liveliness decides who
is active: each replica declares a token ``doanet/{site}/alive/fusion-replica/{start_ns}.{service_id}``,
and the live replica with the smallest ``(start_ns, service_id)`` publishes. A replica that (re)starts
therefore joins as a standby behind one that is already running, instead of taking over with an empty
tracker. When the active's token goes (its process died, its link is gone) the next one publishes from
its next estimate on: the takeover takes as long as zenoh needs to see the token go.

A standby also listens to what the active publishes and, for each of its own tracks that is at the
same place at the same message time, adopts the active's track id (``ReplicaState.on_published``). So
the ids survive a takeover even when the standby started later or missed a message.

``ReplicaState`` is the decision and the id handover, without zenoh (tested with plain calls);
``Replica`` wires it to liveliness and to the site's estimates.
"""

from __future__ import annotations

import collections
import logging
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from doanet.common import keys
from doanet.common.codec import DecodeError, decode
from doanet.common.messages import SourceEstimates
from doanet.services.fusion.track_ids import TrackIds

log = logging.getLogger("doanet.fusion.replica")
ROLE = "fusion-replica"
HISTORY = 64  # own emissions kept to compare with the active's (about 3 s at 20 estimates/s)
MATCH_DT_NS = 100_000_000  # the active's estimate and ours describe the same instant within this
MATCH_M = 1.0  # and the same track when this close


@dataclass(frozen=True, order=True)
class Rank:
    """A replica's seniority: earlier start first, service id breaks ties."""

    start_ns: int
    service_id: str

    @property
    def token(self) -> str:
        return f"{self.start_ns}.{self.service_id}"

    @staticmethod
    def parse(token: str) -> Rank | None:
        start, _, service_id = token.partition(".")
        return Rank(int(start), service_id) if start.isdigit() and service_id else None


class ReplicaState:
    """Who is active among the live replicas, and the published ids of this replica's tracks."""

    def __init__(self, own: Rank) -> None:
        self.own = own
        self.live: set[Rank] = {own}
        self.ids = TrackIds()
        self._history: collections.deque[SourceEstimates] = collections.deque(maxlen=HISTORY)
        self.takeovers = 0
        self.adopted = 0
        self._was_active = self.active

    @property
    def active(self) -> bool:
        return min(self.live) == self.own

    def joined(self, token: str) -> None:
        rank = Rank.parse(token)
        if rank is not None:
            self.live.add(rank)
            self._changed()

    def left(self, token: str) -> None:
        rank = Rank.parse(token)
        if rank is not None and rank != self.own:
            self.live.discard(rank)
            self._changed()

    def gate(self, estimates: SourceEstimates) -> SourceEstimates | None:
        """Our estimate with published ids; ``None`` while another replica is the one publishing."""
        self._history.append(estimates)
        out = self.ids.relabel(estimates)
        return out if self.active else None

    def on_published(self, theirs: SourceEstimates) -> None:
        """Adopt the ids the active replica published for tracks we hold at the same place and time."""
        if self.active or not self._history:
            return
        ours = min(self._history, key=lambda e: abs(e.t_ns - theirs.t_ns))
        if abs(ours.t_ns - theirs.t_ns) > MATCH_DT_NS:
            return
        pairs = [(float(np.linalg.norm(np.subtract(a.position_m, b.position_m))), a.track_id, b.track_id)
                 for a in ours.sources for b in theirs.sources if a.track_id and b.track_id]
        used_ours: set[int] = set()
        used_theirs: set[int] = set()
        for dist, local_id, their_id in sorted(pairs):
            if dist > MATCH_M or local_id in used_ours or their_id in used_theirs:
                continue
            used_ours.add(local_id)
            used_theirs.add(their_id)
            if self.ids.get(local_id) != their_id:
                self.ids.adopt(local_id, their_id, theirs.t_ns)
                self.adopted += 1

    def status(self) -> dict[str, object]:
        return {"active": self.active, "rank": self.own.token, "replicas": sorted(r.token for r in self.live),
                "takeovers": self.takeovers, "ids_adopted": self.adopted}

    def _changed(self) -> None:
        if self.active and not self._was_active:
            self.takeovers += 1
            log.warning("replica %s is now the active fusion (live: %s)", self.own.token,
                        sorted(r.token for r in self.live))
        elif self._was_active and not self.active:
            log.info("replica %s stands by for %s", self.own.token, min(self.live).token)
        self._was_active = self.active


class Replica:
    """``ReplicaState`` fed by zenoh: replica liveliness tokens, and the estimates the site receives.

    Callbacks only queue; ``poll`` (from the service loop) applies what arrived, so the state is only
    ever touched by the loop's thread.
    """

    def __init__(self, session: zenoh.Session, site: str, service_id: str, start_ns: int | None = None) -> None:
        self.state = ReplicaState(Rank(time.time_ns() if start_ns is None else start_ns, service_id))
        self._events: collections.deque[tuple[str, str | bytes]] = collections.deque(maxlen=10_000)
        key = keys.alive(site, ROLE)
        for reply in session.liveliness().get(key, timeout=1.0):  # who was there before us, before deciding
            if reply.ok is not None:
                self.state.joined(keys.last_chunk(str(reply.ok.key_expr)))
        self._sub = session.liveliness().declare_subscriber(key, self._on_token)
        self._token = session.liveliness().declare_token(keys.alive(site, ROLE, self.state.own.token))
        self._estimates = session.declare_subscriber(keys.sources(site), self._on_estimates)
        log.info("replica %s: %s", self.state.own.token, "active" if self.state.active else "standby")

    def _on_token(self, sample: zenoh.Sample) -> None:
        kind = "left" if sample.kind == zenoh.SampleKind.DELETE else "joined"
        self._events.append((kind, keys.last_chunk(str(sample.key_expr))))

    def _on_estimates(self, sample: zenoh.Sample) -> None:
        self._events.append(("published", sample.payload.to_bytes()))

    def poll(self) -> None:
        while self._events:
            kind, value = self._events.popleft()
            if isinstance(value, str):
                (self.state.joined if kind == "joined" else self.state.left)(value)
            elif not self.state.active:
                try:
                    self.state.on_published(decode(value, SourceEstimates))
                except DecodeError:
                    pass  # counted by whoever reads estimates for a living; a standby only borrows ids

    def gate(self, estimates: SourceEstimates) -> SourceEstimates | None:
        self.poll()
        return self.state.gate(estimates)

    def close(self) -> None:
        self._estimates.undeclare()
        self._token.undeclare()
        self._sub.undeclare()
