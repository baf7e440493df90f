"""The batched EKF against an independent, textbook per-sample implementation."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.noise import THETA0, NoiseModel


def reference_ekf(profile, rec, theta, bounds=(0.01, 0.99), p0=(1e-3, 1e-4)):
    """Appendix B.9 written out with 2x2 matrices, one sample at a time, no batching."""
    d = 1.0 - rec.soh
    q_soc, q_vrc, r = np.exp(np.asarray(theta[:3]) + (np.asarray(theta[3:]) * d if len(theta) == 6 else 0.0))
    table_soc, table_v = np.asarray(profile.ocv_soc), np.asarray(profile.ocv_v)
    x = None
    P = np.diag(p0)
    out = []
    for k in range(len(rec)):
        i, v, temp = rec.current_a[k], rec.voltage_v[k], rec.temperature_c[k]
        eff = profile.effective(np.array(temp), np.array(rec.soh))
        r0, r1, c1, q_eff = (float(eff.r0_ohm), float(eff.r1_ohm), float(eff.c1_farad), float(eff.q_eff_ah))
        if x is None:
            ocv0 = v + r0 * i - profile.temp_coeff_v_per_c * (temp - profile.t_ref_c)
            x = np.array([np.clip(np.interp(ocv0, table_v, table_soc), *bounds), 0.0])
        dt = 0.0 if k == 0 else min(max(rec.time_s[k] - rec.time_s[k - 1], 0.0), 60.0)
        a = np.exp(-dt / (r1 * c1))
        x = np.array([np.clip(x[0] - dt * i / (3600 * q_eff), *bounds), a * x[1] + (1 - a) * r1 * i])
        F = np.diag([1.0, a])
        P = F @ P @ F.T + np.diag([q_soc, q_vrc])
        seg = min(max(np.searchsorted(table_soc, x[0], side="right") - 1, 0), len(table_soc) - 2)
        slope = (table_v[seg + 1] - table_v[seg]) / (table_soc[seg + 1] - table_soc[seg])
        H = np.array([[slope, -1.0]])
        v_hat = np.interp(x[0], table_soc, table_v) - x[1] - r0 * i
        v_hat += profile.temp_coeff_v_per_c * (temp - profile.t_ref_c)
        S = (H @ P @ H.T)[0, 0] + r
        K = (P @ H.T)[:, 0] / S
        x = x + K * (v - v_hat)
        x[0] = np.clip(x[0], *bounds)
        A = np.eye(2) - np.outer(K, H[0])
        P = A @ P @ A.T + r * np.outer(K, K)
        out.append(x[0])
    return np.array(out)


def test_batched_ekf_matches_reference_on_validation_scenarios(synthetic_split):
    profile = synthetic.estimator_profile()
    records = synthetic_split.final_val
    batch = SequenceBatch.from_records(records)
    out = run_ekf(BatchEkf(profile, NoiseModel(np.array(THETA0))), batch)
    batched = metrics.per_sequence(batch, out.soc)
    assert batched.shape == (30,)
    reference = np.array([metrics.rmse(reference_ekf(profile, rec, THETA0), rec.soc_true) for rec in records])
    assert abs(batched.mean() - reference.mean()) < 1e-9
    np.testing.assert_allclose(batched, reference, rtol=0, atol=1e-9)


def test_adaptive_theta_matches_reference(synthetic_split):
    profile = synthetic.estimator_profile()
    rec = synthetic_split.final_val[0]
    theta = np.array([-12.0, -15.0, -7.0, 2.0, -1.0, 0.5])
    out = run_ekf(BatchEkf(profile, NoiseModel(theta)), SequenceBatch.from_records([rec]))
    np.testing.assert_allclose(out.soc[0], reference_ekf(profile, rec, theta), atol=1e-12)


def test_padding_does_not_change_results(synthetic_split):
    profile = synthetic.estimator_profile()
    long, short = synthetic_split.final_val[:2]
    cut = type(short)(
        name="short",
        time_s=short.time_s[:300],
        current_a=short.current_a[:300],
        voltage_v=short.voltage_v[:300],
        temperature_c=short.temperature_c[:300],
        soh=short.soh,
        soc_true=short.soc_true[:300],
    )
    ekf = BatchEkf(profile, NoiseModel.paper_default())
    together = run_ekf(ekf, SequenceBatch.from_records([long, cut]))
    alone = run_ekf(ekf, SequenceBatch.from_records([cut]))  # one cell: the Python-float kernel
    np.testing.assert_allclose(together.soc[1, :300], alone.soc[0], rtol=0.0, atol=1e-12)
    assert np.all(together.soc[1, 300:] == together.soc[1, 299])


def test_step_by_step_equals_run(synthetic_split):
    profile = synthetic.estimator_profile()
    batch = SequenceBatch.from_records(synthetic_split.final_val[:4])
    ekf = BatchEkf(profile, NoiseModel.paper_default())
    whole = run_ekf(ekf, batch)
    ekf.reset(
        whole.soc[:, 0] * 0
        + ekf.initial_soc(batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh)
    )
    dt = batch.dt_s
    for k in range(batch.n_steps):
        step = ekf.step(
            batch.current_a[:, k], batch.voltage_v[:, k], batch.temperature_c[:, k], dt[:, k], batch.soh
        )
        np.testing.assert_allclose(step.soc, whole.soc[:, k], rtol=0, atol=1e-15)
    assert ekf.state.is_valid().all()


def test_covariance_stays_symmetric_positive(synthetic_split):
    profile = synthetic.estimator_profile()
    ekf = BatchEkf(profile, NoiseModel(np.array([-20.0, -20.0, -12.0])))
    run_ekf(ekf, SequenceBatch.from_records(synthetic_split.train[:10]))
    assert ekf.state.is_valid().all()
    assert np.all(ekf.state.soc_std > 0)


def test_inactive_samples_leave_state_untouched(synthetic_split):
    profile = synthetic.estimator_profile()
    ekf = BatchEkf(profile, NoiseModel.paper_default())
    ekf.reset(np.array([0.5, 0.5]))
    before = ekf.state.copy()
    ekf.step(
        np.array([2.0, 2.0]),
        np.array([3.6, 3.6]),
        np.array([25.0, 25.0]),
        np.array([1.0, 1.0]),
        np.array([1.0, 1.0]),
        active=np.array([False, True]),
    )
    assert ekf.state.soc[0] == before.soc[0] and ekf.state.p00[0] == before.p00[0]
    assert ekf.state.soc[1] != before.soc[1]


def test_bad_settings_are_refused():
    profile = synthetic.estimator_profile()
    with pytest.raises(ValueError, match="soc_bounds"):
        BatchEkf(profile, NoiseModel.paper_default(), soc_bounds=(0.5, 0.2))
    with pytest.raises(ValueError, match="theta"):
        NoiseModel(np.array([1.0, 2.0]))
    with pytest.raises(RuntimeError, match="reset"):
        BatchEkf(profile, NoiseModel.paper_default()).step(1.0, 3.7, 25.0, 1.0, 1.0)


@pytest.mark.parametrize("adaptive", [False, True])
def test_one_cell_on_floats_equals_the_array_path(synthetic_split, adaptive):
    """A one-cell step runs the kernel on Python floats; a two-cell step on arrays: same numbers."""
    rec = synthetic_split.internal_val[0]
    theta = np.array([*THETA0, 1.0, -2.0, 0.5]) if adaptive else np.array(THETA0)
    one, two = (BatchEkf(synthetic.estimator_profile(), NoiseModel(theta)) for _ in range(2))
    one.reset(np.array([0.7]))
    two.reset(np.array([0.7, 0.7]))
    dt = SequenceBatch.from_records([rec]).dt_s[0]
    active = np.ones(len(rec), dtype=bool)
    active[50:60] = False  # rejected samples leave both alike untouched
    for k in range(len(rec)):
        volt = rec.voltage_v[k] if active[k] else np.nan  # and may be NaN there
        args = [np.array([x]) for x in (rec.current_a[k], volt, rec.temperature_c[k], dt[k])]
        a = one.step(*args, np.array([rec.soh]), np.array([active[k]]))
        b = two.step(*(np.repeat(x, 2) for x in args), np.full(2, rec.soh), np.repeat(active[k], 2))
        for field in ("soc", "soc_std", "vrc_v", "voltage_pred_v", "innovation_v", "innovation_var_v2"):
            got, want = getattr(a, field), getattr(b, field)[:1]
            assert got.shape == (1,) and got.dtype == np.float64
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15, err_msg=f"{field} at {k}")
    for field in ("soc", "vrc_v", "p00", "p01", "p11"):
        np.testing.assert_allclose(getattr(one.state, field), getattr(two.state, field)[:1], rtol=1e-12)
