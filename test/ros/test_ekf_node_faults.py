"""ekf_node on bad input: dropped and counted samples, gaps, bad files and parameters, state files."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from node_helpers import REPO, Collector, collect_diagnostics, overrides, spin_until
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.screening import (
    CURRENT_OUT_OF_RANGE,
    NON_FINITE,
    TEMPERATURE_OUT_OF_RANGE,
    TIME_NOT_INCREASING,
    VOLTAGE_OUT_OF_RANGE,
)
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import params_dir
from dosoc_ros.ros import ekf_outputs, messages, qos, topics
from dosoc_ros.ros.ekf_node import CELL_COUNT_MISMATCH, EkfNode

pytestmark = pytest.mark.ros
T0_NS = 1_207_149_941_593_000_000


def nasa_msgs(n: int, cycle: int = 0, t0_ns: int = T0_NS) -> list[BatteryState]:
    rec = nasa.load_cell("B0005")[cycle]
    return [
        messages.measurement_to_msg(
            t0_ns + messages.seconds_to_ns(rec.time_s[k]),
            rec.current_a[k],
            rec.voltage_v[k],
            rec.temperature_c[k],
        )
        for k in range(n)
    ]


def with_fields(msg: BatteryState, stamp_ns: int | None = None, **fields) -> BatteryState:
    out = messages.measurement_to_msg(
        messages.stamp_to_ns(msg.header.stamp) if stamp_ns is None else stamp_ns,
        messages.current_from_ros(msg.current),
        msg.voltage,
        msg.temperature,
    )
    for key, value in fields.items():
        setattr(out, key, value)
    return out


class Rig:
    """An EKF node, a publisher of measurements and a collector, on one executor."""

    def __init__(self, ctx, **params):
        self.ekf = EkfNode(context=ctx, parameter_overrides=overrides(diagnostics_period_s=0.05, **params))
        self.source = rclpy.create_node("source", context=ctx)
        self.pub = self.source.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        self.got = Collector(self.source, {topics.EKF_OUTPUT: Float64MultiArray})
        self.diags: list[DiagnosticStatus] = []
        collect_diagnostics(self.source, [self.ekf], self.diags)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.ekf)
        self.executor.add_node(self.source)
        assert spin_until(
            self.executor,
            lambda: (
                self.pub.get_subscription_count() >= 1 and self.ekf.output_pub.get_subscription_count() >= 1
            ),
        )

    def feed(self, msgs: list[BatteryState], expect_outputs: int) -> list[dict]:
        before = self.got.count(topics.EKF_OUTPUT)
        for msg in msgs:
            self.pub.publish(msg)
        assert spin_until(self.executor, lambda: self.got.count(topics.EKF_OUTPUT) >= before + expect_outputs)
        spin_until(self.executor, lambda: False, timeout_s=0.2)
        return [messages.ekf_output_from_msg(m) for m in self.got.messages[topics.EKF_OUTPUT]]

    def close(self) -> None:
        for node in (self.ekf, self.source):
            self.executor.remove_node(node)
            node.destroy_node()


def test_bad_samples_are_dropped_counted_and_warned_without_touching_the_filter(ros_context):
    good = nasa_msgs(30)
    bad = [
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 1, voltage=math.nan),
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 2, current=-math.inf),
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 3, voltage=9.0),
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 4, current=-50.0),
        # 0 K (a BMS's "no sensor") and an absurd value: the Arrhenius law overflowed on both
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 5, temperature=-273.15),
        with_fields(good[10], stamp_ns=messages.stamp_to_ns(good[9].header.stamp) + 6, temperature=1e30),
        good[9],  # duplicate stamp
        good[3],  # out of order
    ]
    rig = Rig(ros_context)
    first = rig.feed(good[:10], 10)
    mid_state = rig.ekf.stream.ekf_state.copy()
    rig.feed(bad, 0)
    after = rig.ekf.stream.ekf_state
    for field in ("soc", "vrc_v", "p00", "p01", "p11"):
        np.testing.assert_array_equal(getattr(after, field), getattr(mid_state, field))
    outputs = rig.feed(good[10:], 20)
    assert len(outputs) == 30  # exactly the good samples
    screen = rig.ekf.stream.screens[0]
    assert screen.rejected == {
        NON_FINITE: 2,
        VOLTAGE_OUT_OF_RANGE: 1,
        CURRENT_OUT_OF_RANGE: 1,
        TEMPERATURE_OUT_OF_RANGE: 2,
        TIME_NOT_INCREASING: 2,
    }
    warned = [s for s in rig.diags if s.level == DiagnosticStatus.WARN and "do_ekf" in s.name]
    assert warned, "no WARN diagnostic after rejected samples"
    values = {kv.key: kv.value for kv in warned[-1].values}
    assert values["rejected"] == "8"
    assert values[f"rejected: {NON_FINITE}"] == "2"
    assert spin_until(rig.executor, lambda: rig.diags[-1].level == DiagnosticStatus.OK)  # clean period: OK
    rig.close()

    # The same good samples alone give the same estimates: the bad ones left no trace.
    ref = Rig(ros_context)
    ref_out = ref.feed(good, 30)
    np.testing.assert_array_equal([o["soc"][0] for o in ref_out], [o["soc"][0] for o in outputs])
    assert first[0]["dt_s"][0] == 0.0
    ref.close()


def test_gaps_are_clipped_and_long_rests_start_a_record_with_causal_soh(ros_context):
    rig = Rig(ros_context, reinit_gap_s=600.0)
    n = len(nasa.load_cell("B0005")[0])  # a whole discharge: its charge is a capacity
    msgs = nasa_msgs(n)
    last_ns = messages.stamp_to_ns(msgs[-1].header.stamp)
    gap = with_fields(msgs[-1], stamp_ns=last_ns + 70 * 10**9)
    second = nasa_msgs(5, cycle=1, t0_ns=last_ns + 3600 * 10**9)
    for start in range(0, n, 100):  # within the stream QoS depth
        rig.feed(msgs[start : start + 100], len(msgs[start : start + 100]))
    out = rig.feed([gap, *second], 6)
    assert out[n]["dt_s"][0] == 60.0  # 70 s clipped to the core's 60 s
    assert rig.ekf.stream.gaps_clipped == 1
    assert [o["record_index"][0] for o in out] == [0] * (n + 1) + [1] * 5
    assert out[n + 1]["dt_s"][0] == 0.0
    dt = np.array([o["dt_s"][0] for o in out[: n + 1]])
    current = np.array([o["current_a"][0] for o in out[: n + 1]])
    causal_soh = np.sum(np.maximum(current, 0.0) * dt) / 3600.0 / 2.0
    assert 0.8 < causal_soh < 1.0
    rest_ns = messages.stamp_to_ns(second[0].header.stamp) - messages.stamp_to_ns(gap.header.stamp)
    rest_s = rest_ns / 1e9  # from the last accepted sample to the new record
    profile = rig.ekf.stream.pipeline.profile  # the one cell of this node has the profile of cell_file
    expected_soh = profile.forecast_soh(causal_soh, rest_s)  # the profile's SOH forecast over the rest
    assert out[n + 1]["soh"][0] == pytest.approx(float(expected_soh), rel=1e-12)
    assert out[0]["soh"][0] == profile.soh_prior  # a first record: nothing measured yet
    assert rig.ekf.stream.soh_refused == 0
    rig.close()


def test_a_record_after_a_partial_one_takes_the_soh_prior_and_says_so(ros_context):
    rig = Rig(ros_context, reinit_gap_s=600.0)
    msgs = nasa_msgs(20)  # 20 samples of a discharge: a few percent of the capacity
    last_ns = messages.stamp_to_ns(msgs[-1].header.stamp)
    second = nasa_msgs(5, cycle=1, t0_ns=last_ns + 3600 * 10**9)
    out = rig.feed([*msgs, *second], 25)
    profile = rig.ekf.stream.pipeline.profile
    rest_s = (messages.stamp_to_ns(second[0].header.stamp) - last_ns) / 1e9
    expected = profile.forecast_soh(np.ones(1), np.array([rest_s]), np.zeros(1, dtype=bool))
    assert out[20]["soh"][0] == pytest.approx(float(expected[0]), rel=1e-12)
    assert rig.ekf.stream.soh_refused == 1
    values = ekf_outputs.diagnostic_values(rig.ekf.stream, rig.ekf.files, rig.ekf.state_note, rig.ekf.sync)
    assert values["soh_refused_records"] == 1  # in the node's /diagnostics status
    rig.close()


def test_state_file_round_trip_continues_where_it_stopped(ros_context, tmp_path):
    msgs = nasa_msgs(40)
    state_file = tmp_path / "ekf_state.yaml"
    whole = Rig(ros_context)
    reference = whole.feed(msgs, 40)
    whole.close()

    first = Rig(ros_context, state_file=str(state_file))
    assert "no state file" in first.ekf.state_note
    first.feed(msgs[:25], 25)
    first.close()  # destroy_node saves the state
    assert state_file.is_file()
    second = Rig(ros_context, state_file=str(state_file))
    assert second.ekf.state_note.startswith("restored")
    resumed = second.feed([msgs[3], *msgs[25:]], 15)  # an old sample is still refused after restart
    assert second.ekf.stream.screens[0].rejected == {TIME_NOT_INCREASING: 1}
    np.testing.assert_array_equal([o["soc"][0] for o in resumed], [o["soc"][0] for o in reference[25:]])
    assert resumed[0]["record_index"][0] == 0 and resumed[0]["dt_s"][0] == reference[25]["dt_s"][0]
    second.close()

    state_file.write_text("filter: [unterminated\n")
    corrupt = EkfNode(context=ros_context, parameter_overrides=overrides(state_file=str(state_file)))
    assert "ignored" in corrupt.state_note and str(state_file) in corrupt.state_note
    assert corrupt.stream.record_index[0] == -1  # fresh start
    corrupt.destroy_node()


@pytest.mark.parametrize(
    ("params", "needle"),
    [
        ({"cell_file": "/nonexistent/cell.yaml"}, "/nonexistent/cell.yaml"),
        ({"qr_file": "CORRUPT"}, "not valid YAML"),
        ({"cell_file": "params/synthetic/cell.yaml"}, "optimised for cell profile"),
    ],
)
def test_missing_corrupt_or_mismatched_filter_files_refuse_to_start(ros_context, tmp_path, params, needle):
    if params.get("qr_file") == "CORRUPT":
        bad = tmp_path / "qr.yaml"
        bad.write_text("theta: [1, 2\n")
        params = {"qr_file": str(bad)}
    with pytest.raises(FileFormatError, match=needle):
        EkfNode(context=ros_context, parameter_overrides=overrides(**params))


def test_bad_parameters_are_rejected_with_a_reason(ros_context):
    with pytest.raises(InvalidParameterValueException, match="reinit_gap_s"):
        EkfNode(context=ros_context, parameter_overrides=overrides(reinit_gap_s=-1.0))
    with pytest.raises(InvalidParameterValueException, match="must be one of"):
        EkfNode(context=ros_context, parameter_overrides=overrides(measurement_qos="fastest"))
    with pytest.raises(ValueError, match=r"temperature_min_c .* must be below temperature_max_c"):
        EkfNode(
            context=ros_context, parameter_overrides=overrides(temperature_min_c=40.0, temperature_max_c=0.0)
        )
    node = EkfNode(context=ros_context)
    result = node.set_parameters([rclpy.parameter.Parameter("reinit_gap_s", value=10.0)])[0]
    assert not result.successful and "read-only" in result.reason
    assert node.set_parameters([rclpy.parameter.Parameter("nis_warn", value=4.0)])[0].successful
    node.destroy_node()


def test_main_exits_non_zero_naming_the_file(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dosoc_ros.ros.ekf_node",
            "--ros-args",
            "-p",
            "cell_file:=/nonexistent/cell.yaml",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        env={**__import__("os").environ, "ROS_DOMAIN_ID": "0"},
    )
    assert proc.returncode == 1
    assert "/nonexistent/cell.yaml" in proc.stderr


def test_unstamped_measurements_are_refused_saying_why(ros_context):
    rig = Rig(ros_context)
    for msg in nasa_msgs(5):
        rig.pub.publish(with_fields(msg, stamp_ns=0))
    assert spin_until(rig.executor, lambda: rig.ekf.counters.received >= 5)
    assert rig.ekf.counters.rejected == {f"malformed message ({messages.UNSTAMPED})": 5}
    assert rig.got.count(topics.EKF_OUTPUT) == 0
    rig.close()


def test_an_unmeasured_temperature_is_assumed_counted_and_said(ros_context):
    """A BMS without a temperature sensor sends NaN (as BatteryState allows): the filter runs at
    ``assumed_temperature_c``, exactly as on the same samples carrying that temperature."""
    plain = nasa_msgs(20)
    unmeasured = [with_fields(m, temperature=math.nan) for m in plain]
    at_assumed = [with_fields(m, temperature=18.0) for m in plain]
    rig = Rig(ros_context, assumed_temperature_c=18.0)
    got = rig.feed(unmeasured, 20)
    assert rig.ekf.counters.rejected == {} and rig.ekf.temperature_assumed == 20
    assert spin_until(
        rig.executor,
        lambda: any(
            kv.key == "temperature_assumed" and kv.value == "20" for s in rig.diags for kv in s.values
        ),
    )
    rig.close()
    ref = Rig(ros_context)
    want = ref.feed(at_assumed, 20)
    np.testing.assert_array_equal([o["soc"][0] for o in got], [o["soc"][0] for o in want])
    assert ref.ekf.temperature_assumed == 0
    ref.close()


def test_temperatures_beyond_the_profiles_fit_are_counted_and_warned(ros_context, tmp_path):
    """A profile fitted at 22 to 40 degC read at 0 degC: /diagnostics counts the samples and warns
    with what the parameters are there (the resistances continued beyond the fit by the law)."""
    cell = CellProfile.load(params_dir() / "nasa" / "cell.yaml").replace(fit_temperature_c=(22.0, 40.0))
    path = cell.save(tmp_path / "cell.yaml")
    plain = nasa_msgs(20)
    rig = Rig(ros_context, cell_file=str(path))
    rig.feed([with_fields(m, temperature=0.0) if k >= 12 else m for k, m in enumerate(plain)], 20)
    assert rig.ekf.temperature_range.total == 8

    def warned(status) -> bool:
        return "beyond the temperatures the cell profile was fitted at (22 to 40 degC)" in status.message

    assert spin_until(rig.executor, lambda: any(warned(s) for s in rig.diags))
    status = next(s for s in rig.diags if warned(s))
    assert (
        status.level == DiagnosticStatus.WARN and "follow the Arrhenius law (B 3000 K) from" in status.message
    )
    assert {kv.key: kv.value for kv in status.values}["temperature_beyond_fit"] == "8"
    rig.close()
    ref = Rig(ros_context, cell_file=str(path))
    ref.feed(plain, 20)
    spin_until(ref.executor, lambda: False, timeout_s=0.2)
    assert ref.ekf.temperature_range.total == 0 and not any(warned(s) for s in ref.diags)
    ref.close()


def test_a_pack_message_with_unmeasured_cells_assumes_only_those():
    msg = messages.pack_measurement_to_msg(
        T0_NS, 1.0, np.array([3.7, 3.8, 3.9]), np.array([20.0, math.nan, 22.0])
    )
    meas = messages.measurement_from_msg(msg, 25.0)
    np.testing.assert_array_equal(meas.temperature_c, [20.0, 25.0, 22.0])
    assert meas.assumed_temperatures == 1
    assert np.isnan(messages.measurement_from_msg(msg).temperature_c[1])  # no assumption: left NaN


def test_a_temperature_dropout_holds_the_last_measured_one(ros_context):
    plain = nasa_msgs(20)
    dropout = [with_fields(m, temperature=math.nan) if 10 <= k < 15 else m for k, m in enumerate(plain)]
    held = [
        with_fields(m, temperature=plain[9].temperature) if 10 <= k < 15 else m for k, m in enumerate(plain)
    ]
    rig = Rig(ros_context)
    got = rig.feed(dropout, 20)
    assert rig.ekf.temperature_assumed == 5 and rig.ekf.counters.rejected == {}
    rig.close()
    ref = Rig(ros_context)
    np.testing.assert_array_equal([o["soc"][0] for o in got], [o["soc"][0] for o in ref.feed(held, 20)])
    ref.close()


def test_a_publisher_whose_qos_cannot_match_is_said_in_diagnostics(ros_context):
    """A best-effort sensor stream against the default reliable subscription never arrives; the
    node's /diagnostics says so, with what to set, instead of 'waiting for measurements'."""
    from rclpy.qos import qos_profile_sensor_data

    rig = Rig(ros_context)
    loose = rclpy.create_node("loose", context=ros_context)
    loose.create_publisher(BatteryState, topics.MEASUREMENT, qos_profile_sensor_data)
    rig.executor.add_node(loose)

    def said(status) -> bool:
        return "offers a QoS incompatible with measurement_qos 'reliable' (reliability" in status.message

    assert spin_until(rig.executor, lambda: any(said(s) for s in rig.diags))
    status = next(s for s in rig.diags if said(s))
    assert status.level == DiagnosticStatus.WARN and "set measurement_qos to match it" in status.message
    rig.executor.remove_node(loose)
    loose.destroy_node()
    rig.close()


