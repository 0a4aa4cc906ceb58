"""Typed, layered service configuration: TOML file, then ``DOANET_*`` environment, then flags.

Each service declares one frozen dataclass deriving from ``ServiceConfig``; every
field is a setting, documented by ``setting(default, "help")``. The same field
``rate_hz`` is ``rate_hz = 10`` in the file, ``DOANET_RATE_HZ=10`` in the
environment and ``--rate-hz 10`` on the command line. Anything wrong — an
unknown key in the file, a value of the wrong type, a failed check — stops
start-up with a ``ConfigError`` that names the key and where it came from.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from doanet.common.endpoints import endpoint_problem
from doanet.common.keys import is_valid_id
from doanet.common.resources import user_path

ENV_PREFIX = "DOANET_"
C = TypeVar("C", bound="ServiceConfig")


class ConfigError(ValueError):
    """A setting that cannot be used; the message names the key and its origin."""


def setting(default: Any, help: str, *, positional: bool = False, nargs: int | None = None) -> Any:
    """A config field with its help text (lists and tuples become tuples).

    ``positional=True`` makes it a positional command-line argument (e.g. the FILE of
    ``doanet doa analyze FILE``); it can still come from the file or environment. ``nargs`` is the number
    of values a list setting needs (the flag itself takes any number, ``--band 300 3500`` or ``300,3500``).
    """
    meta = {"help": help, "positional": positional, "nargs": nargs}
    if isinstance(default, list | tuple):
        value = tuple(default)
        return field(default_factory=lambda: value, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class ServiceConfig:
    """Settings every service shares: which site, and how to reach zenoh."""

    site: str = setting("lab", "site name: the key-expression prefix doanet/{site}/...")
    service_id: str = setting("", "id of this service instance (default: derived from its role)")
    mode: str = setting("client", "zenoh mode: client, peer or router")
    connect: tuple[str, ...] = setting((), "zenoh endpoint to connect to (repeatable; default: the zenoh "
                                           "config file's, else tcp/127.0.0.1:7447)")
    listen: tuple[str, ...] = setting((), "zenoh endpoint to listen on (repeatable)")
    zenoh_config: str = setting("", "JSON5 zenoh config file applied before the settings above")
    log_level: str = setting("INFO", "logging level: DEBUG, INFO, WARNING, ERROR")

    def validate(self) -> None:
        """Check values; subclasses extend and call ``super().validate()``."""
        require(is_valid_id(self.site), "site", f"{self.site!r} is not a valid id (letters, digits, _ . -)")
        require(not self.service_id or is_valid_id(self.service_id), "service_id", "not a valid id")
        require(self.mode in ("client", "peer", "router"), "mode", "must be client, peer or router")
        require(self.log_level.upper() in ("DEBUG", "INFO", "WARNING", "ERROR"), "log_level", "unknown level")
        for key, endpoints in (("connect", self.connect), ("listen", self.listen)):
            for endpoint in endpoints:
                problem = endpoint_problem(endpoint, listen=key == "listen")
                require(problem is None, key, str(problem))
        if self.zenoh_config:
            require(user_path(self.zenoh_config).is_file(), "zenoh_config", f"no such file {self.zenoh_config!r}")


def require(condition: bool, key: str, message: str) -> None:
    """Raise a ``ConfigError`` naming ``key`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(f"config key {key!r}: {message}")


def add_arguments(parser: argparse.ArgumentParser, cls: type[ServiceConfig]) -> None:
    """Add ``--config`` and one flag per field of ``cls``; the help shows each default.

    The flags' own defaults stay None, so that the file and environment layers below them still count. A
    list flag takes values separated by spaces or commas, and may be repeated (``--channels 0,1 --channels 2``).
    """
    parser.add_argument("--config", metavar="FILE", help="TOML config file (then DOANET_* env, then flags)")
    for f in dataclasses.fields(cls):
        kind = _field_type(cls, f.name)
        flag = "--" + f.name.replace("_", "-")
        helptext = f"{f.metadata.get('help', '')} (default: {_shown(f)}) [env {ENV_PREFIX}{f.name.upper()}]"
        if f.metadata.get("positional"):
            parser.add_argument(f.name, nargs="*" if _is_tuple(kind) else "?", default=None,
                                metavar=f.name.upper(), help=helptext)
        elif kind is bool:
            parser.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None,
                                help=helptext)
        elif _is_tuple(kind):
            parser.add_argument(flag, dest=f.name, action="extend", nargs="+", default=None, metavar="V",
                                help=helptext)
        else:
            parser.add_argument(flag, dest=f.name, default=None, metavar=f.name.upper(), help=helptext)


def _shown(f: dataclasses.Field[Any]) -> str:
    """A field's default as a user would type it (lists comma-separated, '' for empty)."""
    value = f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[operator]
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value) or "''"
    return "''" if value == "" else str(value)


def load_config(
    cls: type[C],
    args: argparse.Namespace | None = None,
    env: Mapping[str, str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> C:
    """Build and validate ``cls`` from file (``args.config``), environment and flags, in that order."""
    env = os.environ if env is None else env
    values: dict[str, Any] = {}
    config_file = getattr(args, "config", None) or env.get(ENV_PREFIX + "CONFIG")
    if config_file:
        values.update(_from_file(cls, Path(config_file)))
    names = {f.name for f in dataclasses.fields(cls)}
    for name in names:
        raw = env.get(ENV_PREFIX + name.upper())
        if raw is not None and raw != "":
            values[name] = _coerce(cls, name, raw, f"{ENV_PREFIX}{name.upper()}")
    if args is not None:
        for name in names:
            raw = getattr(args, name, None)
            if raw is not None and raw != []:
                values[name] = _coerce(cls, name, raw, "--" + name.replace("_", "-"))
    for name, raw in (overrides or {}).items():
        values[name] = _coerce(cls, name, raw, name)
    config = cls(**values)
    config.validate()
    return config


def read_toml(path: str | Path, what: str = "config file") -> dict[str, Any]:
    """A TOML file as a dict; a missing or malformed file is a ``ConfigError`` naming it."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{what} {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None


def _from_file(cls: type[ServiceConfig], path: Path) -> dict[str, Any]:
    data = read_toml(path)
    names = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, raw in data.items():
        if key not in names:
            raise ConfigError(f"config key {key!r} in {str(path)!r} is unknown; known keys: {sorted(names)}")
        values[key] = _coerce(cls, key, raw, f"{path}:{key}")
    return values


def _coerce(cls: type[ServiceConfig], name: str, raw: Any, origin: str) -> Any:
    kind = _field_type(cls, name)
    try:
        if _is_tuple(kind):
            items = raw.split(",") if isinstance(raw, str) else raw
            if not isinstance(items, Sequence):
                raise TypeError("expected a list")
            if origin.startswith("--"):  # flags: "0,1 2" and repeated flags all give one flat list
                items = [part for item in items for part in str(item).split(",")]
            inner = typing.get_args(kind)[0]
            values = tuple(_scalar(inner, item) for item in items if not (isinstance(item, str) and not item))
            need = {f.name: f for f in dataclasses.fields(cls)}[name].metadata.get("nargs")
            if need is not None and len(values) != need:
                raise ValueError(f"needs {need} values, got {len(values)}: {raw!r}")
            return values
        return _scalar(kind, raw)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"config key {name!r} from {origin}: {exc}") from None


def _scalar(kind: Any, raw: Any) -> Any:
    if kind is bool:
        if isinstance(raw, bool):
            return raw
        text = str(raw).strip().lower()
        if text in ("1", "true", "yes", "on"):
            return True
        if text in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected true or false, got {raw!r}")
    if kind is int:
        if isinstance(raw, float) and not raw.is_integer():
            raise ValueError(f"expected an integer, got {raw!r}")
        return int(raw)
    if kind is float:
        value = float(raw)
        if not math.isfinite(value):
            raise ValueError(f"expected a finite number, got {raw!r}")
        return value
    if isinstance(raw, dict | list):
        raise ValueError(f"expected a single value, got {raw!r}")
    return str(raw).strip() if isinstance(raw, str) else str(raw)


def _field_type(cls: type[ServiceConfig], name: str) -> Any:
    hints = typing.get_type_hints(cls)
    kind = hints[name]
    if isinstance(kind, types.UnionType):  # "X | None" settings are not used; keep the first member
        kind = typing.get_args(kind)[0]
    return kind


def _is_tuple(kind: Any) -> bool:
    return typing.get_origin(kind) is tuple
