"""rosbag2 bags with MCAP storage: write, read and recover (no ROS install needed).

A bag is a directory holding ``metadata.yaml`` (rosbag2 metadata format version 9, as
ROS 2 Jazzy writes it) and one ``<dir>_0.mcap`` file with the ``ros2`` MCAP profile: one
``ros2msg`` schema per message type, one ``cdr`` channel per topic carrying the publishers'
offered QoS profiles and the type hash, messages stamped with their log (receive) time.
``ros2 bag play``, ``ros2 bag info`` and ``rosbags`` read these bags.

Writing goes through ``mcap.writer.Writer`` rather than ``rosbags.rosbag2.Writer`` so the
chunk size and the flush interval are ours: every chunk is written out and flushed to the
operating system at least every ``flush_interval_s``, so a recorder killed with SIGKILL
loses at most about that much data. Such a bag has no summary section and no
``metadata.yaml``. :func:`recover_bag` salvages it, or a bag with damaged bytes: it keeps
every chunk that passes its checks, skips the damaged ones and resynchronises after them,
and writes a new bag beside the original (which it never modifies), reporting what it
skipped and lost.
"""

from __future__ import annotations

import mmap
import os
import re
import shutil
import struct
import tempfile
import threading
import time
import zlib
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

import yaml
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.typesys import Stores, get_typestore

from dosoc_ros import __version__
from dosoc_ros.files import FileFormatError, atomic_write_text
from dosoc_ros.units import NS_PER_S

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
STORAGE_ID = "mcap"
ROS_DISTRO = "jazzy"
SERIALIZATION_FORMAT = "cdr"
LIBRARY = f"dosoc_ros-{__version__} (mcap-python)"
#: Default upper bound on the data a SIGKILL loses (seconds of recording).
FLUSH_INTERVAL_S = 0.5
#: Default chunk size in bytes (uncompressed); a chunk is also closed every flush interval.
CHUNK_SIZE_BYTES = 64 * 1024


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy message types known to ``rosbags`` (definitions, hashes, CDR codec)."""
    return get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class BagTopic:
    """One recorded topic: name, type, type definition and the publishers' offered QoS."""

    name: str
    msgtype: str
    msgdef: str
    type_hash: str
    offered_qos: tuple[Qos, ...] = ()
    serialization_format: str = SERIALIZATION_FORMAT

    @classmethod
    def of_type(cls, name: str, msgtype: str, offered_qos: Iterable[Qos] = ()) -> BagTopic:
        """A topic of a message type from the Jazzy type store (definition and hash filled in)."""
        store = typestore()
        if msgtype not in store.types:
            raise FileFormatError(f"topic {name}: message type {msgtype!r} is not a known ROS 2 Jazzy type")
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        return cls(name, msgtype, msgdef, store.hash_rihs01(msgtype), tuple(offered_qos))

    def channel_metadata(self) -> dict[str, str]:
        """The MCAP channel metadata rosbag2 writes: QoS as a YAML string, and the type hash."""
        qos_text = yaml.safe_dump(dump_qos_v9(list(self.offered_qos)), sort_keys=False).strip()
        return {
            "offered_qos_profiles": qos_text if self.offered_qos else "",
            "topic_type_hash": self.type_hash,
        }

    def topic_metadata(self) -> dict:
        """The ``topic_metadata`` entry of ``metadata.yaml``."""
        return {
            "name": self.name,
            "type": self.msgtype,
            "serialization_format": self.serialization_format,
            "offered_qos_profiles": dump_qos_v9(list(self.offered_qos)),
            "type_description_hash": self.type_hash,
        }


@dataclass
class BagStats:
    """Message counts and the log-time span of what has been written."""

    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, topic: str, log_time_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None else self.end_ns - self.start_ns


