"""How a service plugs into the ``doanet`` command line, without being imported until it runs.

A ``Command`` names its config class and its ``main`` by dotted path (``"package.module:attribute"``). The
config modules are light (standard library and :mod:`doanet.common.config` only), so ``doanet X --help``
imports one of them and nothing else; the service module, with its numpy, OpenCV or pyroomacoustics, is
imported when the command runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

from doanet.common.config import ServiceConfig


def _load(ref: str) -> Any:
    module, _, attribute = ref.partition(":")
    return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True)
class Command:
    """A ``doanet`` sub-command: its name, one-line help, config class and ``main(cfg)``, named lazily."""

    name: str
    help: str
    config_ref: str
    main_ref: str

    def config(self) -> type[ServiceConfig]:
        return cast(type[ServiceConfig], _load(self.config_ref))

    def main(self) -> Callable[[Any], int]:
        """The command's ``main`` (a missing optional dependency surfaces as ``ModuleNotFoundError``, which the
        CLI turns into the one line that names its extra)."""
        return cast(Callable[[Any], int], _load(self.main_ref))
