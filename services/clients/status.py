"""``doanet status``: asks every service of a site for its health and counters.

With ``--expect ROLE/ID`` it is a health check: exit 0 only if that service's liveliness token is there.

A reply is whatever a peer on ``status/**`` chose to send: bad UTF-8, bad JSON, a list, a map without
``role`` or ``id``, an error reply. Each is shown as far as it can be read, with what was wrong with it,
and never stops the command.
"""

from __future__ import annotations

import json
from typing import Any

import zenoh

from doanet.common import keys
from doanet.common.zenoh_session import open_session
from doanet.services.clients.config import StatusConfig

MAX_SHOWN = 2000  # characters of an unreadable reply that are printed


def parse_reply(key: str, payload: bytes, error: bool = False) -> dict[str, Any]:
    """One reply as a map with at least ``key``, ``role`` and ``id``; ``problem`` says what was wrong."""
    try:
        text, problems = payload.decode("utf-8"), []
    except UnicodeDecodeError:
        text, problems = payload.decode("utf-8", errors="replace"), ["bad_utf8"]
    if error:
        return {"key": key, "role": "?", "id": "?", "problem": "error_reply", "raw": text[:MAX_SHOWN]}
    try:
        body: Any = json.loads(text)
    except ValueError:
        return {"key": key, "role": "?", "id": "?", "problem": ",".join([*problems, "bad_json"]),
                "raw": text[:MAX_SHOWN]}
    if not isinstance(body, dict):
        body, problems = {"body": body}, [*problems, "not_a_map"]
    out = {"key": key, **body}
    for name in ("role", "id"):
        if not isinstance(out.get(name), str):
            problems.append(f"missing_{name}")
            out[name] = str(out.get(name, "?"))
    if problems:
        out["problem"] = ",".join(problems)
    return out


def query_status(session: zenoh.Session, site: str, role: str = "**", service_id: str = "*",
                 timeout_s: float = 5.0) -> list[dict[str, Any]]:
    """Every reply on ``status/{role}/{service_id}`` of ``site``, each read by :func:`parse_reply`."""
    replies = []
    for r in session.get(keys.status(site, role, service_id), timeout=timeout_s):
        sample = r.ok if r.ok is not None else r.err
        if sample is None:
            continue
        key = str(getattr(sample, "key_expr", "?"))
        replies.append(parse_reply(key, sample.payload.to_bytes(), error=r.ok is None))
    return replies


def main(cfg: StatusConfig) -> int:
    role, _, service_id = cfg.expect.partition("/")
    selector = keys.alive(cfg.site, role, service_id or "*") if cfg.expect else keys.alive(cfg.site, "**")
    with open_session(cfg) as session:
        alive = [str(r.ok.key_expr) for r in session.liveliness().get(selector, timeout=cfg.timeout_s)
                 if r.ok is not None]
        replies = query_status(session, cfg.site, timeout_s=cfg.timeout_s)
    print(json.dumps({"alive": sorted(alive), "status": sorted(replies, key=lambda r: (r["role"], r["id"]))},
                     indent=2, default=str))
    return 0 if alive else 1
