"""Every saved result says which code made it."""

import re
import subprocess

import pytest

from benchmarks.provenance import ROOT, stamp


def test_a_stamped_result_names_its_commit_command_time_and_load() -> None:
    out = stamp({"figure": 1.0})
    assert out["figure"] == 1.0
    prov = out["provenance"]
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI's is one); an unpacked archive has no commit to name
        assert prov["commit"] == head.stdout.strip()
        assert re.fullmatch(r"[0-9a-f]{40}", prov["commit"])
    assert isinstance(prov["dirty"], bool)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", prov["utc"])
    assert prov["load_average_1min"] >= 0.0
    assert prov["argv"][:2] == ["python", "-m"]


def test_a_changed_results_file_alone_does_not_make_the_tree_dirty(monkeypatch: pytest.MonkeyPatch) -> None:
    import benchmarks.provenance as prov

    def fake_git(*args: str) -> str:
        if args[0] == "status":  # porcelain: two status columns, a space, the path; the first line too
            return " M benchmarks/results/tracking.json\n M benchmarks/results/demos.json\n"
        return "0" * 40 + "\n"

    monkeypatch.setattr(prov, "_git", fake_git)
    assert prov.provenance()["dirty"] is False
    monkeypatch.setattr(prov, "_git", lambda *a: " M services/fusion/core.py\n" if a[0] == "status" else "")
    assert prov.provenance()["dirty"] is True
