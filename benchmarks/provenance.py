"""Where a results file came from: the commit, whether the tree had uncommitted changes, the command, when,
and how busy the shared machine was. Every benchmark stamps what it saves with :func:`stamp`."""

from __future__ import annotations

import contextlib
import datetime
import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str:
    try:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout if done.returncode == 0 else ""  # not stripped: a status line starts with a space


def _module(script: str) -> str:
    """``benchmarks.tracking`` for ``.../benchmarks/tracking.py`` (run with ``python -m``)."""
    path = Path(script).resolve()
    try:
        return ".".join(path.relative_to(ROOT).with_suffix("").parts)
    except ValueError:
        return path.stem


def provenance() -> dict[str, Any]:
    """The commit (``""`` outside a git checkout), ``dirty`` (uncommitted changes to tracked code, results
    files aside), the command line, the UTC time and the 1-minute load average at the time of saving."""
    changed = [line[3:] for line in _git("status", "--porcelain", "--untracked-files=no").splitlines()]
    return {"commit": _git("rev-parse", "HEAD").strip(),
            "dirty": any(not path.startswith("benchmarks/results/") for path in changed),
            "argv": ["python", "-m", _module(sys.argv[0]), *sys.argv[1:]] if sys.argv and sys.argv[0] else [],
            "utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "load_average_1min": round(os.getloadavg()[0], 2)}


def stamp(result: dict[str, Any]) -> dict[str, Any]:
    """``result`` with its ``provenance`` (a merged file keeps its parts' under ``parts``)."""
    return {**result, "provenance": provenance()}


@contextlib.contextmanager
def revision_tree(revision: str, benchmarks: Sequence[str], prefix: str) -> Iterator[Path]:
    """A temporary copy of the code at ``revision`` (``git archive``), with this tree's ``benchmarks/`` files
    named in ``benchmarks`` over its own, so a benchmark can run the older code beside this tree's."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision], capture_output=True, check=True)
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(tmp, filter="data")
        for name in (*benchmarks, "provenance.py"):
            shutil.copy(ROOT / "benchmarks" / name, Path(tmp) / "benchmarks" / name)
        yield Path(tmp)


def rows_in(tree: Path, module: str, args: Sequence[str]) -> Any:
    """What ``python -m module --rows args`` prints (JSON), run in a fresh process on the code of ``tree``."""
    out = subprocess.run([sys.executable, "-m", module, "--rows", *args], cwd=tree,
                         env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)
