"""``doanet status``: asks every service of a site for its health and counters.

With ``--expect ROLE/ID`` it is a health check: exit 0 only if that service's liveliness token is there.
"""

from __future__ import annotations

import json

from doanet.common import keys
from doanet.common.zenoh_session import open_session
from doanet.services.clients.config import StatusConfig


def main(cfg: StatusConfig) -> int:
    role, _, service_id = cfg.expect.partition("/")
    selector = keys.alive(cfg.site, role, service_id or "*") if cfg.expect else keys.alive(cfg.site, "**")
    with open_session(cfg) as session:
        alive = [str(r.ok.key_expr) for r in session.liveliness().get(selector, timeout=cfg.timeout_s)
                 if r.ok is not None]
        replies = [json.loads(r.ok.payload.to_bytes()) for r in session.get(keys.status(cfg.site, "**"),
                   timeout=cfg.timeout_s) if r.ok is not None]
    print(json.dumps({"alive": sorted(alive), "status": sorted(replies, key=lambda r: (r["role"], r["id"]))},
                     indent=2))
    return 0 if alive else 1
