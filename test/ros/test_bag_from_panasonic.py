"""``dosoc bag from-panasonic``: a Panasonic drive cycle as the bag the nodes play."""

from __future__ import annotations

import numpy as np
import pytest
from sensor_msgs.msg import BatteryState

from dosoc_ros import bag
from dosoc_ros.cli import main
from dosoc_ros.commands.bag import PANASONIC_GAP_S
from dosoc_ros.data import panasonic

pytestmark = pytest.mark.ros

FILE = "pan18650pf_25C_US06"
ORIGIN_NS = 1_529_539_200 * 10**9  # the default origin, 2018-06-21T00:00:00Z


def messages(path, topic: str) -> tuple[np.ndarray, list]:
    got = list(bag.read_messages(path, topics=[topic]))
    return np.array([m.log_time_ns for m in got]), [bag.deserialize(m) for m in got]


@pytest.mark.parametrize("start", ["full", "mid"])
def test_a_drive_cycle_becomes_measurement_and_reference(tmp_path, start):
    out = tmp_path / "bag"
    assert main(["bag", "from-panasonic", "--files", FILE, "--start", start, "-o", str(out)]) == 0
    record = panasonic.load_file(FILE, start)
    times, meas = messages(out, "/battery/measurement")
    _, truth = messages(out, "/battery/soc_truth")
    assert len(meas) == len(truth) == len(record)
    np.testing.assert_array_equal(times - ORIGIN_NS, np.round((record.time_s - record.time_s[0]) * 1e9))
    np.testing.assert_allclose([m.current for m in meas], -record.current_a, rtol=1e-6)  # ROS sign
    np.testing.assert_allclose([m.voltage for m in meas], record.voltage_v, rtol=1e-6)
    np.testing.assert_allclose([t.percentage for t in truth], record.soc_true, rtol=1e-6)
    assert {t.capacity for t in truth} == {np.float32(panasonic.NOMINAL_CAPACITY_AH)}
    full = [m.power_supply_status == BatteryState.POWER_SUPPLY_STATUS_FULL for m in meas]
    # The drive starts at once after the charge: only the first sample of a full start says FULL.
    assert full == ([True] + [False] * (len(meas) - 1) if start == "full" else [False] * len(meas))
    assert {m.header.frame_id for m in meas} == {record.name}


def test_files_follow_each_other_after_an_hour_and_bad_input_is_refused(tmp_path, capsys):
    files = [FILE, "pan18650pf_0C_US06"]
    out = tmp_path / "two"
    assert main(["bag", "from-panasonic", "--files", *files, "-o", str(out)]) == 0
    first = panasonic.load_file(FILE)
    _, meas = messages(out, "/battery/measurement")
    second = next(m for m in meas if m.header.frame_id == "pan18650pf_0C_US06").header.stamp
    expected_ns = ORIGIN_NS + int((first.time_s[-1] - first.time_s[0] + PANASONIC_GAP_S) * 1e9)
    assert abs(second.sec * 10**9 + second.nanosec - expected_ns) < 1000
    capsys.readouterr()
    assert main(["bag", "from-panasonic", "--files", "pan18650pf_99C_X", "-o", str(tmp_path / "x")]) == 2
    assert "pan18650pf_99C_X" in capsys.readouterr().err
    naive = ["--origin", "2018-06-21T00:00:00"]
    assert main(["bag", "from-panasonic", "--files", FILE, *naive, "-o", str(tmp_path / "y")]) == 2
    assert "needs a UTC offset" in capsys.readouterr().err
    assert main(["bag", "from-panasonic", "--files", FILE, "-o", str(out)]) == 2  # exists
    assert "--overwrite" in capsys.readouterr().err


def test_the_node_current_limit_follows_the_cell_like_dosoc_estimates(ros_context):
    from node_helpers import overrides

    from dosoc_ros.ros.ekf_node import EkfNode

    cell = "params/panasonic_18650pf/cell.yaml"
    node = EkfNode(context=ros_context, parameter_overrides=overrides(cell_file=cell, qr_file=""))
    given = EkfNode(
        context=ros_context, parameter_overrides=overrides(cell_file=cell, qr_file="", current_max_abs_a=5.0)
    )
    try:
        assert node.stream.screens[0].limits.current_max_abs_a == 10.0 * panasonic.NOMINAL_CAPACITY_AH
        assert given.stream.screens[0].limits.current_max_abs_a == 5.0
    finally:
        node.destroy_node()
        given.destroy_node()
