"""Innovation statistics raise the measurement noise where the model misses the voltage, never lower it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.coulomb import CoulombCounter
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.training.innovation_noise import GAINS, select_innovation_noise_gain

PROFILE = synthetic.estimator_profile()
RECORDS = synthetic.make_scenarios([4, 5, 6])


def test_a_voltage_the_model_cannot_explain_drags_the_soc_less_with_the_gain():
    # 50 mOhm the profile does not have, from a known start: the voltage pulls the SOC off the count
    misfit = [
        dataclasses.replace(r, voltage_v=r.voltage_v - 0.05 * r.current_a, soc0=float(r.soc_true[0]))
        for r in RECORDS
    ]
    batch = SequenceBatch.from_records(misfit)
    counted = estimator.run(CoulombCounter(PROFILE, FilterConfig()), batch).soc
    drift = []
    for gain in (0.0, 64.0):
        out = run_ekf(BatchEkf.from_config(PROFILE, FilterConfig(innovation_noise_gain=gain)), batch)
        drift.append(np.mean(np.abs(out.soc - counted)))
    assert drift[1] < 0.5 * drift[0]


def test_the_gain_only_ever_raises_the_innovation_variance():
    batch = SequenceBatch.from_records(RECORDS)
    plain = run_ekf(BatchEkf.from_config(PROFILE, FilterConfig()), batch)
    raised = run_ekf(BatchEkf.from_config(PROFILE, FilterConfig(innovation_noise_gain=16.0)), batch)
    # the first step sees no innovation history: the same variance; later ones at least it
    np.testing.assert_array_equal(plain.innovation_var_v2[:, 0], raised.innovation_var_v2[:, 0])
    assert np.all(raised.innovation_var_v2 >= 0.999 * plain.innovation_var_v2.min())


def test_selection_keeps_zero_unless_a_gain_does_better_on_validation():
    gain, scores = select_innovation_noise_gain(PROFILE, FilterConfig(), RECORDS)
    assert set(scores) == set(GAINS)
    assert scores[gain] == min(scores.values())
    assert gain == 0.0 or scores[gain] < scores[0.0]


def test_q_r_files_carry_the_gain_and_refuse_a_negative_one(tmp_path):
    path = FilterConfig(innovation_noise_gain=16.0).save(tmp_path / "qr.yaml")
    assert FilterConfig.load(path).innovation_noise_gain == 16.0
    with pytest.raises(ValueError, match="innovation_noise_gain"):
        FilterConfig(innovation_noise_gain=-1.0)
