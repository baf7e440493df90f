"""rosbag2 MCAP bags without ROS: write, read back with rosbags and mcap, recover truncated files."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader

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


def _chunked_bag(path, n_batches: int, per_batch: int) -> list[int]:
    """A bag flushed after every batch; returns the file size before each batch's chunk."""
    writer = bag.BagWriter(path, flush_interval_s=3600.0)
    writer.add_topic(bag.BagTopic.of_type("/battery/measurement", BATTERY, [qos(QosReliability.RELIABLE)]))
    mcap_file = path / f"{path.name}_0.mcap"
    writer._stream.flush()
    sizes = [os.path.getsize(mcap_file)]
    for b in range(n_batches):
        for k in range(b * per_batch, (b + 1) * per_batch):
            writer.write("/battery/measurement", stamp_ns(k), battery(k))
        writer._file.flush()
        sizes.append(os.path.getsize(mcap_file))
    writer._stream.close()  # abandoned like a killed process: no summary, no metadata.yaml
    return sizes


@pytest.mark.parametrize("cut_into_batch", [0, 3, 7])
def test_recover_keeps_every_complete_chunk(tmp_path, cut_into_batch):
    path = tmp_path / "killed"
    sizes = _chunked_bag(path, n_batches=8, per_batch=25)
    mcap_file = path / "killed_0.mcap"
    os.truncate(mcap_file, sizes[cut_into_batch] + 20)  # inside the chunk of batch `cut_into_batch`
    with pytest.raises(FileFormatError, match="dosoc bag recover"):
        bag.bag_info(path)
    report = bag.recover_bag(path)
    assert not report.was_complete and "truncated" in report.stop_reason
    assert report.messages == 25 * cut_into_batch
    with Reader(path) as reader:
        assert reader.message_count == 25 * cut_into_batch
        stamps = [bag.typestore().deserialize_cdr(raw, c.msgtype).voltage for c, _, raw in reader.messages()]
        if cut_into_batch:
            assert reader.connections[0].ext.offered_qos_profiles == [qos(QosReliability.RELIABLE)]
    np.testing.assert_allclose(stamps, 4.0 - 0.001 * np.arange(25 * cut_into_batch), rtol=1e-6)
    assert not any(p.name.endswith(".tmp") for p in path.iterdir())


def test_recover_leaves_a_complete_bag_and_restores_its_metadata(two_topic_bag):
    before = (two_topic_bag / "run_0.mcap").read_bytes()
    report = bag.recover_bag(two_topic_bag)
    assert report.was_complete and report.messages == 132 and report.dropped_bytes == 0
    assert (two_topic_bag / "run_0.mcap").read_bytes() == before
    (two_topic_bag / "metadata.yaml").unlink()
    report = bag.recover_bag(two_topic_bag)
    assert not report.was_complete and bag.bag_info(two_topic_bag).counts["/diagnostics"] == 12


def test_recover_rejects_what_is_not_a_bag(tmp_path):
    with pytest.raises(FileFormatError, match="not a directory"):
        bag.recover_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileFormatError, match="exactly one"):
        bag.recover_bag(tmp_path / "empty")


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
    assert (
        "/battery/measurement  sensor_msgs/msg/BatteryState  120 msgs  [reliable, volatile, unknown]" in out
    )
    path = tmp_path / "killed"
    sizes = _chunked_bag(path, n_batches=4, per_batch=10)
    os.truncate(path / "killed_0.mcap", sizes[3] + 20)
    assert dosoc(["bag", "info", str(path)]) == 2
    assert "dosoc bag recover" in capsys.readouterr().err
    assert dosoc(["bag", "recover", str(path)]) == 0
    assert "recovered 30 messages from 3 complete chunk(s)" in capsys.readouterr().out
    assert dosoc(["bag", "recover", str(path)]) == 0
    assert "nothing to recover" in capsys.readouterr().out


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