def bag_metadata(
    topics: Iterable[BagTopic], stats: BagStats, mcap_name: str, custom_data: dict[str, str] | None = None
) -> dict:
    """The ``metadata.yaml`` content (format version 9) for one MCAP file."""
    start = {"nanoseconds_since_epoch": stats.start_ns or 0}
    duration = {"nanoseconds": stats.duration_ns}
    return {
        "rosbag2_bagfile_information": {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_ID,
            "duration": duration,
            "starting_time": start,
            "message_count": stats.message_count,
            "topics_with_message_count": [
                {"topic_metadata": t.topic_metadata(), "message_count": stats.counts.get(t.name, 0)}
                for t in topics
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [mcap_name],
            "files": [
                {
                    "path": mcap_name,
                    "starting_time": start,
                    "duration": duration,
                    "message_count": stats.message_count,
                }
            ],
            "custom_data": dict(custom_data) if custom_data else None,
            "ros_distro": ROS_DISTRO,
        }
    }


class _NoAliasDumper(yaml.SafeDumper):
    """Writes repeated values in full (rosbag2 metadata never uses YAML anchors)."""

    def ignore_aliases(self, data) -> bool:
        return True


def _dump(data: dict) -> str:
    return yaml.dump(data, Dumper=_NoAliasDumper, sort_keys=False, default_flow_style=False, width=200)


class McapBagFile:
    """The MCAP half of a bag, written to an open binary stream; not thread-safe on its own."""

    def __init__(self, stream: BinaryIO, chunk_size_bytes: int = CHUNK_SIZE_BYTES, compress: bool = True):
        self._writer = McapWriter(
            stream,
            chunk_size=chunk_size_bytes,
            compression=CompressionType.ZSTD if compress else CompressionType.NONE,
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.topics: dict[str, BagTopic] = {}
        self.stats = BagStats()

    def add_topic(self, topic: BagTopic) -> None:
        """Register a topic (once); its schema is registered with the first topic of its type."""
        if topic.name in self.topics:
            if self.topics[topic.name].msgtype != topic.msgtype:
                raise ValueError(f"topic {topic.name} already recorded as {self.topics[topic.name].msgtype}")
            return
        if topic.msgtype not in self._schemas:
            self._schemas[topic.msgtype] = self._writer.register_schema(
                topic.msgtype, "ros2msg", topic.msgdef.encode()
            )
        self._channels[topic.name] = self._writer.register_channel(
            topic.name, topic.serialization_format, self._schemas[topic.msgtype], topic.channel_metadata()
        )
        self.topics[topic.name] = topic

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Add one serialized message of a registered topic."""
        try:
            channel = self._channels[topic]
        except KeyError:
            raise ValueError(f"topic {topic} was not added to the bag") from None
        seq = self.stats.counts.get(topic, 0)
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(channel, log_time_ns, bytes(data), publish, sequence=seq % 2**32)
        self.stats.add(topic, log_time_ns)

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the operating system."""
        self._writer.flush()

    def finish(self, metadata_text: str) -> None:
        """Write rosbag2's metadata record, the summary section and the footer."""
        self._writer.add_metadata("rosbag2", {"serialized_metadata": metadata_text})
        self._writer.finish()


class BagWriter:
    """Writes a rosbag2 MCAP bag directory; safe to call from several threads.

    ``flush_interval_s`` bounds how much a SIGKILL loses: a chunk is flushed by the first
    :meth:`write` or :meth:`flush_if_due` after it has been open that long.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        flush_interval_s: float = FLUSH_INTERVAL_S,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
        compress: bool = True,
        overwrite: bool = False,
    ):
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be positive, got {flush_interval_s}")
        self.path = Path(path)
        if self.path.exists() and (not overwrite or not self.path.is_dir()):
            raise FileExistsError(f"bag {self.path} already exists; choose another path or remove it")
        if self.path.exists():
            for old in (*self.path.glob("*.mcap"), self.path / METADATA_FILE):
                old.unlink(missing_ok=True)
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_name = f"{self.path.name}_0.mcap"
        self.flush_interval_s = flush_interval_s
        self._stream = (self.path / self.mcap_name).open("xb")
        self._file = McapBagFile(self._stream, chunk_size_bytes, compress)
        self._lock = threading.Lock()
        self._last_flush = time.monotonic()
        self.closed = False
        #: String pairs for ``metadata.yaml``'s ``custom_data`` (provenance, say), set before close.
        self.custom_data: dict[str, str] = {}

    @property
    def stats(self) -> BagStats:
        return self._file.stats

    @property
    def topics(self) -> dict[str, BagTopic]:
        return self._file.topics

    def add_topic(self, topic: BagTopic) -> None:
        with self._lock:
            self._check_open()
            self._file.add_topic(topic)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        with self._lock:
            self._check_open()
            self._file.write(topic, log_time_ns, data, publish_time_ns)
            self._flush_if_due_locked()

    def flush_if_due(self) -> None:
        """Flush if the open chunk is older than the flush interval (call from a timer)."""
        with self._lock:
            if not self.closed:
                self._flush_if_due_locked()

    def _flush_if_due_locked(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= self.flush_interval_s:
            self._file.flush()
            self._last_flush = now

    def close(self) -> Path:
        """Finish the MCAP file and write ``metadata.yaml``; the bag is then complete."""
        with self._lock:
            if self.closed:
                return self.path
            self.closed = True
            meta = bag_metadata(
                self._file.topics.values(), self._file.stats, self.mcap_name, self.custom_data
            )
            text = _dump(meta)
            self._file.finish(text)
            self._stream.close()
            atomic_write_text(self.path / METADATA_FILE, text)
        return self.path

    def _check_open(self) -> None:
        if self.closed:
            raise ValueError(f"bag {self.path} is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class BagMessage:
    """One message as stored: topic, type, log time and the CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class BagInfo:
    """What ``metadata.yaml`` says about a bag."""

    path: Path
    topics: tuple[BagTopic, ...]
    counts: dict[str, int]
    start_ns: int
    duration_ns: int
    message_count: int


def _open_reader(path: str | Path) -> Reader:
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"bag {path}: no such directory (a bag is a directory holding {METADATA_FILE})")
    if path.is_file():
        raise FileFormatError(
            f"bag {path}: is a file; a bag is the directory holding {METADATA_FILE} and the .mcap: give that"
        )
    if not (path / METADATA_FILE).is_file():
        hint = " (an interrupted recording? run `dosoc bag recover`)" if any(path.glob("*.mcap")) else ""
        raise FileFormatError(f"bag {path}: no {METADATA_FILE}{hint}")
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, McapError, ValueError, struct.error, OverflowError, MemoryError) as exc:
        # rosbags trusts the summary's lengths and strings: a damaged one raises the others
        # (MemoryError: a length of petabytes), which say the same as its own errors.
        raise FileFormatError(
            f"bag {path}: cannot read ({exc or type(exc).__name__}); a file cut short or damaged: "
            "`dosoc bag recover` salvages it"
        ) from exc
    except OSError as exc:
        raise FileFormatError(f"bag {path}: cannot read ({exc})") from exc
    return reader


def _topic_of(connection) -> BagTopic:
    return BagTopic(
        connection.topic,
        connection.msgtype,
        connection.msgdef.data,
        connection.digest,
        tuple(connection.ext.offered_qos_profiles),
        connection.ext.serialization_format,
    )


def bag_info(path: str | Path) -> BagInfo:
    """Topics (with QoS), counts and time span of a bag."""
    reader = _open_reader(path)
    try:
        topics = tuple(_topic_of(c) for c in reader.connections)
        counts = {c.topic: c.msgcount for c in reader.connections}
        return BagInfo(Path(path), topics, counts, reader.start_time, reader.duration, reader.message_count)
    finally:
        reader.close()


def read_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Messages of a bag (optionally of some topics only) in log-time order.

    Raises :class:`FileFormatError` after the last message read where fewer were read than the
    bag's metadata counts on those topics (chunks no message index lists, which rosbags' indexed
    reader skips, or a damaged file): a short read is never taken for the whole bag.
    """
    reader = _open_reader(path)
    try:
        wanted = None if topics is None else set(topics)
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if not connections:
            return
        read = 0
        try:
            for conn, log_time_ns, data in reader.messages(connections=connections):
                read += 1
                yield BagMessage(conn.topic, conn.msgtype, log_time_ns, bytes(data))
        except (ReaderError, McapError) as exc:
            raise FileFormatError(f"bag {path}: cannot read messages ({exc})") from exc
        expected = sum(c.msgcount for c in connections)
        if read < expected:
            raise FileFormatError(
                f"bag {path}: read {read} of the {expected} messages its metadata counts on "
                f"{', '.join(sorted({c.topic for c in connections}))}; `dosoc bag info {path}` "
                "checks the file and says why"
            )
    finally:
        reader.close()


def deserialize(message: BagMessage):
    """The message as a ``rosbags`` object (fields as attributes, arrays as numpy)."""
    return typestore().deserialize_cdr(message.data, message.msgtype)


def serialize(msg, msgtype: str) -> bytes:
    """CDR bytes of a ``rosbags`` message object."""
    return bytes(typestore().serialize_cdr(msg, msgtype))


def starts_with_header(msgtype: str) -> bool:
    """Whether the type's first field is a ``std_msgs/msg/Header`` (so its CDR opens with the stamp)."""
    try:
        fields = typestore().fielddefs[msgtype][1]
    except KeyError:
        return False
    return bool(fields) and fields[0][1][1] == "std_msgs/msg/Header"