def test_a_pack_message_refused_whole_counts_once_not_once_per_cell():
    """A 96-cell message refused whole (another cell count, a stamp running back: every cell for
    one reason) is one message rejected, apart from the cell samples rejected on their own."""
    from dosoc_ros.ros.diagnostics import StreamCounters

    n = 96
    pack = StreamCounters(whole_messages=True)
    pack.reject_message(CELL_COUNT_MISMATCH)
    pack.count_step(np.zeros(n, dtype=bool), [TIME_NOT_INCREASING] * n, np.full(n, np.nan))
    one_bad_cell = np.arange(n) != 5
    reasons = [None if ok else VOLTAGE_OUT_OF_RANGE for ok in one_bad_cell]
    pack.count_step(one_bad_cell, reasons, np.ones(n))
    pack.count_step(np.ones(n, dtype=bool), [None] * n, np.ones(n))
    mixed = [NON_FINITE] * (n - 1) + [VOLTAGE_OUT_OF_RANGE]  # none accepted, not for one reason
    pack.count_step(np.zeros(n, dtype=bool), mixed, np.full(n, np.nan))
    assert pack.messages_rejected == {CELL_COUNT_MISMATCH: 1, TIME_NOT_INCREASING: 1}
    assert pack.rejected == {VOLTAGE_OUT_OF_RANGE: 2, NON_FINITE: n - 1}
    assert (pack.received, pack.accepted) == (3 * n, 2 * n - 1)
    values = pack.period_values(2.0)
    assert (values["messages_rejected"], values["messages_rejected_this_period"]) == (2, 2)
    assert values["messages_rejected_rate_hz"] == 1.0 and values["rate_hz"] == 3 * n / 2.0
    assert values[f"messages rejected: {TIME_NOT_INCREASING}"] == 1 and values["rejected"] == n + 1
    level, message = ekf_outputs.filter_verdict(pack, nis_warn=10.0, state_valid=True)
    assert level == DiagnosticStatus.WARN
    assert message == (
        f"2 message(s) rejected whole (most often so far: {CELL_COUNT_MISMATCH}) and {n + 1} sample(s) "
        f"rejected (most often so far: {NON_FINITE}) this period"
    )
    pack.next_period()
    assert not pack.arrived_in_period and pack.period_values(1.0)["messages_rejected_this_period"] == 0

    cell = StreamCounters()  # one cell: a message is its one sample, refused or not
    cell.reject_message(CELL_COUNT_MISMATCH)
    cell.count_step(np.zeros(1, dtype=bool), [TIME_NOT_INCREASING], np.full(1, np.nan))
    assert cell.rejected == {CELL_COUNT_MISMATCH: 1, TIME_NOT_INCREASING: 1} and not cell.messages_rejected
    assert "messages_rejected" not in cell.period_values(1.0)
    assert ekf_outputs.filter_verdict(cell, 10.0, True)[1] == (
        f"2 sample(s) rejected (most often so far: {CELL_COUNT_MISMATCH}) this period"
    )


