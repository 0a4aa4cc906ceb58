"""What the fusion's session listens to: a site's every sensor, or, while the site is full, only the known ones.

A flood of made-up sensor ids is refused by the intake anyway, but every sample still has to reach the
fusion's process and run a Python callback, which on a busy machine delays the honest samples queued
behind it. While the sensor table is full the wildcard subscriptions (``doa/*``, ``pose/*``) are
replaced by one per known sensor, so the router drops the unknown ids' samples before they are sent;
once a sensor expires and there is room again, the wildcards come back. The new subscriptions are
declared before the old ones are undeclared, so nothing of the known sensors is missed (a sample seen
twice in the overlap is counted ``duplicate`` or replaces its twin pose).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import zenoh

from doanet.common import keys
from doanet.services.fusion.intake import Intake
from doanet.services.runtime import Inbox

log = logging.getLogger("doanet.fusion")


class Subscriptions:
    """The fusion's DOA and pose subscriptions, switched between open (wildcards) and closed (known ids)."""

    def __init__(self, session: zenoh.Session, site: str, inbox: Inbox, intake: Intake) -> None:
        self._session, self._site, self._inbox, self._intake = session, site, inbox, intake
        self._declared: list[Any] = []
        self.closed_to: frozenset[str] | None = None  # None: open to every sensor
        self._seen_version = -1
        self._open()

    def update(self) -> None:
        """Close to the known sensors when the table is full; reopen when it has room or they change.

        Called after every batch of input: the known ids are only looked at when the table changed.
        """
        table = self._intake.sensors
        if table.version == self._seen_version:
            return
        self._seen_version = table.version
        full = len(table) >= self._intake.settings.max_sensors
        known = frozenset(table.ids())
        if full and self.closed_to != known:
            self._swap(lambda: self._close(known))
            self._intake.counters.inc("subscriptions_closed")
            log.warning("site full (%d sensors): listening only to the known ones", len(known))
        elif not full and self.closed_to is not None:
            self._swap(self._open)
            log.info("site has room again: listening to every sensor")

    def _swap(self, declare: Callable[[], None]) -> None:
        old, self._declared = self._declared, []
        declare()
        for sub in old:
            self._inbox.unsubscribe(sub)

    def _open(self) -> None:
        self.closed_to = None
        self._declared += [self._inbox.subscribe(self._session, keys.doa(self._site), "doa", self._intake.admit),
                           self._inbox.subscribe(self._session, keys.pose(self._site), "pose", self._intake.admit)]

    def _close(self, known: frozenset[str]) -> None:
        self.closed_to = known
        for sensor_id in sorted(known):
            self._declared += [self._inbox.subscribe(self._session, keys.doa(self._site, sensor_id), "doa"),
                               self._inbox.subscribe(self._session, keys.pose(self._site, sensor_id), "pose")]
