"""ekf_node says when the model does not fit the cell, and follows a faded cell's capacity online."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from node_helpers import spin_until
from test_ekf_node_faults import Rig, nasa_msgs, with_fields

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import flat_ocv, partial_cycles
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.capacity import CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.paths import params_dir
from dosoc_ros.ros import messages
from dosoc_ros.ros.ekf_outputs import diagnostic_values

pytestmark = pytest.mark.ros
T0_NS = 1_700_000_000_000_000_000


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_a_voltage_the_model_cannot_explain_raises_a_misfit_warning(ros_context):
    good = nasa_msgs(120)
    rig = Rig(ros_context)
    rig.feed(good, 120)
    clean = [s for s in rig.diags if "do_ekf" in s.name][-1]
    assert float(_values(clean)["innovation_rms_v"]) < 0.04
    assert "misfit" not in clean.message
    rig.close()

    shifted = [with_fields(m, voltage=m.voltage - 0.15) for m in good]
    rig = Rig(ros_context)
    rig.feed(shifted, 120)
    warned = [s for s in rig.diags if s.level == DiagnosticStatus.WARN and "model misfit" in s.message]
    assert warned, "no misfit WARN for a voltage 150 mV off the model"
    assert float(_values(warned[-1])["innovation_rms_v"]) > 0.04
    # Once the data stop, the RMS of the last samples is no news: the WARN goes with them.
    assert spin_until(rig.executor, lambda: "model misfit" not in rig.diags[-1].message)
    rig.close()


def test_online_capacity_in_the_node_is_the_offline_estimate(ros_context):
    record = partial_cycles.make_records(n_records=1)[0]
    keep = np.arange(0, len(record), 30)  # 30 s samples: a DDS test of seconds
    record = dataclasses.replace(
        record,
        **{
            k: getattr(record, k)[keep]
            for k in ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
        },
    )
    cell, qr = params_dir() / "synthetic" / "cell.yaml", params_dir() / "synthetic" / "qr.yaml"
    profile, config = CellProfile.load(cell), FilterConfig.load(qr)
    batch = SequenceBatch.from_records([record])
    tracker = RestCapacityEstimator(profile, batch.soh)
    offline = estimator.run(make_estimator("do_ekf", profile, config), batch, capacity=tracker)
    assert tracker.readings[0] >= 3
    assert abs(tracker.soh[0] - record.meta["true_soh"]) < 0.05

    msgs = [
        messages.measurement_to_msg(T0_NS + messages.seconds_to_ns(t), i, v, temp)
        for t, i, v, temp in zip(
            record.time_s, record.current_a, record.voltage_v, record.temperature_c, strict=True
        )
    ]
    rig = Rig(ros_context, cell_file=str(cell), qr_file=str(qr), online_capacity=True, reinit_gap_s=3600.0)
    for start in range(0, len(msgs), 25):  # within the stream QoS depth
        chunk = msgs[start : start + 25]
        outputs = rig.feed(chunk, len(chunk))
    # the SOC too, with the OCV curve's error the capacity learned taken out alike (to the float32
    # of BatteryState's voltage); without that error learned the SOC is another
    node_soc = np.array([o["soc"][0] for o in outputs])
    np.testing.assert_allclose(node_soc, offline.soc[0], rtol=0, atol=1e-5)
    exact_curve = RestCapacityEstimator(profile, batch.soh, CapacitySettings(ocv_curve_error_v=0.0))
    other = estimator.run(make_estimator("do_ekf", profile, config), batch, capacity=exact_curve)
    assert np.abs(node_soc - other.soc[0]).max() > 1e-3
    online_soh, online_std = rig.ekf.stream.online_soh
    assert online_soh[0] == pytest.approx(tracker.soh[0], abs=1e-6)  # stamps carry whole ns
    assert rig.ekf.stream.soh[0] == pytest.approx(tracker.soh[0], abs=1e-6)
    assert 0.0 < online_std[0] < 0.05
    assert spin_until(
        rig.executor, lambda: any("online_soh" in _values(s) for s in rig.diags if "do_ekf" in s.name)
    )
    rig.close()


def test_a_profile_with_hysteresis_reports_where_between_the_branches_the_cell_sits():
    cell = flat_ocv.reference_profile()
    record = flat_ocv.drive_records([0], seed=3)[0]
    limits = ScreenLimits.around_ocv(cell.ocv.v_min, cell.ocv.v_max, 1.0, 10.0)
    files = {"cell_file": "lfp.yaml", "qr_file": "", "pack_file": ""}
    reported = []
    for profile in (cell, cell.replace(hysteresis_v=0.0, hysteresis_rate=0.0)):
        stream = EkfStream(Pipeline(profile, FilterConfig()), 1, limits, 600.0)
        for k in range(900):
            i, v, t = (getattr(record, f)[k : k + 1] for f in ("current_a", "voltage_v", "temperature_c"))
            stream.step(T0_NS + k * 1_000_000_000, i, v, t)
        reported.append(diagnostic_values(stream, files, "none", None))
    assert -1.0 <= reported[0]["hysteresis_state"] <= 1.0 and reported[0]["hysteresis_state_std"] > 0.0
    assert "hysteresis_state" not in reported[1]
