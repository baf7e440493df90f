"""rosbag2 MCAP bags without ROS: write, read back with rosbags and mcap, salvage killed or damaged files."""

from __future__ import annotations

import os
import random
import shutil

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader
from unindexed_bag import rewrite_indexed

from dosoc_ros import bag
from dosoc_ros.files import FileFormatError

BATTERY = "sensor_msgs/msg/BatteryState"
DIAGNOSTICS = "diagnostic_msgs/msg/DiagnosticArray"
INFINITE = QosTime(9223372036, 854775807)


def qos(reliability: QosReliability, depth: int = 0) -> Qos:
    history = QosHistory.KEEP_LAST if depth else QosHistory.UNKNOWN
    return Qos(
        history, depth, reliability, QosDurability.VOLATILE, INFINITE, INFINITE, QosLiveliness.AUTOMATIC,
        INFINITE, False,
    )  # fmt: skip


def battery(k: int) -> bytes:
    store = bag.typestore()
    stamp = store.types["builtin_interfaces/msg/Time"](sec=1_700_000_000 + k, nanosec=250_000_000)
    msg = store.types[BATTERY](
        header=store.types["std_msgs/msg/Header"](stamp=stamp, frame_id="cell0"),
        voltage=4.0 - 0.001 * k,
        temperature=24.5,
        current=-2.0,
        charge=np.nan,
        capacity=np.nan,
        design_capacity=2.0,
        percentage=np.nan,
        power_supply_status=2,
        power_supply_health=0,
        power_supply_technology=2,
        present=True,
        cell_voltage=np.array([], dtype=np.float32),
        cell_temperature=np.array([], dtype=np.float32),
        location="",
        serial_number="",
    )
    return bag.serialize(msg, BATTERY)


def diagnostics(k: int) -> bytes:
    store = bag.typestore()
    status = store.types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=b"\x00"[0], name="recorder", message=f"ok {k}", hardware_id="", values=[]
    )
    header = store.types["std_msgs/msg/Header"](
        stamp=store.types["builtin_interfaces/msg/Time"](sec=k, nanosec=0), frame_id=""
    )
    return bag.serialize(store.types[DIAGNOSTICS](header=header, status=[status]), DIAGNOSTICS)


def stamp_ns(k: int) -> int:
    return (1_700_000_000 + k) * 10**9 + 250_000_000


@pytest.fixture
def two_topic_bag(tmp_path):
    path = tmp_path / "run"
    with bag.BagWriter(path) as writer:
        writer.add_topic(
            bag.BagTopic.of_type("/battery/measurement", BATTERY, [qos(QosReliability.RELIABLE)])
        )
        writer.add_topic(bag.BagTopic.of_type("/diagnostics", DIAGNOSTICS, [qos(QosReliability.BEST_EFFORT)]))
        for k in range(120):
            writer.write("/battery/measurement", stamp_ns(k), battery(k))
            if k % 10 == 0:
                writer.write("/diagnostics", stamp_ns(k) + 1, diagnostics(k))
    return path


