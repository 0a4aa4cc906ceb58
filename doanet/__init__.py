"""doanet: robots that hear, and together find where a sound came from.

The import package gathers the repository's folders: ``common/`` is :mod:`doanet.common` (messages, codec,
keys, config and the pure numpy cores), ``services/`` is :mod:`doanet.services` (the processes and clients)
and ``deploy/`` is :mod:`doanet.deploy` (the run-time data: zenoh configs, scenes, cameras).
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("doanet")
except PackageNotFoundError:  # running from a checkout that was never installed
    __version__ = "0+unknown"
