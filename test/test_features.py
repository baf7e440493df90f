"""Table A2 features: one code path, identical for whole arrays and one sample at a time."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf, EkfOutput, run_ekf
from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES, FeatureState, compute_features
from dosoc_ros.estimation.noise import NoiseModel


def test_array_equals_one_sample_at_a_time(synthetic_split):
    batch = SequenceBatch.from_records(synthetic_split.final_val[:3])
    ekf_out = run_ekf(BatchEkf(synthetic.estimator_profile(), NoiseModel.paper_default()), batch)
    whole = compute_features(batch, ekf_out)
    assert whole.shape == (3, 900, N_FEATURES) == (3, 900, 14)
    dt = batch.dt_s
    for seq in range(3):
        state = FeatureState.zeros(1)
        for k in range(batch.n_steps):
            step_ekf = EkfOutput(
                *(np.atleast_1d(getattr(ekf_out, f)[seq, k]) for f in EkfOutput.__dataclass_fields__)
            )
            one = state.step(
                batch.voltage_v[seq, k : k + 1],
                batch.current_a[seq, k : k + 1],
                batch.temperature_c[seq, k : k + 1],
                dt[seq, k : k + 1],
                batch.soh[seq : seq + 1],
                step_ekf,
            )
            np.testing.assert_array_equal(one[0], whole[seq, k])


def test_feature_values_on_a_hand_made_record():
    rec = Record(
        name="hand",
        time_s=np.array([0.0, 10.0, 20.0, 30.0, 100.0]),
        current_a=np.array([0.0, 2.0, 2.0, 1.0, 1.0]),
        voltage_v=np.array([4.0, 3.9, 3.88, 3.93, 3.9]),
        temperature_c=np.full(5, 25.0),
        soh=0.9,
    )
    batch = SequenceBatch.from_records([rec])
    fake = EkfOutput(*(np.zeros((1, 5)) for _ in EkfOutput.__dataclass_fields__))
    f = compute_features(batch, fake)[0]
    col = {name: f[:, i] for i, name in enumerate(FEATURE_NAMES)}
    np.testing.assert_allclose(col["soh"], 0.9)
    np.testing.assert_allclose(col["soh_delta"], 0.1)
    np.testing.assert_allclose(col["dv_dt_v_per_s"][:3], [0.0, -0.01, -0.002])
    np.testing.assert_allclose(col["di_dt_a_per_s"][:3], [0.0, 0.2, 0.0])
    # R_dyn: dV/dI where dI/dt is large enough, held otherwise, clipped to +-5 ohm.
    np.testing.assert_allclose(col["r_dyn_ohm"], [0.0, -0.05, -0.05, -0.05, -0.05])
    # The 70 s gap is clipped to 60 s in the integrals.
    np.testing.assert_allclose(col["discharged_ah"], np.cumsum([0, 20, 20, 10, 60]) / 3600.0)
    assert col["time_norm"][0] == 0.0 and 0.0 < col["time_norm"][-1] < 1.0
    assert np.all(np.diff(col["time_norm"]) > 0)


def test_reset_starts_a_new_record():
    state = FeatureState.zeros(2)
    ekf = EkfOutput(*(np.zeros(2) for _ in EkfOutput.__dataclass_fields__))
    for _ in range(3):
        state.step(np.full(2, 3.7), np.full(2, 2.0), np.full(2, 25.0), np.full(2, 10.0), np.ones(2), ekf)
    state.reset(np.array([True, False]))
    assert state.discharged_ah[0] == 0.0 and state.discharged_ah[1] == pytest.approx(60 / 3600)
