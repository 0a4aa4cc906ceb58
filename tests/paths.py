"""Where the checkout is: tests read the repository's own files (compose, scripts, deploy/)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
