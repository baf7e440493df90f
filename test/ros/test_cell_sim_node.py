"""cell_sim_node: synthetic cell driven by a command topic, NASA cycle selection, parameter checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from node_helpers import Collector, overrides, spin_until
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64

from dosoc_ros.data.simulation import NasaSource
from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.ros.cell_sim_node import CellSimNode

pytestmark = pytest.mark.ros


def test_synthetic_cell_follows_the_current_command(ros_context):
    sim = CellSimNode(
        context=ros_context,
        parameter_overrides=overrides(
            source="synthetic", current_source="command", sample_period_s=1.0, rate_factor=200.0,
            timer_rate_hz=100.0, soc0=0.8, voltage_noise_v=0.0, current_noise_a=0.0, temperature_noise_c=0.0,
            voltage_bias_max_v=0.0, current_bias_max_a=0.0, temperature_bias_max_c=0.0,
            wait_for_subscribers=1,
        ),
    )  # fmt: skip
    probe = rclpy.create_node("probe", context=ros_context)
    command = probe.create_publisher(Float64, topics.CURRENT_COMMAND, qos.command_qos())
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    executor.add_node(sim)
    assert spin_until(executor, lambda: command.get_subscription_count() >= 1)
    command.publish(Float64(data=-4.0))  # ROS sign: 4 A discharge
    assert spin_until(executor, lambda: sim.source.command_a == 4.0)
    got = Collector(probe, {topics.MEASUREMENT: BatteryState, topics.SOC_TRUTH: BatteryState})
    assert spin_until(executor, lambda: got.count(topics.SOC_TRUTH) >= 50, timeout_s=20)
    meas = got.messages[topics.MEASUREMENT]
    truth = got.messages[topics.SOC_TRUTH]
    assert all(m.current == pytest.approx(-4.0) for m in meas)
    assert all(math.isnan(m.percentage) and math.isnan(m.charge) for m in meas)
    assert meas[0].power_supply_status == BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
    soc = np.array([t.percentage for t in truth])
    assert np.all(np.diff(soc) < 0)  # discharging at 4 A: about 1/1800 per second
    np.testing.assert_allclose(np.diff(soc), -4.0 / 3600.0 / 2.0, rtol=0.05)
    stamps = np.array([messages.stamp_to_ns(m.header.stamp) for m in meas])
    assert np.all(np.diff(stamps) == 10**9)  # 1 s sample period in the stamps
    assert [messages.stamp_to_ns(t.header.stamp) for t in truth[: len(meas)]] == list(stamps[: len(truth)])
    for n in (sim, probe):
        executor.remove_node(n)
        n.destroy_node()


def test_playback_waits_for_a_subscriber_on_each_wait_for_topic(ros_context):
    """``wait_for_topics``: nothing is published until every listed topic has a subscriber (as a
    recorder's on battery/state shows that residual_node is up); ``wait_timeout_s`` ends the wait."""
    sim = CellSimNode(
        context=ros_context,
        parameter_overrides=overrides(
            last_cycle=1, rate_factor=1e6, timer_rate_hz=100.0, wait_for_topics=["battery/state"]
        ),
    )
    probe = rclpy.create_node("probe", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    executor.add_node(sim)
    got = Collector(probe, {topics.MEASUREMENT: BatteryState})
    assert spin_until(executor, lambda: sim.measurement_pub.get_subscription_count() >= 1)
    assert not spin_until(executor, lambda: sim.published > 0, timeout_s=1.0)
    assert got.count(topics.MEASUREMENT) == 0
    probe.create_subscription(BatteryState, topics.STATE, lambda _m: None, qos.stream_qos())
    assert spin_until(executor, lambda: sim.finished, timeout_s=20)
    assert spin_until(executor, lambda: got.count(topics.MEASUREMENT) == sim.published)
    timed = CellSimNode(
        context=ros_context,
        parameter_overrides=overrides(
            last_cycle=1, rate_factor=1e6, wait_for_topics=["nobody/listens"], wait_timeout_s=0.5
        ),
    )
    executor.add_node(timed)
    assert spin_until(executor, lambda: timed.finished, timeout_s=20)
    for n in (sim, timed, probe):
        executor.remove_node(n)
        n.destroy_node()


def test_nasa_source_selects_cycles_and_separates_records():
    src = NasaSource("B0006", first_cycle=3, last_cycle=4, record_gap_s=3600.0)
    assert [r.meta["cycle"] for r in src.records] == [3, 4]
    samples = src.samples
    boundary = next(i for i, s in enumerate(samples) if s.record_index == 1)
    stamp_gap_s = (samples[boundary].stamp_offset_ns - samples[boundary - 1].stamp_offset_ns) * 1e-9
    play_gap_s = samples[boundary].play_time_s - samples[boundary - 1].play_time_s
    assert stamp_gap_s == pytest.approx(3600.0)
    assert play_gap_s < 30.0  # playback does not wait for the rest
    with pytest.raises(ValueError, match=r"cycles 1\.\.168"):
        NasaSource("B0005", first_cycle=200, last_cycle=0, record_gap_s=0.0)


def test_bad_sim_parameters_are_refused(ros_context):
    with pytest.raises(InvalidParameterValueException, match="one of"):
        CellSimNode(context=ros_context, parameter_overrides=overrides(source="battery"))
    with pytest.raises(InvalidParameterValueException, match="rate_factor"):
        CellSimNode(context=ros_context, parameter_overrides=overrides(rate_factor=0.0))
    with pytest.raises(ValueError, match="first_cycle=500"):
        CellSimNode(context=ros_context, parameter_overrides=overrides(first_cycle=500))


def test_with_at_end_exit_the_executable_returns_once_its_playback_is_done(ros_domain):
    """``cell_sim_node -p at_end:=exit`` ends (exit 0) after its last sample, as README's
    foreground command expects; the default, ``idle``, keeps the node up for a launch file."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    args = ["-p", "last_cycle:=1", "-p", "rate_factor:=1000000.0", "-p", "wait_for_subscribers:=0"]
    proc = subprocess.run(
        [sys.executable, "-m", "dosoc_ros.ros.cell_sim_node", "--ros-args", *args, "-p", "at_end:=exit"],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "ROS_DOMAIN_ID": str(ros_domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "playback finished" in proc.stderr