def test_metadata_is_rosbag2_version_9_with_qos(two_topic_bag):
    meta = yaml.safe_load((two_topic_bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["run_0.mcap"] and (two_topic_bag / "run_0.mcap").is_file()
    assert meta["message_count"] == 132
    assert meta["starting_time"]["nanoseconds_since_epoch"] == stamp_ns(0)
    assert meta["duration"]["nanoseconds"] == stamp_ns(119) - stamp_ns(0)
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/battery/measurement"]["message_count"] == 120
    assert topics["/diagnostics"]["message_count"] == 12
    battery_meta = topics["/battery/measurement"]["topic_metadata"]
    assert battery_meta["type"] == BATTERY and battery_meta["serialization_format"] == "cdr"
    assert battery_meta["type_description_hash"] == bag.typestore().hash_rihs01(BATTERY)
    (offered,) = battery_meta["offered_qos_profiles"]
    assert offered["reliability"] == "reliable" and offered["history"] == "unknown"
    assert offered["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert topics["/diagnostics"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"


def test_rosbags_reads_types_counts_qos_and_values(two_topic_bag):
    with Reader(two_topic_bag) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/battery/measurement"].msgtype == BATTERY
        assert conns["/battery/measurement"].msgcount == 120
        assert conns["/diagnostics"].ext.offered_qos_profiles == [qos(QosReliability.BEST_EFFORT)]
        store = bag.typestore()
        voltages = [
            store.deserialize_cdr(raw, c.msgtype).voltage
            for c, _, raw in reader.messages(connections=[conns["/battery/measurement"]])
        ]
    np.testing.assert_allclose(voltages, 4.0 - 0.001 * np.arange(120), rtol=1e-6)


def test_mcap_reader_decodes_the_same_values(two_topic_bag):
    with (two_topic_bag / "run_0.mcap").open("rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == 132
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels["/battery/measurement"].message_encoding == "cdr"
        assert summary.schemas[channels["/battery/measurement"].schema_id].encoding == "ros2msg"
        assert "reliability: reliable" in channels["/battery/measurement"].metadata["offered_qos_profiles"]
        decoded = [
            (m.log_time, d.header.stamp.sec, d.status[0].message)
            for _, _, m, d in reader.iter_decoded_messages(topics=["/diagnostics"])
        ]
        assert {r.name for r in reader.iter_metadata()} == {"rosbag2"}
    assert decoded == [(stamp_ns(k) + 1, k, f"ok {k}") for k in range(0, 120, 10)]


def test_read_messages_and_info(two_topic_bag):
    info = bag.bag_info(two_topic_bag)
    assert info.counts == {"/battery/measurement": 120, "/diagnostics": 12}
    assert {t.name: t.offered_qos for t in info.topics}["/battery/measurement"] == (
        qos(QosReliability.RELIABLE),
    )
    diag = list(bag.read_messages(two_topic_bag, topics=["/diagnostics"]))
    assert [bag.deserialize(m).header.stamp.sec for m in diag] == list(range(0, 120, 10))
    assert list(bag.read_messages(two_topic_bag, topics=["/nothing"])) == []
    times = [m.log_time_ns for m in bag.read_messages(two_topic_bag)]
    assert times == sorted(times) and len(times) == 132


def test_writer_refuses_an_existing_bag(two_topic_bag):
    with pytest.raises(FileExistsError, match="already exists"):
        bag.BagWriter(two_topic_bag)


def test_unknown_type_and_unadded_topic_are_refused(tmp_path):
    with pytest.raises(FileFormatError, match="not a known ROS 2 Jazzy type"):
        bag.BagTopic.of_type("/x", "my_msgs/msg/Nothing")
    with bag.BagWriter(tmp_path / "b") as writer, pytest.raises(ValueError, match="was not added"):
        writer.write("/x", 1, b"")


def test_header_stamps_are_read_from_cdr_in_either_byte_order():
    from rosbags.typesys.stores.ros2_jazzy import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Header as Header

    msg = Header(stamp=Time(sec=1_207_149_941, nanosec=593_000_000), frame_id="cell")
    little = bag.serialize(msg, "std_msgs/msg/Header")
    big = bytes(bag.typestore().serialize_cdr(msg, "std_msgs/msg/Header", little_endian=False))
    assert bag.header_stamp_ns(little) == bag.header_stamp_ns(big) == 1_207_149_941_593_000_000
    assert bag.starts_with_header("sensor_msgs/msg/BatteryState")
    assert not bag.starts_with_header("std_msgs/msg/String")
    assert not bag.starts_with_header("no_such/msg/Type")
    with pytest.raises(FileFormatError, match="too short"):
        bag.header_stamp_ns(little[:8])


# --- Recovery -------------------------------------------------------------------------------

BATCH = 25


def _chunked_bag(
    path, n_batches: int, per_batch: int = BATCH, *, close: bool = False, compress: bool = True
) -> list[int]:
    """A bag with one chunk per batch; returns the file size before each batch's chunk.

    ``close=False`` abandons it like a killed recorder (no summary, no metadata.yaml).
    """
    writer = bag.BagWriter(path, flush_interval_s=3600.0, compress=compress)
    writer.add_topic(bag.BagTopic.of_type("/battery/measurement", BATTERY, [qos(QosReliability.RELIABLE)]))
    mcap_file = path / f"{path.name}_0.mcap"
    writer._stream.flush()
    sizes = [os.path.getsize(mcap_file)]
    for b in range(n_batches):
        for k in range(b * per_batch, (b + 1) * per_batch):
            writer.write("/battery/measurement", stamp_ns(k), battery(k))
        writer._file.flush()
        sizes.append(os.path.getsize(mcap_file))
    if close:
        writer.close()
    else:
        writer._stream.close()
    return sizes


def _flip(path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x5A
    path.write_bytes(bytes(data))


def _chunk_length(mcap_file, chunk_start: int) -> int:
    data = mcap_file.read_bytes()
    assert data[chunk_start] == 0x06  # a chunk record starts there
    return int.from_bytes(data[chunk_start + 1 : chunk_start + 9], "little")


def _snapshot(directory) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def _voltages(path) -> list[float]:
    with Reader(path) as reader:
        return [bag.typestore().deserialize_cdr(raw, c.msgtype).voltage for c, _, raw in reader.messages()]


def _expected_voltages(batches) -> np.ndarray:
    k = np.concatenate([np.arange(b * BATCH, (b + 1) * BATCH) for b in batches])
    return 4.0 - 0.001 * k


def _no_leftovers(directory) -> None:
    assert not any(p.name.endswith(".tmp") for p in directory.iterdir())


@pytest.mark.parametrize("close", [False, True], ids=["killed", "closed"])
def test_a_flipped_byte_in_the_middle_chunk_keeps_the_chunks_before_and_after(tmp_path, close):
    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=8, close=close)
    mcap_file = path / "run_0.mcap"
    offset = sizes[4] + 9 + _chunk_length(mcap_file, sizes[4]) // 2  # inside chunk 4's data
    _flip(mcap_file, offset)
    before = _snapshot(path)
    report = bag.recover_bag(path)
    assert _snapshot(path) == before  # the original, byte for byte, and nothing added
    assert report.output == tmp_path / "run_recovered" and not report.was_complete
    assert (report.chunks, report.chunks_skipped, report.messages) == (7, 1, 7 * BATCH)
    assert report.counts == {"/battery/measurement": 7 * BATCH}
    assert report.lost == {"/battery/measurement": BATCH} and report.lost_exact
    (span,) = report.damaged
    assert span.start == sizes[4] and span.start <= offset < span.end <= sizes[5]
    assert "CRC" in span.reason and not report.truncated
    np.testing.assert_allclose(_voltages(report.output), _expected_voltages([0, 1, 2, 3, 5, 6, 7]), rtol=1e-6)
    info = bag.bag_info(report.output)
    assert info.counts == {"/battery/measurement": 7 * BATCH}
    assert {t.name: t.offered_qos for t in info.topics}["/battery/measurement"] == (
        qos(QosReliability.RELIABLE),
    )
    assert sorted(p.name for p in report.output.iterdir()) == ["metadata.yaml", "run_recovered_0.mcap"]
    _no_leftovers(tmp_path)


def test_a_damaged_chunk_length_is_resynchronised_past(tmp_path):
    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=6)
    mcap_file = path / "run_0.mcap"
    _flip(mcap_file, sizes[2] + 6)  # a high byte of chunk 2's length: it now runs past the end
    before = mcap_file.read_bytes()
    report = bag.recover_bag(path)
    assert mcap_file.read_bytes() == before
    assert report.messages == 5 * BATCH and report.chunks == 5
    (span,) = report.damaged
    assert span.start == sizes[2] and sizes[2] < span.end < sizes[3]  # resumes at its message index
    assert report.lost == {"/battery/measurement": BATCH} and report.lost_exact
    np.testing.assert_allclose(_voltages(report.output), _expected_voltages([0, 1, 3, 4, 5]), rtol=1e-6)


def test_a_damaged_first_chunk_of_a_closed_bag_keeps_later_chunks_through_the_summary(tmp_path):
    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=4, close=True)
    _flip(path / "run_0.mcap", sizes[0] + 9 + _chunk_length(path / "run_0.mcap", sizes[0]) // 2)
    report = bag.recover_bag(path)  # chunk 0 held the schema and channel; the summary repeats them
    assert (report.chunks, report.chunks_skipped, report.messages) == (3, 1, 3 * BATCH)
    assert report.lost == {"/battery/measurement": BATCH} and report.lost_exact
    np.testing.assert_allclose(_voltages(report.output), _expected_voltages([1, 2, 3]), rtol=1e-6)


def test_a_killed_bag_whose_first_chunk_is_lost_says_so(tmp_path, capsys):
    from dosoc_ros.cli import main as dosoc

    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=3)
    _flip(path / "run_0.mcap", sizes[0] + 9 + _chunk_length(path / "run_0.mcap", sizes[0]) // 2)
    assert dosoc(["bag", "recover", str(path)]) == 2  # later chunks' channel was defined in chunk 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no message could be recovered" in err[0] and "CRC" in err[0]
    assert not (tmp_path / "run_recovered").exists()
    _no_leftovers(tmp_path)


def test_damaged_magic_and_header_still_recover_every_chunk(tmp_path):
    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=3)
    _flip(path / "run_0.mcap", 0)
    report = bag.recover_bag(path)
    assert report.messages == 3 * BATCH and report.chunks == 3
    assert [(s.start, s.end) for s in report.damaged] == [(0, sizes[0])]
    assert "magic" in report.damaged[0].reason


@pytest.mark.parametrize("cut_into_batch", [1, 3, 7])
def test_a_truncated_file_recovers_every_complete_chunk(tmp_path, cut_into_batch):
    path = tmp_path / "killed"
    sizes = _chunked_bag(path, n_batches=8)
    mcap_file = path / "killed_0.mcap"
    os.truncate(mcap_file, sizes[cut_into_batch] + 20)  # inside the chunk of batch `cut_into_batch`
    before = _snapshot(path)
    with pytest.raises(FileFormatError, match="dosoc bag recover"):
        bag.bag_info(path)
    report = bag.recover_bag(path)
    assert _snapshot(path) == before
    assert report.truncated and report.messages == BATCH * cut_into_batch
    (span,) = report.damaged
    assert (span.start, span.end) == (sizes[cut_into_batch], sizes[cut_into_batch] + 20)
    assert "truncated" in span.reason
    assert not report.lost_exact  # the cut chunk's message count was never written
    with Reader(report.output) as reader:
        assert reader.message_count == BATCH * cut_into_batch
        assert reader.connections[0].ext.offered_qos_profiles == [qos(QosReliability.RELIABLE)]
    np.testing.assert_allclose(_voltages(report.output), _expected_voltages(range(cut_into_batch)), rtol=1e-6)
    _no_leftovers(tmp_path)


def test_a_bag_killed_before_its_first_chunk_has_nothing_to_recover(tmp_path):
    path = tmp_path / "killed"
    _chunked_bag(path, n_batches=0)
    with pytest.raises(FileFormatError, match="no message could be recovered"):
        bag.recover_bag(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed"]


@pytest.mark.parametrize(
    "content", [b"", random.Random(0).randbytes(50_000), b"\x06" * 4096], ids=["empty", "random", "opcodes"]
)
def test_bytes_that_are_no_mcap_exit_nonzero_with_one_line(tmp_path, capsys, content):
    from dosoc_ros.cli import main as dosoc

    path = tmp_path / "junk"
    path.mkdir()
    (path / "junk_0.mcap").write_bytes(content)
    assert dosoc(["bag", "recover", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not MCAP" in err[0].replace("not an MCAP", "not MCAP"), err
    assert (path / "junk_0.mcap").read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["junk"]


def test_a_complete_bag_is_left_alone_and_one_without_metadata_is_copied(two_topic_bag):
    before = _snapshot(two_topic_bag)
    report = bag.recover_bag(two_topic_bag)
    assert report.was_complete and report.output is None and report.messages == 132
    assert report.damaged == () and report.lost == {}
    assert not bag.default_recovery_path(two_topic_bag).exists()
    (two_topic_bag / "metadata.yaml").unlink()
    before.pop("metadata.yaml")
    report = bag.recover_bag(two_topic_bag)
    assert not report.was_complete and report.damaged == () and report.lost == {}
    assert _snapshot(two_topic_bag) == before  # no metadata.yaml written into the original
    assert bag.bag_info(report.output).counts == {"/battery/measurement": 120, "/diagnostics": 12}
    meta = yaml.safe_load((report.output / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["dosoc_ros.recovered_from"] == "run/run_0.mcap"


def test_recover_rejects_what_is_not_a_bag_and_unsafe_outputs(tmp_path, two_topic_bag):
    with pytest.raises(FileFormatError, match="not a directory"):
        bag.recover_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileFormatError, match="exactly one"):
        bag.recover_bag(tmp_path / "empty")
    (two_topic_bag / "metadata.yaml").unlink()
    with pytest.raises(FileFormatError, match="must lie outside it"):
        bag.recover_bag(two_topic_bag, two_topic_bag / "inside")
    with pytest.raises(FileFormatError, match="must lie outside it"):
        bag.recover_bag(two_topic_bag, two_topic_bag)
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileFormatError, match="already exists"):
        bag.recover_bag(two_topic_bag, tmp_path / "taken")
    report = bag.recover_bag(two_topic_bag, tmp_path / "out" / "fixed")
    assert report.output == tmp_path / "out" / "fixed"
    assert (report.output / "fixed_0.mcap").is_file() and bag.bag_info(report.output).message_count == 132


def test_a_due_flush_puts_the_chunk_on_disk_before_close(tmp_path):
    writer = bag.BagWriter(tmp_path / "live", flush_interval_s=1e-9)
    writer.add_topic(bag.BagTopic.of_type("/battery/measurement", BATTERY))
    writer.write("/battery/measurement", stamp_ns(0), battery(0))
    copy = tmp_path / "copy"
    shutil.copytree(tmp_path / "live", copy)
    assert bag.recover_bag(copy).messages == 1
    writer.close()


def test_cli_info_recover_and_errors(two_topic_bag, tmp_path, capsys):
    from dosoc_ros.cli import main as dosoc

    assert dosoc(["bag", "info", str(two_topic_bag)]) == 0
    out = capsys.readouterr().out
    assert "check:    complete and intact (" in out and "132 messages read" in out
    assert dosoc(["bag", "info", str(two_topic_bag), "--no-check"]) == 0
    assert "check:    skipped (--no-check)" in capsys.readouterr().out
    assert (
        "/battery/measurement  sensor_msgs/msg/BatteryState  120 msgs  [reliable, volatile, unknown]" in out
    )
    assert dosoc(["bag", "recover", str(two_topic_bag)]) == 0
    assert "complete and intact (132 messages); nothing to do" in capsys.readouterr().out
    path = tmp_path / "killed"
    sizes = _chunked_bag(path, n_batches=4, per_batch=10)
    _flip(path / "killed_0.mcap", sizes[1] + 9 + _chunk_length(path / "killed_0.mcap", sizes[1]) // 2)
    os.truncate(path / "killed_0.mcap", sizes[3] + 20)
    assert dosoc(["bag", "info", str(path)]) == 2
    assert "dosoc bag recover" in capsys.readouterr().err
    assert dosoc(["bag", "recover", str(path), "-o", str(tmp_path / "saved")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "recovered 20 messages from 2 intact chunk(s)" in lines[0] and "original is unchanged" in lines[0]
    assert lines[1] == "  kept: /battery/measurement 20"
    assert lines[2].startswith("  lost: at least 10 messages (/battery/measurement 10); 2 damaged chunk(s)")
    assert lines[3].startswith(f"  bytes {sizes[1]}-") and "CRC" in lines[3]
    assert lines[4] == f"  bytes {sizes[3]}-{sizes[3] + 19} (20 bytes): " + lines[4].split(": ", 1)[1]
    assert "truncated" in lines[4]
    assert dosoc(["bag", "recover", str(path), "-o", str(tmp_path / "saved")]) == 2
    assert "already exists" in capsys.readouterr().err


def _fuzz_offsets(sizes: list[int], size: int) -> list[int]:
    """Offsets to damage: record headers densely (magic, header, each chunk's fields, the
    message index after a chunk, summary and footer), and a seeded sample of the rest."""
    dense = (
        set(range(0, sizes[0], 3)) | set(range(size - 64, size, 3)) | set(range(sizes[2] - 60, sizes[2], 4))
    )
    for start in sizes[:-1]:
        dense |= set(range(start, start + 46, 3))
    return sorted(dense | set(random.Random(1).sample(range(size), 24)))


def _mcap_voltages(mcap_file) -> list[float]:
    with mcap_file.open("rb") as handle:
        reader = make_reader(handle)
        return [
            bag.typestore().deserialize_cdr(m.data, BATTERY).voltage for _, _, m in reader.iter_messages()
        ]


@pytest.mark.parametrize("close", [False, True], ids=["killed", "closed"])
def test_any_flipped_byte_loses_at_most_its_chunk_and_never_invents_data(tmp_path, close):
    source = tmp_path / "run"
    sizes = _chunked_bag(source, n_batches=4, close=close)
    pristine = (source / "run_0.mcap").read_bytes()
    metadata = (source / "metadata.yaml").read_bytes() if close else None
    expected = set(_expected_voltages(range(4)).astype(np.float32).tolist())
    for n, offset in enumerate(_fuzz_offsets(sizes, len(pristine))):
        path = tmp_path / f"flip{n}"
        path.mkdir()
        damaged = bytearray(pristine)
        damaged[offset] ^= 0xFF
        (path / "flip_0.mcap").write_bytes(bytes(damaged))
        if metadata is not None:
            (path / "metadata.yaml").write_bytes(metadata)
        try:
            report = bag.recover_bag(path)
        except FileFormatError as exc:  # only a lost first chunk of a killed bag loses every channel
            assert not close and sizes[0] <= offset < sizes[1], (offset, exc)
            continue
        assert (path / "flip_0.mcap").read_bytes() == bytes(damaged)
        assert report.chunks >= 3 and report.chunks_skipped <= 1 and report.messages == BATCH * report.chunks
        assert report.was_complete == (report.output is None)
        if report.output is not None:
            assert report.damaged or report.notes or not close, offset  # a closed bag's damage is named
            recovered = np.float32(_mcap_voltages(report.output / f"flip{n}_recovered_0.mcap")).tolist()
            assert set(recovered) <= expected and len(recovered) == report.messages, offset


def test_a_closed_bag_cut_short_counts_its_losses_from_its_metadata(tmp_path):
    """The MCAP summary at the file's end is gone, but the bag's metadata.yaml (written when the
    recorder closed it) still says how many messages each topic held: the loss is exact."""
    import shutil

    from dosoc_ros.paths import bags_dir

    path = tmp_path / "cut"
    shutil.copytree(bags_dir() / "nasa_B0005", path)
    (mcap_file,) = path.glob("*.mcap")
    os.truncate(mcap_file, mcap_file.stat().st_size * 6 // 10)
    expected = bag.bag_info(bags_dir() / "nasa_B0005").counts
    with pytest.raises(FileFormatError, match="cut short or damaged: `dosoc bag recover` salvages it"):
        bag.bag_info(path)
    report = bag.recover_bag(path)
    assert report.lost_exact and report.lost
    assert {t: report.counts[t] + report.lost[t] for t in expected} == expected


# --- Checking (dosoc bag info) ---------------------------------------------------------------


@pytest.mark.parametrize("compress", [True, False], ids=["zstd", "uncompressed"])
def test_info_says_a_corrupted_chunk_is_damaged_where_and_that_recover_salvages_it(
    tmp_path, capsys, compress
):
    """Not truncated: every record and the summary are in place, so the metadata and summary
    read fine; only reading the chunk itself shows it (its CRC)."""
    from dosoc_ros.cli import main as dosoc

    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=4, close=True, compress=compress)
    mcap_file = path / "run_0.mcap"
    for k in range(3):  # a few bytes inside chunk 3's (compressed or plain) records
        _flip(mcap_file, sizes[2] + 9 + _chunk_length(mcap_file, sizes[2]) // 2 + k)
    assert bag.bag_info(path).counts == {"/battery/measurement": 4 * BATCH}  # what the metadata says
    assert dosoc(["bag", "info", str(path)]) == 2
    captured = capsys.readouterr()
    assert "intact" not in captured.out and "complete" not in captured.out
    assert f"check:    DAMAGED (1 fault(s) in {mcap_file}" in captured.out
    err = captured.err.splitlines()
    assert err[0] == f"dosoc bag: error: {mcap_file} is damaged:"
    assert err[1].startswith(f"  byte {sizes[2]} (after {2 * BATCH} messages): chunk 3: ")
    assert ("CRC" if compress else "CRC does not match") in err[1] or "zstd" in err[1]
    assert err[2].startswith(f"  `dosoc bag recover {path}` salvages it into a new bag")
    report = bag.recover_bag(path)  # what the hint promises
    assert (report.chunks, report.chunks_skipped, report.messages) == (3, 1, 3 * BATCH)
    assert bag.check_bag(report.output).intact


def test_check_finds_a_damaged_message_index_and_wrong_metadata_counts(tmp_path, capsys):
    from dosoc_ros.cli import main as dosoc

    path = tmp_path / "run"
    sizes = _chunked_bag(path, n_batches=3, close=True)
    mcap_file = path / "run_0.mcap"
    index = sizes[0] + 9 + _chunk_length(mcap_file, sizes[0])  # the message index after chunk 1
    assert mcap_file.read_bytes()[index] == 0x07
    _flip(mcap_file, index + 9 + 6 + 16 * 3 + 1)  # the log time of its fourth entry
    (fault,) = bag.check_bag(path).faults
    assert (fault.offset, fault.messages_before, fault.recoverable) == (index, BATCH, True)
    assert "message index" in fault.reason and "log times or offsets" in fault.reason

    other = tmp_path / "other"
    _chunked_bag(other, n_batches=3, close=True)
    meta = other / "metadata.yaml"
    meta.write_text(
        meta.read_text().replace(f"message_count: {3 * BATCH}", f"message_count: {3 * BATCH + 1}")
    )
    (fault,) = bag.check_bag(other).faults
    assert (
        not fault.recoverable
        and f"counts {3 * BATCH + 1} messages, the .mcap holds {3 * BATCH}" in fault.reason
    )
    assert dosoc(["bag", "info", str(other)]) == 2
    assert "`dosoc bag recover` does not mend this" in capsys.readouterr().err
    assert bag.recover_bag(other).was_complete  # as said: recover leaves it alone


def test_check_passes_intact_bags_and_agrees_with_recover_on_any_flipped_byte(tmp_path, two_topic_bag):
    from dosoc_ros.paths import bags_dir

    intact = bag.check_bag(two_topic_bag)
    assert intact.intact and intact.messages == 132 and intact.source == two_topic_bag / "run_0.mcap"
    shipped = bag.check_bag(bags_dir() / "nasa_B0005")
    assert shipped.intact and shipped.messages == bag.bag_info(bags_dir() / "nasa_B0005").message_count
    source = tmp_path / "src"
    sizes = _chunked_bag(source, n_batches=4, close=True)
    pristine, metadata = (source / "src_0.mcap").read_bytes(), (source / "metadata.yaml").read_bytes()
    checked = 0
    for n, offset in enumerate(_fuzz_offsets(sizes, len(pristine))[::3]):  # a third: seconds, not tens
        path = tmp_path / f"flip{n}"
        path.mkdir()
        damaged = bytearray(pristine)
        damaged[offset] ^= 0xFF
        (path / "src_0.mcap").write_bytes(bytes(damaged))
        (path / "metadata.yaml").write_bytes(metadata)
        try:
            bag.bag_info(path)
        except FileFormatError as exc:  # the metadata or summary: info stops there, naming recover
            assert "dosoc bag recover" in str(exc) or "no metadata" in str(exc), offset
            continue
        check = bag.check_bag(path)
        report = bag.recover_bag(path, tmp_path / f"out{n}")
        assert check.intact == report.was_complete, (offset, check.faults, report.damaged, report.notes)
        assert not check.recoverable or report.output is not None, offset
        checked += 1
    assert checked > 20


def test_a_path_that_is_no_bag_directory_is_named_as_such(tmp_path, two_topic_bag):
    with pytest.raises(FileFormatError, match="no such directory"):
        bag.bag_info(tmp_path / "missing")
    with pytest.raises(FileFormatError, match="is a file; a bag is the directory"):
        bag.bag_info(two_topic_bag / "metadata.yaml")


def test_chunks_no_message_index_lists_are_a_fault_recover_mends(tmp_path, two_topic_bag):
    from mcap.writer import IndexType

    rewrite_indexed(two_topic_bag, IndexType.ALL & ~IndexType.MESSAGE)
    with Reader(two_topic_bag) as reader:  # what the check guards against: rosbags reads nothing
        assert sum(1 for _ in reader.messages()) == 0 and reader.message_count == 132
    (fault,) = bag.check_bag(two_topic_bag).faults
    first_chunk = next(two_topic_bag.glob("*.mcap")).read_bytes()[fault.offset]
    assert fault.recoverable and fault.messages_before == 0 and first_chunk == 0x06
    assert "no message index lists (120 on /battery/measurement, 12 on /diagnostics)" in fault.reason
    with pytest.raises(FileFormatError, match="read 0 of the 132 messages its metadata counts"):
        list(bag.read_messages(two_topic_bag))
    report = bag.recover_bag(two_topic_bag, tmp_path / "mended")
    assert not report.was_complete and any("no message index lists" in n for n in report.notes)
    assert bag.check_bag(tmp_path / "mended").intact
    assert len(list(bag.read_messages(tmp_path / "mended"))) == 132


def test_a_bag_without_any_index_is_read_whole_and_intact(two_topic_bag):
    from mcap.writer import IndexType

    rewrite_indexed(two_topic_bag, IndexType.NONE)  # no chunk index: readers walk the chunks
    assert bag.check_bag(two_topic_bag).intact
    assert len(list(bag.read_messages(two_topic_bag))) == 132
