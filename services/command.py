"""How a service plugs into the ``doanet`` command line."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from doanet.common.config import ServiceConfig


@dataclass(frozen=True)
class Command:
    """A ``doanet`` sub-command: its config class and the ``main(cfg)`` that runs it."""

    name: str
    help: str
    config: type[ServiceConfig]
    main: Callable[[Any], int]