def header_stamp_ns(data: bytes) -> int:
    """The header stamp of a CDR message whose first field is a Header, without deserialising it.

    CDR opens with a 4-byte encapsulation (second byte odd: little endian), then the
    stamp's int32 seconds and uint32 nanoseconds.
    """
    if len(data) < 12:
        raise FileFormatError(f"a {len(data)}-byte message is too short to hold a header stamp")
    sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * NS_PER_S + nanosec


# --- Recovery -------------------------------------------------------------------------------
#
# The MCAP file is read record by record from a read-only memory map, with the record classes
# of the ``mcap`` package: each record is an opcode byte, a little-endian uint64 length and
# that many bytes. A chunk is kept only if its header fields agree with its length, it
# decompresses to exactly the size it declares and its CRC matches; it is skipped otherwise.
# When a length cannot be trusted the walk resynchronises: it scans forward for the next
# position holding a chunk that passes every check, or a message index record (both are
# far too constrained to appear by chance). The summary section, when its CRC matches,
# gives the channel definitions of chunks that were lost and the expected message counts.

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Footer record: opcode, length, summary start, summary offset start, summary CRC.
_FOOTER_RECORD = 1 + 8 + 8 + 8 + 4
#: Largest uncompressed chunk recovery decompresses (a damaged size must not exhaust memory).
MAX_CHUNK_BYTES = 1 << 30
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)
_RECORD_CLASSES = {
    Opcode.HEADER: Header,
    Opcode.FOOTER: Footer,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.MESSAGE_INDEX: MessageIndex,
    Opcode.CHUNK_INDEX: ChunkIndex,
    Opcode.ATTACHMENT: Attachment,
    Opcode.ATTACHMENT_INDEX: AttachmentIndex,
    Opcode.STATISTICS: Statistics,
    Opcode.METADATA: Metadata,
    Opcode.METADATA_INDEX: MetadataIndex,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
    Opcode.DATA_END: DataEnd,
}
_CHUNK_RECORDS = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE)
_COMPRESSIONS = (b"", b"zstd", b"lz4")
_RESYNC_CANDIDATE = re.compile(rb"[\x06\x07]")  # CHUNK, MESSAGE_INDEX


class _DamagedError(Exception):
    """A record that fails a check; the message says which."""


class _ExactStream(ReadDataStream):
    """The mcap library's record stream, refusing short reads (its own returns them silently)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def _record_name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode 0x{opcode:02x})"


def _parse_record(opcode: int, body: bytes, exact: bool = False):
    """One record's body read by the mcap library's record class; raises :class:`_DamagedError`.

    Fields must not run past the body; bytes left over after them (padding, fields of a newer
    format version) are accepted unless ``exact``.
    """
    stream = _ExactStream(BytesIO(body))
    try:
        if opcode == Opcode.MESSAGE:
            if len(body) < 22:
                raise _DamagedError("a message record shorter than its fixed fields")
            return Message.read(stream, len(body))
        record = _RECORD_CLASSES[opcode].read(stream)
    except (McapError, struct.error, ValueError) as exc:
        raise _DamagedError(f"unreadable {_record_name(opcode)} record ({type(exc).__name__})") from None
    if exact and stream.count != len(body):
        raise _DamagedError(f"a {_record_name(opcode)} record longer than its fields")
    return record


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records, decompressed to at most ``size + 1`` bytes (so a lie is seen)."""
    if compression == "":
        return data
    if compression == "zstd":
        parts, total = [], 0
        try:
            with zstandard.ZstdDecompressor().stream_reader(data) as reader:
                while total <= size:
                    part = reader.read(size + 1 - total)
                    if not part:
                        break
                    parts.append(part)
                    total += len(part)
        except zstandard.ZstdError as exc:
            raise _DamagedError(f"its zstd data do not decompress ({exc})") from None
        return b"".join(parts)
    try:
        import lz4.frame
    except ImportError:
        raise _DamagedError("lz4-compressed, and the lz4 package is not installed") from None
    try:
        declared = lz4.frame.get_frame_info(data).get("content_size", 0)
        if declared and declared != size:
            raise _DamagedError(f"its lz4 frame declares {declared} bytes, its header {size}")
        return lz4.frame.decompress(data)
    except RuntimeError as exc:
        raise _DamagedError(f"its lz4 data do not decompress ({exc})") from None


def _chunk_content(data: bytes) -> list:
    """The schema, channel and message records of a chunk's decompressed data, with their offsets."""
    records, pos, size = [], 0, len(data)
    while pos < size:
        if pos + 9 > size:
            raise _DamagedError("its data end inside a record header")
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        end = pos + 9 + length
        if end > size:
            raise _DamagedError(f"a {_record_name(opcode)} record in it runs past its end")
        if opcode in _CHUNK_RECORDS:
            records.append((pos, _parse_record(opcode, data[pos + 9 : end])))
        pos = end
    return records


@dataclass(frozen=True)
class _ChunkAt:
    """Where a chunk record's fields lie in the file."""

    start: int
    end: int
    message_start_time: int
    message_end_time: int
    compression: str
    uncompressed_size: int
    crc: int
    data_start: int
    data_length: int


def _chunk_at(buf, pos: int, limit: int, exact: bool) -> _ChunkAt | None:
    """The fields of a chunk record at ``pos`` of ``buf`` if they agree with its length and fit."""
    body = pos + 9
    if body + 40 > limit:
        return None
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    first, last, usize, crc, clen = struct.unpack_from("<QQQII", buf, body)
    if length < 40 or clen > 4 or 40 + clen > length or body + length > limit:
        return None
    compression = buf[body + 32 : body + 32 + clen]
    if compression not in _COMPRESSIONS:
        return None
    (dlen,) = struct.unpack_from("<Q", buf, body + 32 + clen)
    used = 40 + clen + dlen
    if used > length or (exact and used != length):
        return None
    return _ChunkAt(pos, body + length, first, last, compression.decode(), usize, crc, body + 40 + clen, dlen)


