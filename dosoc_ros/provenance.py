"""Provenance recorded in every file the training tools write."""

from __future__ import annotations

import datetime as _dt
import subprocess
import sys

from dosoc_ros import __version__
from dosoc_ros.paths import share_dir


def git_revision() -> str:
    """The commit of the source checkout (``+dirty`` when it has changes), or ``unknown``."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=share_dir(),
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=share_dir(),
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(command: list[str] | None = None) -> dict:
    """Version, revision, time and the command line that produced a file."""
    return {
        "dosoc_ros_version": __version__,
        "git_revision": git_revision(),
        "created_utc": _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat(),
        "command": " ".join(command if command is not None else ["dosoc", *sys.argv[1:]]),
    }
