"""File helpers shared by every tool: YAML in with ``safe_load``, text in plain or gzip-compressed,
anything out atomically."""

from __future__ import annotations

import codecs
import contextlib
import gzip
import os
import tempfile
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO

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


#: Bytes from the start of a file that tell its text encoding.
TEXT_HEAD_BYTES = 65536
#: The first two bytes of every gzip member (RFC 1952); a file is gzip by its content, not its name.
GZIP_MAGIC = b"\x1f\x8b"
#: Leading bytes of binary formats a measurement file is often mistaken for, and what they are.
_BINARY_SIGNATURES = (
    (b"PK\x03\x04", "a zip archive (an .xlsx workbook is one): unpack it or save the sheet as CSV"),
    (b"\xd0\xcf\x11\xe0", "an old Excel (.xls) workbook: save the sheet as CSV"),
    (b"\xfd7zXZ\x00", "xz-compressed: decompress it or recompress it with gzip"),
    (b"BZh", "bzip2-compressed: decompress it or recompress it with gzip"),
    (b"\x28\xb5\x2f\xfd", "zstd-compressed: decompress it or recompress it with gzip"),
    (b"\x89HDF", "an HDF5 file: export the table as CSV"),
    (b"PAR1", "a Parquet file: export the table as CSV"),
    (b"MATLAB", "a MATLAB .mat file: export the table as CSV"),
)


def read_text(path: str | Path, what: str) -> str:
    """The text of ``path``, decompressed first when its bytes are gzip (``.csv.gz``).

    UTF-8 (a leading byte-order mark dropped), UTF-16 with its byte-order mark, or Windows'
    8-bit text (:func:`text_encoding`). A file that is not text is refused in one line that says
    which it is not and, for common binary formats, what it looks like instead.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"{what} {path}: cannot read ({exc.strerror or exc})") from exc
    compressed = raw.startswith(GZIP_MAGIC)
    if compressed:
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as exc:
            raise FileFormatError(f"{what} {path}: gzip data is corrupt or truncated ({exc})") from exc
    encoding = text_encoding(raw[:TEXT_HEAD_BYTES]) or "utf-8"
    try:
        return raw.decode(encoding, errors=decode_errors(encoding))
    except UnicodeDecodeError as exc:
        raise FileFormatError(f"{what} {path}: {_not_text(raw, exc, compressed)}") from None


#: Byte-order marks of UTF-16 text (a spreadsheet's "Unicode text" export).
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
#: Share of ASCII bytes above which a file that is not UTF-8 is read as :data:`FALLBACK_ENCODING`.
MIN_ASCII_SHARE = 0.95
#: Windows' 8-bit text, what a file that is not UTF-8 but text most likely is (a degree sign in a
#: header); its few undefined bytes read as U+FFFD.
FALLBACK_ENCODING = "cp1252"


def text_encoding(head: bytes) -> str | None:
    """The encoding of a text file by its first bytes: UTF-16 by its byte-order mark, UTF-8 where
    they decode as it (NUL bytes included: UTF-16 without its mark reads as UTF-8), else
    :data:`FALLBACK_ENCODING` where they are nearly all ASCII (a CSV of numbers with a degree sign
    in its header); None where they look binary (a NUL byte, a known binary format's signature, or
    mostly bytes beyond ASCII)."""
    if head.startswith(_UTF16_BOMS):
        return "utf-16"
    try:
        codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
        return "utf-8-sig"
    except UnicodeDecodeError:
        pass
    if b"\x00" in head or any(head.startswith(magic) for magic, _ in _BINARY_SIGNATURES):
        return None
    ascii_share = sum(b < 0x80 for b in head) / max(len(head), 1)
    return FALLBACK_ENCODING if ascii_share >= MIN_ASCII_SHARE else None


def decode_errors(encoding: str) -> str:
    """How undecodable bytes are handled: replaced in the fallback encoding, refused in the others."""
    return "replace" if encoding == FALLBACK_ENCODING else "strict"


def _not_text(raw: bytes, exc: UnicodeDecodeError, compressed: bool) -> str:
    """Why bytes that do not decode are not a CSV file, for :func:`read_text`'s message."""
    where = f"byte 0x{raw[exc.start]:02x} at offset {exc.start} is not UTF-8"
    if compressed:
        return f"gzip-compressed, but what it holds is not UTF-8 text ({where})"
    kind = next((k for magic, k in _BINARY_SIGNATURES if raw.startswith(magic)), None)
    if kind is not None:
        return f"neither CSV text (UTF-8) nor gzip-compressed CSV; it looks like {kind}"
    return f"neither CSV text (UTF-8) nor gzip-compressed CSV ({where})"


@contextlib.contextmanager
def atomic_output(path: str | Path, mode: str = "wb") -> Iterator[IO]:
    """A handle on a temporary file beside ``path`` that replaces it only once the block ends
    without an error (flushed and synced first): a file is never half-written, and a failed
    write leaves the old one in place."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    text = {} if "b" in mode else {"encoding": "utf-8", "newline": ""}
    try:
        with os.fdopen(fd, mode, **text) as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain write would have.
        os.chmod(tmp, path.stat().st_mode & 0o777 if path.exists() else DEFAULT_FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename: never half-written."""
    with atomic_output(path) as handle:
        handle.write(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Text form of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def dump_yaml(path: str | Path, data: dict, header: str = "") -> Path:
    """Write a mapping as block-style YAML, keys in the given order, atomically."""
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    prefix = "".join(f"# {line}\n" for line in header.splitlines())
    return atomic_write_text(path, prefix + body)