def _chunk_data(buf, chunk: _ChunkAt) -> bytes:
    """A chunk's records, decompressed and checked against its size and CRC; raises :class:`_DamagedError`."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise _DamagedError(f"it claims {chunk.uncompressed_size} uncompressed bytes")
    data = buf[chunk.data_start : chunk.data_start + chunk.data_length]
    data = _decompress(chunk.compression, data, chunk.uncompressed_size)
    if len(data) != chunk.uncompressed_size:
        raise _DamagedError(
            f"it holds {len(data)} bytes of records, its header says {chunk.uncompressed_size}"
        )
    if chunk.crc and zlib.crc32(data) != chunk.crc:
        raise _DamagedError("its CRC does not match its content")
    return data


@dataclass(frozen=True)
class DamagedRange:
    """Bytes ``[start, end)`` of the source file that recovery could not use, and why."""

    start: int
    end: int
    reason: str

    @property
    def size(self) -> int:
        return self.end - self.start


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover_bag` found, kept and lost."""

    #: The bag read; it is never modified.
    path: Path
    #: Its ``.mcap`` file.
    source: Path
    #: The recovered bag written, or None when the bag was complete and nothing was written.
    output: Path | None
    #: The source had its footer, a summary matching its CRC, no damage and a metadata.yaml.
    was_complete: bool
    #: Chunks kept and chunks skipped (damaged).
    chunks: int
    chunks_skipped: int
    #: Messages kept, in all and per topic.
    messages: int
    counts: dict[str, int]
    #: Messages known lost per topic ("channel N" where the definition was lost too).
    lost: dict[str, int]
    #: Whether ``lost`` counts every lost message (from the summary's statistics, or from the
    #: message index records of every damaged span); otherwise it is a lower bound.
    lost_exact: bool
    #: The byte ranges of the source that were skipped, in file order.
    damaged: tuple[DamagedRange, ...]
    #: Findings that are no byte range (a data section failing its CRC, say).
    notes: tuple[str, ...]
    #: The file ends inside a record (a writer killed mid-write).
    truncated: bool
    last_log_time_ns: int | None

    @property
    def dropped_bytes(self) -> int:
        return sum(r.size for r in self.damaged)

    @property
    def lost_messages(self) -> int:
        return sum(self.lost.values())


def _mcap_file(path: Path) -> Path:
    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        raise FileFormatError(f"bag {path}: expected exactly one .mcap file, found {len(files)}")
    return files[0]


def _topic_from_records(channel: Channel, schema: Schema) -> BagTopic:
    qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
    return BagTopic(
        channel.topic,
        schema.name,
        schema.data.decode(),
        channel.metadata.get("topic_type_hash", ""),
        tuple(qos),
        channel.message_encoding,
    )


class _UnlistedMessages:
    """Chunks whose messages of some channel no message index lists, as a walk over the file meets
    them: where the summary indexes the chunks (``active``), readers find a chunk's messages through
    its message indexes alone, so rosbags' reader skips such messages."""

    def __init__(self) -> None:
        self.active = False
        #: ``(offset, messages before it)`` of each such chunk, and their messages per channel.
        self.chunks: list[tuple[int, int]] = []
        self.counts: Counter[int] = Counter()
        self._open: dict[int, int] = {}
        self._at = (0, 0)

    def chunk(self, offset: int, per_channel: dict[int, int], messages_before: int) -> None:
        """A chunk read whole at ``offset``, holding ``per_channel`` messages; its indexes follow."""
        self.close()
        self._open, self._at = dict(per_channel), (offset, messages_before)

    def listed(self, channel: int) -> None:
        """A message index of the last chunk, for ``channel``."""
        self._open.pop(channel, None)

    def close(self) -> None:
        """The last chunk's message indexes are over (a chunk, a damaged span or the data end)."""
        if self.active and self._open:
            self.chunks.append(self._at)
            self.counts.update(self._open)
        self._open = {}

    def per_topic(self, name: Callable[[int], str]) -> str:
        return ", ".join(f"{n} on {name(c)}" for c, n in sorted(self.counts.items()))


