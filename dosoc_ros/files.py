"""File helpers shared by every tool: YAML in with ``safe_load``, anything out atomically."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import yaml

#: Mode of newly written files: readable by the nodes whichever user runs them.
DEFAULT_FILE_MODE = 0o644


class FileFormatError(ValueError):
    """A file exists but its content is unusable; the message names the file and the problem."""


def load_yaml_mapping(path: str | Path, what: str) -> dict:
    """Read a YAML (or JSON) file holding a mapping, with errors that name the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise FileFormatError(f"{what} {path}: cannot read ({exc.strerror or exc})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise FileFormatError(f"{what} {path}: not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise FileFormatError(f"{what} {path}: expected a mapping at the top level")
    return data


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename: never half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain write would have.
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else DEFAULT_FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Text form of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def dump_yaml(path: str | Path, data: dict, header: str = "") -> Path:
    """Write a mapping as block-style YAML, keys in the given order, atomically."""
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    prefix = "".join(f"# {line}\n" for line in header.splitlines())
    return atomic_write_text(path, prefix + body)
