"""doanet: robots that hear, and together find where a sound came from.

The import package gathers the repository's folders: ``common/`` is :mod:`doanet.common` (messages, codec,
keys, config and the pure numpy cores), ``services/`` is :mod:`doanet.services` (the processes and clients)
and ``deploy/`` is :mod:`doanet.deploy` (the run-time data: zenoh configs, scenes, cameras).
"""

from __future__ import annotations


def __getattr__(name: str) -> str:
    """``doanet.__version__``, read from the installed metadata only when asked (importlib.metadata is slow)."""
    if name != "__version__":
        raise AttributeError(f"module 'doanet' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("doanet")
    except PackageNotFoundError:  # running from a checkout that was never installed
        return "0+unknown"
