"""Atomic writes: whole or nothing, and readable like a plain write; text in, plain or gzip."""

from __future__ import annotations

import gzip
import os
import stat

import pytest

from dosoc_ros.files import FileFormatError, atomic_write_text, read_text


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


def test_read_text_takes_plain_and_gzip_text_by_content_not_name(tmp_path):
    plain = tmp_path / "a.csv"
    plain.write_text("\ufefftime_s\n1\n", encoding="utf-8")
    packed = tmp_path / "b.dat"  # gzip told by its bytes, whatever the name
    packed.write_bytes(gzip.compress(b"time_s\n1\n"))
    misnamed = tmp_path / "c.csv.gz"  # plain text under a .gz name is still text
    misnamed.write_text("time_s\n1\n")
    assert {read_text(p, "input") for p in (plain, packed, misnamed)} == {"time_s\n1\n"}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"PK\x03\x04\x14\x00\x00\x00\x08\x00\xff\xfe", "neither CSV text (UTF-8) nor gzip-compressed CSV; "),
        (bytes(range(128, 256)), "neither CSV text (UTF-8) nor gzip-compressed CSV (byte 0x80 at offset 0"),
        (gzip.compress(b"time_s\n1\n", mtime=0)[:12], "gzip data is corrupt or truncated"),
        (
            gzip.compress(bytes(range(128, 256)), mtime=0),
            "gzip-compressed, but what it holds is not UTF-8 text",
        ),
    ],
)
def test_read_text_names_the_file_and_what_it_is_not(tmp_path, content, message):
    path = tmp_path / "x.csv.gz"
    path.write_bytes(content)
    with pytest.raises(FileFormatError) as caught:
        read_text(path, "input")
    text = str(caught.value)
    assert text.startswith(f"input {path}: ") and message in text and "\n" not in text


def test_read_text_of_a_missing_file_says_cannot_read(tmp_path):
    with pytest.raises(FileFormatError, match="cannot read"):
        read_text(tmp_path / "nope.csv", "input")