class _Salvage:
    """Copies every intact chunk of a (possibly damaged or truncated) MCAP file into a new one.

    ``out`` may be None where only the footer and summary are read (:func:`check_bag`).
    """

    def __init__(self, buf, out: McapBagFile | None):
        self.buf = buf
        self.size = len(buf)
        self.out = out
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.topics: dict[int, BagTopic | None] = {}
        self.kept: Counter[int] = Counter()
        self.index_lost: Counter[int] = Counter()
        self.orphans: Counter[int] = Counter()
        self.statistics: Statistics | None = None
        self.damaged: list[DamagedRange] = []
        self.chunks = 0
        self.skipped = 0
        self.records = 0
        self.magic = False
        self.complete = False
        self.truncated = False
        self.notes: list[str] = []
        #: Where records of a type this reader does not know were skipped.
        self.unknown: list[int] = []
        self._loss_open = False
        self._loss_indexed = False
        self._unindexed_losses = 0
        self._index_chunk = 0
        self._index_expected: dict[int, list[tuple[int, int]]] | None = None
        self.unlisted = _UnlistedMessages()

    # The file as a whole.

    def run(self) -> None:
        limit = self._read_footer()
        pos = 0
        if self.buf[:8] == MCAP_MAGIC:
            self.magic = True
            pos = 8
        else:
            pos = self._scan_past(-1, limit, None, "no MCAP magic at the start of the file")
        self._walk(pos, limit)
        self._close_loss()
        self.unlisted.close()
        self._note_unlisted()
        if self.unknown and self.statistics is not None and self.lost()[0]:
            self.notes.append(
                f"the summary counts messages no chunk holds, and record(s) of unknown type were skipped "
                f"at byte(s) {', '.join(map(str, self.unknown))} (a chunk whose opcode byte is damaged?)"
            )

    def _read_footer(self) -> int:
        """Read the summary if the footer and its CRC are intact; returns where data end."""
        buf, size = self.buf, self.size
        footer = size - len(MCAP_MAGIC) - _FOOTER_RECORD
        if footer < len(MCAP_MAGIC) or buf[size - len(MCAP_MAGIC) :] != MCAP_MAGIC:
            return size
        if buf[footer] != Opcode.FOOTER or struct.unpack_from("<Q", buf, footer + 1)[0] != 20:
            self.damaged.append(DamagedRange(footer, size, "the footer record is damaged: summary unused"))
            return footer  # walk everything before it
        summary_start, _, crc = struct.unpack_from("<QQI", buf, footer + 9)
        start = summary_start or footer
        if not len(MCAP_MAGIC) <= start <= footer:
            self.damaged.append(
                DamagedRange(footer, size, "the footer's summary offset is damaged: summary unused")
            )
            return size  # walk everything
        if crc and zlib.crc32(buf[start : size - len(MCAP_MAGIC) - 4]) != crc:
            self.damaged.append(
                DamagedRange(start, size, "the summary section fails its CRC: indexes and statistics ignored")
            )
            return start
        try:
            self._read_summary(start, footer)
        except _DamagedError as exc:
            self.damaged.append(DamagedRange(start, size, f"the summary section: {exc}"))
            return start
        self.complete = True
        return start

    def _read_summary(self, pos: int, end: int) -> None:
        schemas, channels, statistics, chunk_indexed = {}, {}, None, False
        while pos < end:
            if pos + 9 > end:
                raise _DamagedError("it ends inside a record header")
            opcode = self.buf[pos]
            (length,) = struct.unpack_from("<Q", self.buf, pos + 1)
            if pos + 9 + length > end or opcode not in _KNOWN_OPCODES:
                raise _DamagedError(f"a bad {_record_name(opcode)} record")
            chunk_indexed = chunk_indexed or opcode == Opcode.CHUNK_INDEX
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS):
                record = _parse_record(opcode, self.buf[pos + 9 : pos + 9 + length])
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                else:
                    statistics = record
            pos += 9 + length
        self.schemas.update(schemas)
        self.channels.update(channels)
        self.statistics = statistics
        self.unlisted.active = chunk_indexed  # summary indexes: readers find messages by message index
        self.records += 1

    def _walk(self, pos: int, limit: int) -> None:
        buf = self.buf
        while pos < limit:
            if pos + len(MCAP_MAGIC) == self.size and buf[pos:] == MCAP_MAGIC:
                break  # the closing magic
            if pos + 9 > limit:
                pos = self._scan_past(pos, limit, None, "a bad record header", "a record header")
                continue
            opcode = buf[pos]
            (length,) = struct.unpack_from("<Q", buf, pos + 1)
            end = pos + 9 + length
            if opcode == Opcode.CHUNK:
                chunk = self._chunk_at(pos, limit, exact=False)
                if chunk is None:
                    self.skipped += 1
                    pos = self._scan_past(pos, limit, end, "a chunk whose header is damaged", "a chunk")
                    continue
                try:
                    content = self._chunk_content(chunk)
                except _DamagedError as exc:
                    self._skip_chunk(chunk, f"chunk skipped: {exc}")
                else:
                    self._keep_chunk(chunk, content)
                pos = chunk.end
            elif opcode in _KNOWN_OPCODES and end <= limit:
                try:
                    # Bytes left after a record's fields are allowed only where a record follows:
                    # a damaged length must not carry the walk into the middle of a chunk.
                    record = _parse_record(opcode, buf[pos + 9 : end], exact=not self._plausible(end, limit))
                except _DamagedError as exc:
                    pos = self._scan_past(pos, limit, end, str(exc))
                    continue
                self._take(record)
                if isinstance(record, DataEnd):
                    self._check_data_crc(pos, record)
                elif (
                    isinstance(record, Footer)
                    and end + len(MCAP_MAGIC) == self.size
                    and buf[end:] != MCAP_MAGIC
                ):
                    self.damaged.append(DamagedRange(end, self.size, "the closing magic is damaged"))
                    break
                pos = end
            elif opcode not in _KNOWN_OPCODES and end <= limit and self._plausible(end, limit):
                self.unknown.append(pos)
                pos = end  # a record type this reader does not know: skipped, as MCAP readers do
            else:
                name = f"a {_record_name(opcode)} record"
                pos = self._scan_past(
                    pos, limit, end, f"{name} that is damaged", name if opcode in _KNOWN_OPCODES else None
                )

    # Chunks.

    def _chunk_at(self, pos: int, limit: int, exact: bool) -> _ChunkAt | None:
        return _chunk_at(self.buf, pos, limit, exact)

    def _chunk_content(self, chunk: _ChunkAt) -> list:
        return _chunk_content(_chunk_data(self.buf, chunk))

    def _keep_chunk(self, chunk: _ChunkAt, content: list) -> None:
        self._close_loss()
        self.chunks += 1
        self.records += 1
        index: dict[int, list[tuple[int, int]]] = {}
        for offset, record in content:
            self._take(record)
            if isinstance(record, Message):
                index.setdefault(record.channel_id, []).append((record.log_time, offset))
        times = [t for entries in index.values() for t, _ in entries]
        if times and (chunk.message_start_time, chunk.message_end_time) != (min(times), max(times)):
            self.notes.append(
                f"the chunk at byte {chunk.start} gives a time range its messages do not have "
                "(an indexed reader could skip it): the recovered copy is correct"
            )
        self._index_chunk, self._index_expected = chunk.start, {c: sorted(e) for c, e in index.items()}
        self.unlisted.chunk(chunk.start, {c: len(e) for c, e in index.items()}, 0)

    def _note_unlisted(self) -> None:
        """One note for every chunk whose messages of some channel no message index lists."""
        chunks = self.unlisted.chunks
        if not chunks:
            return
        self.notes.append(
            f"{len(chunks)} chunk(s), the first at byte {chunks[0][0]}, hold messages no message index "
            f"lists ({self.unlisted.per_topic(self.channel_name)}): an indexed reader, rosbags among "
            "them, skips them; the recovered copy has indexes"
        )

    def _skip_chunk(self, chunk: _ChunkAt, reason: str) -> None:
        self.skipped += 1
        self.damaged.append(DamagedRange(chunk.start, chunk.end, reason))
        self._open_loss()

    # Records.

    def _check_data_crc(self, pos: int, record: DataEnd) -> None:
        if record.data_section_crc and zlib.crc32(self.buf[:pos]) != record.data_section_crc:
            self.notes.append(
                "the data section fails its CRC although every chunk kept passed its own checks "
                "(damage in a header, index or time field, or in the CRC itself): the recovered copy is clean"
            )

    def _take(self, record) -> None:
        self.records += 1
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            topic = self.topic(record.channel_id)
            if topic is None:
                self.orphans[record.channel_id] += 1
            else:
                self.out.write(topic.name, record.log_time, record.data, record.publish_time)
                self.kept[record.channel_id] += 1
        elif isinstance(record, MessageIndex) and self._loss_open:
            self.index_lost[record.channel_id] += len(record.records)
            self._loss_indexed = True
        elif isinstance(record, MessageIndex) and self._index_expected is not None:
            self.unlisted.listed(record.channel_id)
            if sorted(record.records) != self._index_expected.get(record.channel_id):
                self.notes.append(
                    f"a message index of the chunk at byte {self._index_chunk} disagrees with the chunk: "
                    "the recovered copy is correct"
                )
        elif isinstance(record, DataEnd):
            self.unlisted.close()
            self._index_expected = None

    def topic(self, channel_id: int) -> BagTopic | None:
        """The output topic of a channel, registered on first use; None if it cannot be."""
        if channel_id not in self.topics:
            channel = self.channels.get(channel_id)
            schema = None if channel is None else self.schemas.get(channel.schema_id)
            if schema is None:
                return None  # perhaps defined further on (an unchunked file)
            topic = _topic_from_records(channel, schema)
            try:
                self.out.add_topic(topic)
            except ValueError:
                topic = None  # a second channel of the topic with another type
            self.topics[channel_id] = topic
        return self.topics[channel_id]

    def add_known_topics(self) -> None:
        """Register the topics of every defined channel, those without a kept message too."""
        for channel_id in sorted(self.channels):
            self.topic(channel_id)

    # Damage and resynchronisation.

    def _scan_past(
        self, pos: int, limit: int, claimed_end: int | None, reason: str, what: str | None = None
    ) -> int:
        """Record ``[pos, next usable record)`` as damaged; returns where to go on.

        ``what`` names the record at ``pos`` if it may simply be cut short: when nothing
        usable follows and it claims to run past the end of the file, that is the reason.
        """
        start = max(pos, 0)
        nxt = self._resync(pos + 1, limit)
        if what and nxt == self.size and (claimed_end is None or claimed_end > self.size):
            self.truncated = True
            reason = f"the file ends inside {what} (truncated)"
        self.damaged.append(DamagedRange(start, nxt, reason))
        self._open_loss()
        return nxt

    def _resync(self, start: int, limit: int) -> int:
        for match in _RESYNC_CANDIDATE.finditer(self.buf, start, limit):
            pos = match.start()
            if self.buf[pos] == Opcode.CHUNK:
                chunk = self._chunk_at(pos, limit, exact=True)
                if chunk is not None:
                    try:
                        self._chunk_content(chunk)
                    except _DamagedError:
                        continue
                    return pos
            elif self._message_index_at(pos, limit):
                return pos
        return limit

    def _message_index_at(self, pos: int, limit: int) -> bool:
        if pos + 15 > limit:
            return False
        (length,) = struct.unpack_from("<Q", self.buf, pos + 1)
        (records_length,) = struct.unpack_from("<I", self.buf, pos + 11)
        return (
            records_length >= 16
            and records_length % 16 == 0
            and length == 6 + records_length
            and pos + 9 + length <= limit
        )

    def _plausible(self, pos: int, limit: int) -> bool:
        """Whether a record (or the end) starts at ``pos``: used to skip unknown record types."""
        if pos == limit or self.buf[pos : pos + len(MCAP_MAGIC)] == MCAP_MAGIC:
            return True
        if pos + 9 > limit or self.buf[pos] not in _KNOWN_OPCODES:
            return False
        return pos + 9 + struct.unpack_from("<Q", self.buf, pos + 1)[0] <= self.size

    def _open_loss(self) -> None:
        """A damaged span begins: message index records until the next kept chunk count its losses."""
        self._close_loss()
        self.unlisted.close()
        self._index_expected = None
        self._loss_open, self._loss_indexed = True, False

    def _close_loss(self) -> None:
        if self._loss_open and not self._loss_indexed:
            self._unindexed_losses += 1
        self._loss_open = False

    # Results.

    @property
    def intact(self) -> bool:
        return self.magic and self.complete and not (self.damaged or self.orphans or self.notes)

    def channel_name(self, channel_id: int) -> str:
        channel = self.channels.get(channel_id)
        return channel.topic if channel is not None else f"channel {channel_id}"

    def lost(self) -> tuple[dict[str, int], bool]:
        """Lost messages per topic, and whether the count is exact."""
        if self.statistics is not None:
            per_channel = {
                c: n - self.kept[c]
                for c, n in self.statistics.channel_message_counts.items()
                if n > self.kept[c]
            }
            exact = True
        else:
            per_channel = self.index_lost + self.orphans
            exact = self._unindexed_losses == 0
        lost: Counter[str] = Counter()
        for channel_id, n in per_channel.items():
            lost[self.channel_name(channel_id)] += n
        return dict(sorted(lost.items())), exact


