"""Sage-Husa AEKF and MI-ELM on small data: a textbook reference, shapes, determinism, accuracy."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.baselines.mi_elm import MEASUREMENT_FEATURES, MiElm, measurement_features
from dosoc_ros.estimation.baselines.sage_husa import SageHusaEkf, SageHusaSettings
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.features import FEATURE_NAMES, compute_features
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import THETA0, NoiseModel


def reference_sage_husa(profile, rec, theta, b, span, bounds=(0.01, 0.99), p0=(1e-3, 1e-4)):
    """The Sage-Husa AEKF written out with 2x2 matrices, one sample at a time, in its textbook form
    ``Q_k = (1 - d) Q + d (K e e' K' + P_k - F P_(k-1) F')``, ``r_k = (1 - d) r + d (e^2 - H P- H')``."""
    q0 = np.exp(np.asarray(theta[:3], dtype=float))
    Q = np.diag(q0[:2])
    r = q0[2]
    table_soc, table_v = np.asarray(profile.ocv_soc), np.asarray(profile.ocv_v)
    x, P, out = None, np.diag(p0), []
    for k in range(len(rec)):
        i, v, temp = rec.current_a[k], rec.voltage_v[k], rec.temperature_c[k]
        eff = profile.effective(np.array(temp), np.array(rec.soh))
        r0, r1, c1, q_eff = (float(eff.r0_ohm), float(eff.r1_ohm), float(eff.c1_farad), float(eff.q_eff_ah))
        if x is None:
            ocv0 = v + r0 * i - profile.temp_coeff_v_per_c * (temp - profile.t_ref_c)
            x = np.array([np.clip(np.interp(ocv0, table_v, table_soc), *bounds), 0.0])
        dt = 0.0 if k == 0 else min(max(rec.time_s[k] - rec.time_s[k - 1], 0.0), 60.0)
        a = np.exp(-dt / (r1 * c1))
        F = np.diag([1.0, a])
        x = np.array([np.clip(x[0] - dt * i / (3600 * q_eff), *bounds), a * x[1] + (1 - a) * r1 * i])
        P_prev = P
        P = F @ P @ F.T + Q
        seg = min(max(np.searchsorted(table_soc, x[0], side="right") - 1, 0), len(table_soc) - 2)
        slope = (table_v[seg + 1] - table_v[seg]) / (table_soc[seg + 1] - table_soc[seg])
        H = np.array([slope, -1.0])
        v_hat = np.interp(x[0], table_soc, table_v) - x[1] - r0 * i
        e = v - (v_hat + profile.temp_coeff_v_per_c * (temp - profile.t_ref_c))
        hph = H @ P @ H
        S = hph + r
        K = P @ H / S
        x = x + K * e
        x[0] = np.clip(x[0], *bounds)
        A = np.eye(2) - np.outer(K, H)
        P = A @ P @ A.T + r * np.outer(K, K)
        d = (1 - b) / (1 - b ** (k + 1))
        Q_new = (1 - d) * Q + d * (np.outer(K, K) * e * e + P - F @ P_prev @ F.T)
        r_new = (1 - d) * r + d * (e * e - hph)
        Q = np.diag(np.clip(np.diag(Q_new), q0[:2] / span, q0[:2] * span))
        r = float(np.clip(r_new, q0[2] / span, q0[2] * span))
        out.append(x[0])
    return np.array(out)


@pytest.fixture(scope="module")
def small():
    split = synthetic.make_split()
    return {
        "train": split.train[:16],
        "val": split.internal_val[:6],
        "test": split.final_val[:6],
        "profile": synthetic.estimator_profile(),
    }


def test_sage_husa_matches_the_textbook_form(small):
    profile = small["profile"]
    settings = SageHusaSettings(forgetting=0.95, adapt_range=50.0)
    records = small["test"][:3]
    batch = SequenceBatch.from_records(records)
    out = estimator.run(SageHusaEkf(profile, FilterConfig(), settings), batch)
    for row, rec in enumerate(records):
        expected = reference_sage_husa(profile, rec, THETA0, 0.95, 50.0)
        np.testing.assert_allclose(out.soc[row], expected, rtol=0, atol=1e-9)


def test_sage_husa_shapes_padding_and_determinism(small):
    profile = small["profile"]
    long, short = small["test"][0], small["test"][1]
    channels = ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    cut = replace(short, **{k: getattr(short, k)[:500] for k in channels})
    batch = SequenceBatch.from_records([long, cut])
    out = estimator.run(SageHusaEkf(profile, FilterConfig()), batch)
    assert out.soc.shape == (2, 900)
    alone = estimator.run(SageHusaEkf(profile, FilterConfig()), SequenceBatch.from_records([cut]))
    np.testing.assert_array_equal(out.soc[1, :500], alone.soc[0])
    again = estimator.run(SageHusaEkf(profile, FilterConfig()), batch)
    np.testing.assert_array_equal(out.soc, again.soc)


def test_sage_husa_adapts_within_bounds_and_tracks_soc(small):
    profile = small["profile"]
    batch = SequenceBatch.from_records(small["test"])
    config = FilterConfig()
    filt = SageHusaEkf(profile, config, SageHusaSettings(adapt_range=100.0))
    filt.start(estimator.batch_initial_soc(filt, batch), soh=batch.soh)
    dt = batch.dt_s
    for k in range(batch.n_steps):
        filt.step(
            batch.current_a[:, k], batch.voltage_v[:, k], batch.temperature_c[:, k], dt[:, k], batch.soh
        )
    start = config.noise.covariances(batch.soh)
    for adapted, x0 in zip(filt.noise, start, strict=True):
        assert np.all(adapted >= x0 / 100.0 * (1 - 1e-12)) and np.all(adapted <= x0 * 100.0 * (1 + 1e-12))
        assert not np.allclose(adapted, x0)  # the estimator did move the noise
    soc = estimator.run(SageHusaEkf(profile, config), batch).soc
    rmse = metrics.per_sequence(batch, soc).mean()
    ekf_rmse = metrics.per_sequence(
        batch, run_ekf(BatchEkf(profile, NoiseModel(np.array(THETA0))), batch).soc
    ).mean()
    assert rmse < 0.05
    assert rmse < 2.0 * ekf_rmse


def test_sage_husa_refuses_bad_settings_and_unreset_use(small):
    with pytest.raises(ValueError, match="forgetting"):
        SageHusaSettings(forgetting=1.0)
    with pytest.raises(ValueError, match="adapt_range"):
        SageHusaSettings(adapt_range=0.5)
    filt = SageHusaEkf(small["profile"], FilterConfig())
    one = np.ones(1)
    with pytest.raises(RuntimeError, match="start"):
        filt.step(one, 3.7 * one, 25 * one, one, one)


def test_measurement_features_are_the_filter_free_columns(small):
    batch = SequenceBatch.from_records(small["test"][:2])
    ekf_out = run_ekf(BatchEkf(small["profile"], NoiseModel(np.array(THETA0))), batch)
    full = compute_features(batch, ekf_out)
    assert FEATURE_NAMES[:11] == MEASUREMENT_FEATURES
    assert "soc_do" not in MEASUREMENT_FEATURES and "innovation_v" not in MEASUREMENT_FEATURES
    np.testing.assert_array_equal(measurement_features(batch), full[..., :11])


def test_mi_elm_shapes_determinism_and_accuracy(small):
    train = SequenceBatch.from_records(small["train"])
    val = SequenceBatch.from_records(small["val"])
    test = SequenceBatch.from_records(small["test"])
    model = MiElm.fit(train, val, n_hidden=50, seed=7)
    soc = model.predict(test)
    assert soc.shape == (test.n_sequences, test.n_steps)
    assert np.all((soc >= 0.0) & (soc <= 1.0))
    assert model.n_parameters == 50
    np.testing.assert_array_equal(soc, MiElm.fit(train, val, n_hidden=50, seed=7).predict(test))
    assert not np.array_equal(soc, MiElm.fit(train, val, n_hidden=50, seed=8).predict(test))
    rmse = metrics.per_sequence(test, soc).mean()
    spread = np.sqrt(np.mean((test.soc_true - test.soc_true.mean()) ** 2))
    assert rmse < 0.06
    assert rmse < 0.5 * spread  # far better than predicting the mean SOC
    row = model.predict_features(measurement_features(test)[1, 200:201])
    assert row[0] == pytest.approx(soc[1, 200])


def test_mi_elm_refuses_records_without_reference(small):
    no_truth = SequenceBatch.from_records(
        [type(r)(**{**r.__dict__, "soc_true": None}) for r in small["train"][:2]]
    )
    with pytest.raises(ValueError, match="soc_true"):
        MiElm.fit(no_truth)
    with pytest.raises(ValueError, match="n_hidden"):
        MiElm.fit(SequenceBatch.from_records(small["train"][:2]), n_hidden=0)


def test_sage_husa_starts_from_a_known_soc0_like_the_ekf(small):
    profile = small["profile"]
    records = [replace(r, soc0=float(r.soc_true[0])) for r in small["test"][:3]]
    batch = SequenceBatch.from_records(records)
    config = FilterConfig()
    adaptive = estimator.run(SageHusaEkf(profile, config), batch)
    plain = run_ekf(BatchEkf.from_config(profile, config), batch)
    np.testing.assert_allclose(adaptive.soc[:, 0], plain.soc[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(adaptive.soc[:, 0], batch.soc0, atol=2e-3)
    filt = SageHusaEkf(profile, config)
    filt.start(batch.soc0, True, batch.soh)
    np.testing.assert_array_equal(filt.ekf.state.p00, config.p0_known_soc)
