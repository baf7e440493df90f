"""Where the shipped ``params/`` and ``bags/`` folders are, however dosoc_ros was installed.

Order: ``$DOSOC_SHARE_DIR``; the source checkout this package was imported from (a
``pip install -e .`` or ``PYTHONPATH``); the ament share directory (``colcon build`` or an
apt install); ``<prefix>/share/dosoc_ros`` (a plain ``pip install .``).
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

PACKAGE = "dosoc_ros"


@lru_cache(maxsize=1)
def share_dir() -> Path:
    """The folder holding ``params/`` and ``bags/``."""
    env = os.environ.get("DOSOC_SHARE_DIR")
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[1]
    if (checkout / "params").is_dir() and (checkout / "package.xml").is_file():
        return checkout
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(PACKAGE))
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    return Path(sys.prefix) / "share" / PACKAGE


def params_dir() -> Path:
    return share_dir() / "params"


def bags_dir() -> Path:
    return share_dir() / "bags"


def resolve(path: str | Path) -> Path:
    """An existing path as given, else the same relative path under :func:`share_dir`.

    Lets ``params/nasa/cell.yaml`` work from any working directory.
    """
    path = Path(path)
    if path.is_absolute() or path.exists():
        return path
    shared = share_dir() / path
    return shared if shared.exists() else path


def display_path(path: str | Path) -> str:
    """``path`` relative to :func:`share_dir` when it lies inside it: reports name no machine paths."""
    path = Path(path)
    try:
        return str(path.resolve().relative_to(share_dir().resolve()))
    except ValueError:
        return str(path)
