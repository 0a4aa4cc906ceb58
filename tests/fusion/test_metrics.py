"""The service's latency percentiles and garbage-collector watch."""

from __future__ import annotations

import gc

from doanet.services.fusion.metrics import Collections, Percentiles


def test_percentiles_of_the_recent_samples() -> None:
    p = Percentiles(size=100)
    for v in range(200):
        p.add(float(v))
    summary = p.summary()
    assert summary["n"] == 100 and summary["max"] == 199.0 and summary["p50"] == 149.5
    assert p.count == 200


def test_full_collections_are_counted_and_timed_until_closed() -> None:
    watch = Collections()
    try:
        gc.collect(0)  # a young collection is not a full one
        assert watch.count == 0
        gc.collect()
        assert watch.count == 1 and watch.max_ms > 0
    finally:
        watch.close()
    gc.collect()
    assert watch.count == 1


def test_freezing_keeps_what_is_alive_out_of_full_collections() -> None:
    before = gc.get_freeze_count()
    kept = [{"n": i} for i in range(5000)]  # tracked objects alive at the freeze
    watch = Collections()
    try:
        watch.freeze()
        assert watch.summary()["frozen_objects"] >= before + len(kept)
    finally:
        watch.close()
        gc.unfreeze()
