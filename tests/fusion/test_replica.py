"""Replica decision and track-id handover (services/fusion/replica.py, track_ids.py), with plain calls."""

from __future__ import annotations

from doanet.common.messages import SourceEstimate, SourceEstimates
from doanet.services.fusion.replica import Rank, ReplicaState
from doanet.services.fusion.track_ids import NS_PER_MS, SEQ_BITS, TrackIds

T0 = 1_797_000_000_000_000_000  # a UNIX time in ns (2026)


def _est(t_ns: int, *tracks: tuple[int, float, float]) -> SourceEstimates:
    sources = tuple(SourceEstimate(tid, (x, y, 1.0), (0.0,) * 9, ("a", "b"), 2, 0.01, 1.0) for tid, x, y in tracks)
    return SourceEstimates("lab", 1, t_ns, 2, "ml", sources)


def test_ids_carry_the_time_of_first_publication_and_are_never_reused_after_a_restart() -> None:
    ids = TrackIds()
    first = ids.relabel(_est(T0, (1, 0.0, 0.0), (2, 1.0, 1.0)))
    a, b = (s.track_id for s in first.sources)
    assert a == (T0 // NS_PER_MS) << SEQ_BITS and b == a + 1  # two tracks new in the same millisecond
    assert [s.track_id for s in ids.relabel(_est(T0 + 10**9, (2, 1.0, 1.0))).sources] == [b]
    assert a < 2**53  # exact as a JavaScript number, fits a msgpack int64
    restarted = TrackIds()  # a new process: its tracker counts from 1 again, message time has moved on
    again = restarted.relabel(_est(T0 + 5 * 10**9, (1, 0.0, 0.0), (2, 1.0, 1.0)))
    assert {s.track_id for s in again.sources}.isdisjoint({a, b})
    assert [s.track_id for s in TrackIds().relabel(_est(T0, (1, 0.0, 0.0), (2, 1.0, 1.0))).sources] == [a, b]
    assert TrackIds().relabel(_est(T0, (0, 0.0, 0.0))).sources[0].track_id == 0  # untracked stays 0


def test_a_forgotten_track_and_an_adopted_id() -> None:
    ids = TrackIds(forget_ns=10**9)
    ids.relabel(_est(T0, (1, 0.0, 0.0)))
    ids.relabel(_est(T0 + 3 * 10**9, (2, 0.0, 0.0)))
    assert ids.get(1) is None and len(ids) == 1
    ids.adopt(3, ids.get(2) or 0, T0 + 3 * 10**9)  # the id another track held by accident moves over
    assert ids.get(2) is None and ids.get(3) is not None


def test_the_senior_live_replica_publishes_and_a_restarted_one_stands_by() -> None:
    a = ReplicaState(Rank(100, "fusion-a"))
    b = ReplicaState(Rank(200, "fusion-b"))
    for s in (a, b):
        s.joined("100.fusion-a")
        s.joined("200.fusion-b")
        s.joined("not-a-rank")  # ignored
    assert a.active and not b.active
    assert b.gate(_est(T0, (1, 0.0, 0.0))) is None
    b.left("100.fusion-a")
    assert b.active and b.takeovers == 1 and b.gate(_est(T0, (1, 0.0, 0.0))) is not None
    a2 = ReplicaState(Rank(300, "fusion-a"))  # fusion-a restarted: junior now, even with the smaller id
    a2.joined("200.fusion-b")
    assert not a2.active and a2.status()["replicas"] == ["200.fusion-b", "300.fusion-a"]


def test_a_standby_adopts_the_ids_the_active_published_and_keeps_them_after_takeover() -> None:
    standby = ReplicaState(Rank(200, "fusion-b"))
    standby.joined("100.fusion-a")
    # Started later, its tracker numbered the same two sources 1 and 2; the active had 7 and 9 for them.
    assert standby.gate(_est(T0, (1, 0.0, 0.0), (2, 3.0, 3.0))) is None
    standby.on_published(_est(T0 + 20_000_000, (9, 3.1, 3.0), (7, 0.1, 0.0), (8, 6.0, 6.0)))
    assert standby.adopted == 2
    standby.left("100.fusion-a")
    out = standby.gate(_est(T0 + 10**8, (1, 0.0, 0.0), (2, 3.0, 3.0), (3, 5.0, 0.0)))
    assert out is not None and [s.track_id for s in out.sources][:2] == [7, 9]
    assert out.sources[2].track_id not in (7, 8, 9)
    far = ReplicaState(Rank(200, "fusion-b"))
    far.joined("100.fusion-a")
    far.gate(_est(T0, (1, 0.0, 0.0)))
    far.on_published(_est(T0 + 5 * 10**8, (7, 0.0, 0.0)))  # another instant: nothing to compare
    far.on_published(_est(T0, (7, 2.0, 0.0)))  # another place: another source
    assert far.adopted == 0


def test_seq_gaps_count_what_never_arrived() -> None:
    import logging

    from doanet.common.counters import Counters
    from doanet.services.fusion.seq_watch import SeqWatch

    counters = Counters(logging.getLogger("test"))
    seqs = SeqWatch(counters, max_sensors=2)
    for seq in (3, 4, 5, 9, 10):  # 1-2 before we listened, 6-8 during an outage
        seqs.see("a", seq)
    seqs.see("a", 1)  # the agent restarted
    assert counters.get("doas_missed") == 5 and counters.get("seq_restarts") == 1
    assert seqs.per_sensor()["a"] == {"last_seq": 1, "received": 6, "missed": 5}
    seqs.see("b", 1)
    seqs.see("c", 1)  # bounded: the oldest sensor is forgotten
    assert list(seqs.per_sensor()) == ["b", "c"]
