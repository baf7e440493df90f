"""The resolution gate: no SOC correction while the voltage cannot resolve the filter's SOC uncertainty.

With ``resolution_gate_v`` the EKF holds the SOC to the charge count while
``|dOCV/dSOC| sqrt(P_SOC)`` is below the gate: a known start then ignores a model that misses
the voltage, a start from the OCV (a wide prior) is corrected as before, and 0 is the paper's
EKF. The field round-trips through the Q/R file and is refused where it does not apply.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.data import flat_ocv, synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import params_dir

GATE_V = 0.002


def gated_config(gate_v: float = GATE_V) -> FilterConfig:
    """The shipped synthetic Q/R (its small, fitted SOC process noise), with a known start's
    variance of 1e-8 and the gate."""
    shipped = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")
    return dataclasses.replace(shipped, p0_known_soc=1e-8, resolution_gate_v=gate_v)


def known_start_soc(record, config: FilterConfig, voltage_offset_v: float = 0.0) -> np.ndarray:
    """SOC of ``record`` from its true first SOC, given as known (the record's ``soc0``)."""
    known = dataclasses.replace(
        record, voltage_v=record.voltage_v + voltage_offset_v, soc0=record.soc_true[0]
    )
    ekf = BatchEkf.from_config(synthetic.estimator_profile(), config)
    return run_ekf(ekf, SequenceBatch.from_records([known])).soc[0]


def test_a_known_start_under_the_gate_ignores_the_voltage(synthetic_split):
    """A model 50 mV off moves nothing while the gate holds; the gate opens once the SOC process
    noise has grown the uncertainty (the synthetic Q/R: after some 45 samples), the paper's EKF
    follows the offset from the first sample."""
    rec = synthetic_split.final_val[0]
    gated, shifted = known_start_soc(rec, gated_config()), known_start_soc(rec, gated_config(), 0.05)
    plain, plain_shifted = (known_start_soc(rec, gated_config(0.0), dv) for dv in (0.0, 0.05))
    held = int(np.argmax(gated != shifted))
    assert held >= 10 and np.array_equal(gated[:held], shifted[:held])
    assert np.max(np.abs(gated - shifted)) > 1e-3  # then the voltage counts
    assert plain[1] != plain_shifted[1]


def test_a_start_from_the_ocv_converges_as_without_the_gate(synthetic_split):
    """A wide prior lies far above the gate: the correction is the paper's EKF's, to the bit."""
    rec = synthetic_split.final_val[1]
    batch = SequenceBatch.from_records([rec])
    runs = {}
    for gate in (0.0, GATE_V):
        ekf = BatchEkf.from_config(synthetic.estimator_profile(), gated_config(gate))
        runs[gate] = run_ekf(ekf, batch, np.array([np.clip(rec.soc_true[0] - 0.1, 0.0, 1.0)])).soc[0]
    error = np.abs(runs[GATE_V] - rec.soc_true)
    assert error[-1] < 0.6 * error[0]
    assert np.max(np.abs(runs[GATE_V] - runs[0.0])) < 1e-3


def test_the_one_cell_float_path_gates_as_the_array_path(synthetic_split):
    rec = synthetic_split.internal_val[0]
    one, two = (BatchEkf.from_config(synthetic.estimator_profile(), gated_config()) for _ in range(2))
    one.reset(np.array([0.7]), known=True)
    two.reset(np.array([0.7, 0.7]), known=True)
    dt = SequenceBatch.from_records([rec]).dt_s[0]
    for k in range(len(rec)):
        args = [np.array([x]) for x in (rec.current_a[k], rec.voltage_v[k], rec.temperature_c[k], dt[k])]
        a = one.step(*args, np.array([rec.soh]))
        b = two.step(*(np.repeat(x, 2) for x in args), np.full(2, rec.soh))
        np.testing.assert_allclose(a.soc, b.soc[:1], rtol=1e-12, atol=1e-15, err_msg=f"soc at {k}")


def test_the_gate_round_trips_and_is_refused_where_it_does_not_apply(tmp_path):
    path = gated_config().save(tmp_path / "qr.yaml")
    assert FilterConfig.load(path).resolution_gate_v == GATE_V
    assert FilterConfig().resolution_gate_v == 0.0  # an old file without the field: the paper's EKF
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("resolution_gate_v: 0.002", "resolution_gate_v: -1.0"))
    with pytest.raises(FileFormatError, match="resolution_gate_v"):
        FilterConfig.load(bad)
    hysteretic = flat_ocv.reference_profile()
    assert hysteretic.has_hysteresis
    with pytest.raises(ValueError, match="resolution_gate_v"):
        BatchEkf.from_config(hysteretic, gated_config())
