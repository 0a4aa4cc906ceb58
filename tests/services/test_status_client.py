"""``doanet status`` against odd replies: parsed with plain calls, and through a real router and process."""

from __future__ import annotations

import json
import subprocess
import sys

import zenoh

from doanet.common import keys
from doanet.services.clients.status import parse_reply
from tests.conftest import zenoh_config


def test_each_kind_of_bad_reply_is_shown_with_its_problem() -> None:
    cases = {b"\xff\xfe{": "bad_utf8,bad_json", b"{not json": "bad_json",
             b"[1, 2]": "not_a_map,missing_role,missing_id", b'{"role": "fusion"}': "missing_id",
             b'{"role": 3, "id": "x"}': "missing_role"}
    for payload, problem in cases.items():
        reply = parse_reply("doanet/lab/status/x/y", payload)
        assert reply["problem"] == problem, (payload, reply)
        assert isinstance(reply["role"], str) and isinstance(reply["id"], str)
    good = parse_reply("k", json.dumps({"role": "fusion", "id": "f1", "estimates": 3}).encode())
    assert "problem" not in good and good["estimates"] == 3
    assert parse_reply("k", b"boom", error=True)["problem"] == "error_reply"


def test_status_prints_every_reply_of_a_hostile_queryable(router_endpoint: str) -> None:
    bodies = {"bad-utf8": b"\xff\xfe", "bad-json": b"{", "no-keys": b'{"x": 1}', "good": b'{"role": "r", "id": "good"}'}
    with zenoh.open(zenoh_config("client", connect=router_endpoint)) as session:
        def _answer(name: str) -> zenoh.Queryable[None]:
            key = keys.status("lab", "rogue", name)
            return session.declare_queryable(key, lambda q: q.reply(key, bodies[name]))
        queryables = [_answer(name) for name in bodies]
        token = session.liveliness().declare_token(keys.alive("lab", "rogue", "x"))
        out = subprocess.run([sys.executable, "-m", "doanet", "status", "--connect", router_endpoint],
                             capture_output=True, text=True, timeout=60)
        token.undeclare()
        for q in queryables:
            q.undeclare()
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    report = json.loads(out.stdout)
    assert sorted(r.get("problem", "") for r in report["status"]) == ["", "bad_json", "bad_utf8,bad_json",
                                                                        "missing_role,missing_id"]
