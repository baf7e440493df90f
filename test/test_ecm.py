"""The equivalent-circuit equations, written once: the same numbers on floats, numpy and torch."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from dosoc_ros.cell import ecm
from dosoc_ros.data import synthetic
from dosoc_ros.scalars import SCALARS

PROFILE = synthetic.reference_profile()


def test_effective_parameters_follow_temperature_and_aging():
    warm = PROFILE.effective(25.0, 1.0)
    cold = PROFILE.effective(-10.0, 1.0)
    aged = PROFILE.effective(25.0, 0.8)
    assert float(warm.r0_ohm) == pytest.approx(PROFILE.r0_ohm)
    assert float(warm.q_eff_ah) == pytest.approx(PROFILE.capacity_ah)
    assert cold.r0_ohm > warm.r0_ohm and cold.q_eff_ah < warm.q_eff_ah
    assert aged.r0_ohm > warm.r0_ohm and float(aged.q_eff_ah) == pytest.approx(
        0.8 * PROFILE.capacity_ah, rel=0.05
    )


def test_one_step_on_floats_numpy_and_torch_agree():
    params_np = ecm.effective(PROFILE, np.array([5.0]), np.array([0.9]))
    params_f = ecm.effective(PROFILE, 5.0, 0.9, SCALARS)
    a_np = ecm.rc_factor(np.array([2.0]), params_np)
    a_f = ecm.rc_factor(2.0, params_f, SCALARS)
    params_t = ecm.EffectiveParams(
        *(torch.as_tensor(getattr(params_np, f)) for f in ecm.EffectiveParams.__dataclass_fields__)
    )
    a_t = ecm.rc_factor(torch.tensor([2.0], dtype=torch.float64), params_t, torch)
    assert float(a_np[0]) == pytest.approx(a_f, rel=1e-14) == pytest.approx(float(a_t[0]), rel=1e-14)
    assert 0.0 < a_f < 1.0
    assert math.isclose(
        float(ecm.vrc_after(0.0, 3.0, a_f, params_f.r1_ohm)), (1 - a_f) * params_f.r1_ohm * 3.0
    )


def test_counting_and_the_measurement_model_invert_each_other():
    q = 2.0
    soc = ecm.soc_after(0.8, 2.0, 360.0, q)  # 0.2 Ah out of 2 Ah
    assert soc == pytest.approx(0.7)
    assert ecm.charge_fraction(2.0, 360.0, q) == pytest.approx(0.1)
    v = ecm.terminal_voltage(3.9, 0.0, 1.5, 0.02, 10.0, 3e-4, 25.0)
    assert v == pytest.approx(3.9 - 0.03 - 3e-4 * 15.0)
    assert ecm.rested_ocv(v, 1.5, 0.02, 10.0, 3e-4, 25.0) == pytest.approx(3.9)
