"""Atomic writes: whole or nothing, and readable like a plain write."""

from __future__ import annotations

import os
import stat

import pytest

from dosoc_ros.files import atomic_write_text


def test_new_file_is_world_readable_and_existing_mode_is_kept(tmp_path):
    path = atomic_write_text(tmp_path / "a.yaml", "x: 1\n")
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    os.chmod(path, 0o600)
    atomic_write_text(path, "x: 2\n")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and path.read_text() == "x: 2\n"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = atomic_write_text(tmp_path / "a.yaml", "old\n")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write_text(path, "new\n")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.yaml"]
