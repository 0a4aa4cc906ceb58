"""The fusion says why it publishes nothing (pure: counter increments in, a reason out)."""

from __future__ import annotations

from doanet.services.fusion.silence import Silence, silence_reason


def test_reasons() -> None:
    assert silence_reason({"doas": 10, "estimates": 1}, 1, 2, 2) is None
    assert "no DOA frames arrive" in str(silence_reason({}, 0, 2, 2))
    assert "no elevation" in str(silence_reason({"doas": 9, "no_elevation": 9}, 3, 2, 3))
    assert "no pose within pose_tolerance_s" in str(silence_reason({"doas": 9, "stale_pose": 9}, 3, 2, 2))
    reason = str(silence_reason({"doas": 9, "groups": 9}, 1, 2, 2))
    assert "only 1 live DOA sensor(s), fewer than min_sensors=2" in reason


def test_silence_reports_a_reason_once_and_clears_when_estimates_flow() -> None:
    silence = Silence(min_sensors=2, dims=2)
    assert silence.update({"doas": 0}, 1) is None  # the first look only sets the baseline
    first = silence.update({"doas": 5}, 1)
    assert first is not None and "fewer than min_sensors" in first and silence.reason == first
    assert silence.update({"doas": 9}, 1) is None  # the same reason is not logged again
    assert silence.update({"doas": 12, "estimates": 2}, 2) is None and silence.reason is None
