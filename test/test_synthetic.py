"""Synthetic Monte Carlo data (Algorithm 1): deterministic, split 96/24/30, truth stored."""

from __future__ import annotations

import numpy as np

from dosoc_ros.data import synthetic


def test_split_sizes_and_disjointness(synthetic_split):
    sp = synthetic_split
    assert (len(sp.train), len(sp.internal_val), len(sp.final_val)) == (96, 24, 30)
    names = [r.name for r in sp.train + sp.internal_val + sp.final_val]
    assert len(set(names)) == 150
    assert all(len(r) == 900 for r in sp.final_val)


def test_deterministic_from_seed(synthetic_split):
    again = synthetic.make_scenarios([int(synthetic_split.final_val[0].meta["index"])])[0]
    first = synthetic_split.final_val[0]
    np.testing.assert_array_equal(again.voltage_v, first.voltage_v)
    other = synthetic.make_scenarios([first.meta["index"]], seed=1)[0]
    assert not np.allclose(other.voltage_v, first.voltage_v)


def test_truth_is_physical(synthetic_split):
    for rec in synthetic_split.final_val:
        assert rec.soc_true.min() > 0.0 and rec.soc_true.max() < 1.0
        assert 0.8 <= rec.soh <= 1.0
        assert rec.voltage_v.min() > 2.5 and rec.voltage_v.max() < 4.4
        assert np.all(np.diff(rec.time_s) == 1.0)


def test_truth_follows_true_current_and_measurement_has_bias():
    rec = synthetic.make_scenarios([3])[0]
    cell = synthetic.reference_profile()
    # Truth: SOC falls by the integral of the true current; the measured current has a bias.
    soc_drop = rec.soc_true[0] - rec.soc_true[-1]
    measured_drop = np.sum(rec.current_a[1:]) / 3600.0 / cell.capacity_ah
    assert abs(soc_drop) > 0.01
    assert abs(soc_drop - measured_drop) > 1e-5
