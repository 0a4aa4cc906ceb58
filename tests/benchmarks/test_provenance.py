"""Every saved result says which code made it."""

import re
import subprocess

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