def _metadata_counts(path: Path) -> dict[str, int]:
    """The message count per topic the bag's ``metadata.yaml`` says it holds (written when the
    recorder closed it); empty where it is missing or unreadable (a recorder killed mid-run)."""
    try:
        meta = yaml.safe_load((path / METADATA_FILE).read_text(encoding="utf-8"))
        topics = meta["rosbag2_bagfile_information"]["topics_with_message_count"] or []
        return {str(t["topic_metadata"]["name"]): int(t["message_count"]) for t in topics}
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError):
        return {}


def _lost_against(expected: dict[str, int], kept: dict[str, int]) -> dict[str, int]:
    """Messages per topic the metadata counts and the salvage did not keep."""
    return {topic: n - kept.get(topic, 0) for topic, n in sorted(expected.items()) if n > kept.get(topic, 0)}


def _original_custom_data(path: Path) -> dict[str, str]:
    try:
        meta = yaml.safe_load((path / METADATA_FILE).read_text(encoding="utf-8"))
        custom = meta["rosbag2_bagfile_information"].get("custom_data") or {}
        return {str(k): str(v) for k, v in custom.items()}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}


def default_recovery_path(path: str | Path) -> Path:
    """Where :func:`recover_bag` writes unless told: ``<bag>_recovered`` beside the bag."""
    path = Path(path)
    return path.with_name(f"{path.name}_recovered")


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def recover_bag(path: str | Path, output: str | Path | None = None) -> RecoveryReport:
    """Salvage a bag whose ``.mcap`` was cut short or damaged, never touching the original.

    Every chunk that passes its checks is kept, the damaged ones are skipped and reading
    resumes at the next intact chunk. The recovered bag (``output``, by default
    ``<bag>_recovered`` beside the bag) is written whole into a temporary directory and then
    renamed into place. A bag that is complete and intact is left alone and nothing is
    written. Raises :class:`FileFormatError` if the path is not a bag, the output exists or
    lies inside the bag, the file holds no MCAP at all, or no message could be recovered.
    """
    path = Path(path)
    if not path.is_dir():
        raise FileFormatError(f"bag {path}: not a directory")
    source = _mcap_file(path)
    output = default_recovery_path(path) if output is None else Path(output)
    if output.resolve().is_relative_to(path.resolve()):
        raise FileFormatError(f"bag {path}: the recovered bag {output} must lie outside it")
    if output.exists():
        raise FileFormatError(f"{output} already exists; choose another output or remove it")
    size = source.stat().st_size
    if size == 0:
        raise FileFormatError(f"{source}: an empty file, not MCAP")
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=output.parent, prefix=f".{output.name}.", suffix=".tmp"))
    mcap_name = f"{output.name}_0.mcap"
    try:
        with (
            source.open("rb") as handle,
            mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as buf,
            (tmp / mcap_name).open("xb") as out_stream,
        ):
            out = McapBagFile(out_stream)
            salvage = _Salvage(buf, out)
            salvage.run()
            if not salvage.magic and not salvage.records:
                raise FileFormatError(
                    f"{source}: not an MCAP file (no MCAP magic, no MCAP record in {size} bytes)"
                )
            intact = salvage.intact and (path / METADATA_FILE).is_file()
            if not intact and out.stats.message_count == 0:
                first = salvage.damaged[0].reason if salvage.damaged else "no chunk"
                raise FileFormatError(f"{source}: no message could be recovered ({first})")
            lost, exact = salvage.lost()
            if salvage.statistics is None and (expected := _metadata_counts(path)):
                lost, exact = _lost_against(expected, out.stats.counts), True
            if not intact:
                salvage.add_known_topics()
                custom = _original_custom_data(path)
                custom["dosoc_ros.recovered_from"] = f"{path.name}/{source.name}"
                custom["dosoc_ros.recovery"] = (
                    f"{salvage.chunks} chunk(s) kept, {salvage.skipped} skipped, "
                    f"{sum(r.size for r in salvage.damaged)} byte(s) unusable"
                )
                text = _dump(bag_metadata(out.topics.values(), out.stats, mcap_name, custom))
                out.finish(text)
                out_stream.flush()
                os.fsync(out_stream.fileno())
        if intact:
            shutil.rmtree(tmp)
        else:
            atomic_write_text(tmp / METADATA_FILE, text)
            os.chmod(tmp, 0o755)  # mkdtemp makes it private
            os.rename(tmp, output)
            _fsync_dir(output.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return RecoveryReport(
        path=path,
        source=source,
        output=None if intact else output,
        was_complete=intact,
        chunks=salvage.chunks,
        chunks_skipped=salvage.skipped,
        messages=out.stats.message_count,
        counts=dict(out.stats.counts),
        lost=lost,
        lost_exact=exact,
        damaged=tuple(sorted(salvage.damaged, key=lambda r: r.start)),
        notes=tuple(salvage.notes),
        truncated=salvage.truncated,
        last_log_time_ns=out.stats.end_ns,
    )


# --- Checking -------------------------------------------------------------------------------
#
# ``dosoc bag info`` reads metadata.yaml and the MCAP summary, which say nothing about damage
# inside the data section. check_bag reads the whole file once: each record's framing, each
# chunk decompressed and checked against its size and CRC, each message index against the
# chunk before it, the data section CRC where the writer kept one, and the message counts
# against the summary's statistics and metadata.yaml. It parses no message (only the framing
# and fixed fields of each record inside a chunk).


_MESSAGE = int(Opcode.MESSAGE)  # a plain int: compared once per message
_RECORD_LENGTH = struct.Struct("<Q").unpack_from
#: A message record's channel id, sequence and log time.
_MESSAGE_FIELDS = struct.Struct("<HIQ").unpack_from


@dataclass(frozen=True)
class BagFault:
    """One fault :func:`check_bag` found in a bag's ``.mcap``."""

    #: Byte offset in the ``.mcap`` of the record at fault.
    offset: int
    #: Messages read (in intact chunks) before it.
    messages_before: int
    reason: str
    #: Whether ``dosoc bag recover`` writes a mended bag (it leaves one with intact chunks alone).
    recoverable: bool = True


@dataclass(frozen=True)
class BagCheck:
    """What :func:`check_bag` read in a bag's ``.mcap`` and the faults it found, in file order."""

    source: Path
    chunks: int
    messages: int
    faults: tuple[BagFault, ...]

    @property
    def intact(self) -> bool:
        return not self.faults

    @property
    def recoverable(self) -> bool:
        return any(f.recoverable for f in self.faults)


def _message_entries(data: bytes) -> dict[int, list[tuple[int, int]]]:
    """Per channel id, the ``(log time, offset)`` of each message in a chunk's decompressed records
    (what its message index should list), read from the framing and fixed fields only."""
    entries: dict[int, list[tuple[int, int]]] = {}
    pos, size = 0, len(data)
    record_length, message_fields = _RECORD_LENGTH, _MESSAGE_FIELDS  # one loop turn per message
    while pos + 9 <= size:
        (length,) = record_length(data, pos + 1)
        if data[pos] == _MESSAGE:
            if length < 22 or pos + 9 + length > size:
                raise _DamagedError("a message record in it is cut short")
            channel, _, log_time = message_fields(data, pos + 9)
            entries.setdefault(channel, []).append((log_time, pos))
        pos += 9 + length
    if pos != size:
        raise _DamagedError(f"a record in it runs past its end (at byte {pos} of {size})")
    return entries


class _Check:
    """One pass over an MCAP file's records, collecting :class:`BagFault` s."""

    def __init__(self, buf):
        self.buf = buf
        self.size = len(buf)
        self.faults: list[BagFault] = []
        self.chunks = 0
        self.messages = 0
        self.per_channel: Counter[int] = Counter()
        self.statistics: Statistics | None = None
        self._chunk_start = 0
        self._chunk_entries: dict[int, list[tuple[int, int]]] | None = None
        self._channels: dict[int, Channel] = {}
        self.unlisted = _UnlistedMessages()

    def fault(self, offset: int, reason: str, recoverable: bool = True) -> None:
        self.faults.append(BagFault(offset, self.messages, reason, recoverable))

    def run(self) -> None:
        if self.buf[: len(MCAP_MAGIC)] != MCAP_MAGIC:
            self.fault(0, "no MCAP magic at the start of the file")
        summary = _Salvage(self.buf, None)
        limit = summary._read_footer()  # the same footer and summary checks as recovery
        for span in summary.damaged:
            self.fault(span.start, span.reason)
        if not (summary.complete or summary.damaged):
            self.fault(self.size, "the file has no footer (a recording cut short)")
        self.statistics = summary.statistics
        self.unlisted.active, self._channels = summary.unlisted.active, summary.channels
        self._walk(len(MCAP_MAGIC), limit)
        self.unlisted.close()
        self._fault_unlisted()
        if not self.faults:
            self._compare_statistics(limit)
        self.faults.sort(key=lambda f: f.offset)

    def _walk(self, pos: int, limit: int) -> None:
        buf = self.buf
        while pos < limit:
            if pos + len(MCAP_MAGIC) == self.size and buf[pos:] == MCAP_MAGIC:
                return  # the closing magic, where the footer was unusable
            (length,) = struct.unpack_from("<Q", buf, pos + 1) if pos + 9 <= limit else (limit,)
            end = pos + 9 + length
            opcode = buf[pos]
            if end > limit:
                self.fault(
                    pos,
                    f"a {_record_name(opcode)} record runs past the data section (a damaged length); "
                    "the rest of the file was not checked",
                )
                return
            if opcode == Opcode.CHUNK:
                self._check_chunk(pos, end)
            elif opcode == Opcode.MESSAGE_INDEX:
                self._check_index(pos, end)
            elif opcode == Opcode.MESSAGE:
                self._count_loose_message(pos, length)
            elif opcode == Opcode.DATA_END:
                self.unlisted.close()
                self._check_data_crc(pos, end)
            elif opcode not in _KNOWN_OPCODES:
                self.fault(
                    pos,
                    f"a record of {_record_name(opcode)}, which no writer of bags makes (a damaged byte?); "
                    "MCAP readers, `dosoc bag recover` too, skip it",
                    recoverable=False,
                )
            else:
                self._check_record(pos, opcode, end)
            pos = end

    def _count_loose_message(self, pos: int, length: int) -> None:
        """A message outside any chunk (an unchunked file)."""
        if length < 22:
            self.fault(pos, "a message record shorter than its fixed fields")
            return
        self.messages += 1
        self.per_channel[struct.unpack_from("<H", self.buf, pos + 9)[0]] += 1

    def _check_chunk(self, pos: int, end: int) -> None:
        self.unlisted.close()
        self._chunk_start, self._chunk_entries = pos, None
        self.chunks += 1
        chunk = _chunk_at(self.buf, pos, end, exact=False)
        if chunk is None:
            self.fault(pos, f"chunk {self.chunks}: its header fields disagree with its length")
            return
        try:
            entries = _message_entries(_chunk_data(self.buf, chunk))
        except _DamagedError as exc:
            self.fault(pos, f"chunk {self.chunks}: {exc}")
            return
        self._chunk_entries = entries
        self.unlisted.chunk(pos, {c: len(e) for c, e in entries.items()}, self.messages)
        times = [t for listed in entries.values() for t in (min(listed)[0], max(listed)[0])]
        if times and (chunk.message_start_time, chunk.message_end_time) != (min(times), max(times)):
            self.fault(
                pos,
                f"chunk {self.chunks}: its time range is not its messages' (an indexed reader skips them)",
            )
        for channel, listed in entries.items():
            self.messages += len(listed)
            self.per_channel[channel] += len(listed)

    def _check_record(self, pos: int, opcode: int, end: int) -> None:
        """Any other record (header, schema, metadata, ...: few) read by the mcap library's class."""
        try:
            _parse_record(opcode, self.buf[pos + 9 : end])
        except _DamagedError as exc:
            self.fault(pos, str(exc))

    def _check_index(self, pos: int, end: int) -> None:
        """A message index must list exactly the messages of its channel in the chunk before it."""
        if end - pos < 9 + 6:
            self.fault(pos, "a message index record shorter than its fields")
            return
        channel, records_length = struct.unpack_from("<HI", self.buf, pos + 9)
        if records_length % 16 or 6 + records_length > end - pos - 9:
            self.fault(pos, "a message index record whose length disagrees with its entries")
            return
        if self._chunk_entries is None:
            return  # its chunk is damaged (already a fault) or there is none
        self.unlisted.listed(channel)
        listed = sorted(struct.iter_unpack("<QQ", self.buf[pos + 15 : pos + 15 + records_length]))
        held = sorted(self._chunk_entries.get(channel, []))
        if listed != held:
            what = (
                f"lists {len(listed)} messages, the chunk holds {len(held)}"
                if len(listed) != len(held)
                else "gives log times or offsets its chunk's messages do not have"
            )
            self.fault(
                pos,
                f"the message index of channel {channel} after chunk {self.chunks} "
                f"(at byte {self._chunk_start}) {what}",
            )

    def _fault_unlisted(self) -> None:
        """One fault for every chunk whose messages of some channel no message index lists: the
        summary's chunk indexes send readers to message indexes, so rosbags reads none of them."""
        chunks = self.unlisted.chunks
        if not chunks:
            return
        offset, before = chunks[0]
        counts = self.unlisted.per_topic(
            lambda c: self._channels[c].topic if c in self._channels else f"channel {c}"
        )
        self.faults.append(
            BagFault(
                offset,
                before,
                f"{len(chunks)} chunk(s) hold messages no message index lists ({counts}): "
                "an indexed reader, rosbags (and so dosoc) among them, skips them",
                recoverable=True,
            )
        )

    def _check_data_crc(self, pos: int, end: int) -> None:
        if end - pos < 9 + 4:
            self.fault(pos, "a data end record shorter than its fields")
            return
        (crc,) = struct.unpack_from("<I", self.buf, pos + 9)
        with memoryview(self.buf) as view:
            actual = zlib.crc32(view[:pos]) if crc else crc
        if actual != crc:
            self.fault(pos, "the data section fails its CRC (damage outside the chunks' content)")

    def _compare_statistics(self, summary_start: int) -> None:
        stats = self.statistics
        if stats is None:
            return
        counted = {c: n for c, n in self.per_channel.items() if n}
        claimed = {c: n for c, n in stats.channel_message_counts.items() if n}
        if (stats.message_count, stats.chunk_count, claimed) != (self.messages, self.chunks, counted):
            self.fault(
                summary_start,
                f"the summary's statistics count {stats.message_count} messages in {stats.chunk_count} "
                f"chunk(s), the file holds {self.messages} in {self.chunks}",
                recoverable=False,
            )


def check_bag(path: str | Path) -> BagCheck:
    """Read a bag's whole ``.mcap`` and report every fault that can be found without decoding messages.

    Checks each record's framing, each chunk's size and CRC, each message index against its
    chunk, the data section, summary and footer, and the message counts against the summary
    statistics and ``metadata.yaml``. A full pass over the file, since damage inside a chunk shows
    nowhere else: each chunk is decompressed and each record's framing walked in Python (about
    250 000 messages a second, so an hour at 1 kHz takes some 15 s); :func:`bag_info`, which
    reads the metadata and summary only, stays cheap for code that needs counts and topics.
    """
    path = Path(path)
    source = _mcap_file(path)
    with source.open("rb") as handle:
        if os.fstat(handle.fileno()).st_size == 0:
            return BagCheck(source, 0, 0, (BagFault(0, 0, "an empty file", recoverable=False),))
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            check = _Check(buf)
            check.run()
    expected = sum(_metadata_counts(path).values())
    if not check.faults and (path / METADATA_FILE).is_file() and expected != check.messages:
        check.fault(
            0,
            f"{METADATA_FILE} counts {expected} messages, the .mcap holds {check.messages}",
            recoverable=False,
        )
    return BagCheck(source, check.chunks, check.messages, tuple(check.faults))