def pack_msgs(n: int, n_cells: int) -> list[BatteryState]:
    """NASA B0005 samples as pack messages of ``n_cells`` alike cells."""
    return [
        messages.pack_measurement_to_msg(
            messages.stamp_to_ns(m.header.stamp),
            messages.current_from_ros(m.current),
            np.full(n_cells, m.voltage),
            np.full(n_cells, m.temperature),
        )
        for m in nasa_msgs(n)
    ]


def test_a_pack_node_counts_messages_refused_whole_once_in_diagnostics(ros_context):
    n_cells = 4
    good = pack_msgs(20, n_cells)
    stamp = messages.stamp_to_ns(good[9].header.stamp)
    short = messages.pack_measurement_to_msg(stamp + 1, 1.0, np.full(3, 3.9), np.full(3, 25.0))
    back = good[3]  # its stamp runs back: every cell refuses it
    heavy = messages.pack_measurement_to_msg(stamp + 2, 50.0, np.full(n_cells, 3.9), np.full(n_cells, 25.0))
    one_cell_bad = messages.pack_measurement_to_msg(
        stamp + 3, 1.0, np.array([3.9, 9.0, 3.9, 3.9]), np.full(n_cells, 25.0)
    )
    rig = Rig(ros_context, n_cells=n_cells)
    rig.feed(good[:10], 10)
    rig.feed([short, back, heavy, one_cell_bad], 1)  # only the last is filtered (three cells of it)
    rig.feed(good[10:], 10)
    counters = rig.ekf.counters
    assert counters.messages_rejected == {
        CELL_COUNT_MISMATCH: 1,
        TIME_NOT_INCREASING: 1,
        CURRENT_OUT_OF_RANGE: 1,
    }
    assert counters.rejected == {VOLTAGE_OUT_OF_RANGE: 1}
    assert (counters.received, counters.accepted) == (21 * n_cells, 21 * n_cells - 1)

    def totals(status) -> dict[str, str]:
        return {kv.key: kv.value for kv in status.values}

    assert spin_until(rig.executor, lambda: any(totals(s).get("messages_rejected") == "3" for s in rig.diags))
    status = next(s for s in rig.diags if totals(s).get("messages_rejected") == "3")
    values = totals(status)
    assert values["rejected"] == "1" and values[f"messages rejected: {CELL_COUNT_MISMATCH}"] == "1"
    warned = [s for s in rig.diags if "rejected whole" in s.message]
    assert warned and all(s.level == DiagnosticStatus.WARN for s in warned)
    rig.close()
