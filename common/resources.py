"""The run-time data shipped in the wheel (``deploy/`` in a checkout, :mod:`doanet.deploy` when installed).

Code never derives data paths from ``__file__``: an installed wheel has no repository around it. Files are
read through :mod:`importlib.resources`, which sees the same folder in an editable install and in a wheel.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def data_path(relative: str) -> Path:
    """The packaged file or folder ``relative`` (``"zenoh/router.json5"``, ``"scenes/default.toml"``).

    doanet is always installed as plain files (never zipped), so the resource is a real path.
    """
    return Path(str(files("doanet.deploy").joinpath(relative)))


def user_path(path: str | Path) -> Path:
    """A path a user gave: the file itself if it exists, else the packaged file of that name, else as given.

    ``deploy/scenes/default.toml`` (as the README writes it, relative to a checkout) and ``scenes/default.toml``
    both find the packaged scene from any folder, so the README's commands work from an installed wheel too.
    """
    given = Path(path)
    if given.exists() or given.is_absolute():
        return given
    parts = given.parts[1:] if given.parts[:1] == ("deploy",) else given.parts
    if parts:
        packaged = data_path("/".join(parts))
        if packaged.exists():
            return packaged
    return given
