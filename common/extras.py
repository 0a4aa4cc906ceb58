"""Optional dependencies (pyproject.toml extras): a missing one is named with the ``pip install`` that adds it.

A robot that only runs a doa-agent or a pose-agent needs no simulation, plotting or recording library.
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: Optional dependencies and the extra that installs each (pyproject.toml ``[project.optional-dependencies]``).
EXTRAS = {"pyroomacoustics": "sim", "matplotlib": "viz", "mcap": "record", "rosbags": "ros2", "xxhash": "ros2",
          "foxglove": "viz"}
#: Where a module's distribution on PyPI has another name.
DISTRIBUTIONS = {"foxglove": "foxglove-sdk"}


class MissingExtra(RuntimeError):
    """An optional dependency is not installed; the message names it and the ``pip install`` that adds it."""


def missing_extra(exc: ModuleNotFoundError, extra: str | None = None) -> MissingExtra | None:
    """The ``MissingExtra`` for an import that failed on an optional dependency, else None.

    ``extra`` names the extra to install where the dependency comes with several (foxglove-sdk is in both
    ``viz`` and ``record``) and the caller knows which one it belongs to.
    """
    top = (exc.name or "").partition(".")[0]
    if top not in EXTRAS:
        return None
    extra = extra or EXTRAS[top]
    return MissingExtra(f"this needs {DISTRIBUTIONS.get(top, top)}, which is not installed; it comes with the "
                        f"{extra!r} extra: pip install 'doanet[{extra}]'")


def require_extra(module: str, extra: str | None = None) -> ModuleType:
    """Import the optional dependency ``module`` (a key of :data:`EXTRAS`) or raise its ``MissingExtra``."""
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        raise missing_extra(exc, extra) or exc from None
