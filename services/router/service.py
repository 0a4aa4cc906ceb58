"""``doanet router``: a zenoh router run as a Python session in ``mode: "router"``."""

from __future__ import annotations

import logging
import threading

import zenoh

from doanet.common.counters import Counters
from doanet.services.router.config import RouterConfig
from doanet.services.runtime import Inbox, Presence, serve

log = logging.getLogger("doanet.router")


def run(session: zenoh.Session, cfg: RouterConfig, stop: threading.Event) -> None:
    counters = Counters(log)
    inbox = Inbox(counters)
    presence = Presence(session, cfg, "router", inbox)
    try:
        while not stop.is_set():
            envelope = inbox.get(0.2)
            if envelope is not None and envelope.query is not None:
                presence.reply(envelope, lambda: {"zid": str(session.info.zid())})
    finally:
        presence.close()
        inbox.close()


def main(cfg: RouterConfig) -> int:
    serve(cfg, run)
    return 0

