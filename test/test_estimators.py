"""The one estimator interface: every registered estimator runs through the one loop, starts
records per cell, and a new estimator is one class plus one registry line."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from dosoc_ros.cell import ecm
from dosoc_ros.cli import main
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, registry
from dosoc_ros.estimation.baselines.mi_elm import MiElm, MiElmEstimator
from dosoc_ros.estimation.coulomb import CoulombCounter
from dosoc_ros.estimation.estimator import EkfOutput, EkfState
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.paths import params_dir

PROFILE = synthetic.estimator_profile()
CONFIG = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")


@pytest.fixture(scope="module")
def batch() -> SequenceBatch:
    return SequenceBatch.from_records(synthetic.make_scenarios(range(4)))


@pytest.mark.parametrize("name", sorted(registry.ESTIMATORS))
def test_every_registered_estimator_runs_through_the_one_loop(name, batch):
    out = estimator.run(registry.make_estimator(name, PROFILE, CONFIG), batch)
    assert out.soc.shape == (batch.n_sequences, batch.n_steps)
    lo, hi = CONFIG.soc_bounds
    assert np.all((out.soc >= lo) & (out.soc <= hi))
    assert np.all(np.isfinite(out.soc_std) & (out.soc_std > 0.0))
    rmse = np.sqrt(np.mean((out.soc - batch.soc_true) ** 2))
    assert rmse < 0.05, f"{name}: RMSE {rmse:.3f} on the synthetic scenarios"


@pytest.mark.parametrize("name", sorted(registry.ESTIMATORS))
def test_starting_some_cells_leaves_the_others_untouched(name, batch):
    est = registry.make_estimator(name, PROFILE, CONFIG)
    est.start(np.array([0.9, 0.8, 0.7, 0.6]), soh=batch.soh)
    for k in range(1, 50):
        est.step(
            batch.current_a[:, k], batch.voltage_v[:, k], batch.temperature_c[:, k], np.ones(4), batch.soh
        )
    before = est.state.copy()
    which = np.array([False, True, False, True])
    est.start(np.full(4, 0.5), known=True, soh=batch.soh, which=which)
    after = est.state
    np.testing.assert_array_equal(after.soc[~which], before.soc[~which])
    np.testing.assert_array_equal(after.p00[~which], before.p00[~which])
    np.testing.assert_allclose(after.soc[which], 0.5)
    np.testing.assert_allclose(after.p00[which], CONFIG.p0_known_soc)


def test_coulomb_counting_is_the_charge_integral_clipped_at_the_end(batch):
    soc0 = np.array([0.95, 0.5, 0.2, 0.05])
    out = estimator.run(CoulombCounter(PROFILE, FilterConfig(soc_bounds=(0.0, 1.0))), batch, soc0)
    q_eff = PROFILE.effective(batch.temperature_c, batch.soh[:, None]).q_eff_ah
    integral = soc0[:, None] - np.cumsum(ecm.charge_fraction(batch.current_a, batch.dt_s, q_eff), axis=1)
    np.testing.assert_allclose(out.soc, np.clip(integral, 0.0, 1.0), rtol=0.0, atol=1e-12)
    assert np.all(np.diff(out.soc_std, axis=1) >= 0.0)  # counting only ever grows the uncertainty


def test_mi_elm_step_by_step_equals_its_batch_prediction(batch):
    model = MiElm.fit(batch, n_hidden=20, seed=1)
    stepped = estimator.run(MiElmEstimator(model), batch).soc
    np.testing.assert_allclose(stepped, model.predict(batch), rtol=0.0, atol=1e-9)


def test_an_unknown_estimator_is_refused_with_the_known_names():
    with pytest.raises(ValueError, match=r"unknown estimator 'kalman'.*do_ekf"):
        Pipeline(PROFILE, CONFIG, estimator="kalman")


class HoldEstimator:
    """A toy estimator that holds its start: what a new baseline has to write."""

    def __init__(self, profile, config):
        self.profile = profile
        self.soc_bounds = config.soc_bounds
        self._state: EkfState | None = None

    @property
    def state(self) -> EkfState:
        return self._state

    @state.setter
    def state(self, value: EkfState) -> None:
        self._state = value

    def initial_soc(self, voltage_v, current_a, temperature_c, soh):
        return np.clip(
            self.profile.soc_at_voltage(voltage_v, current_a, temperature_c, soh), *self.soc_bounds
        )

    def start(self, soc0, known=False, soh=1.0, which=None, rested=True, vrc0_v=0.0):
        soc0 = np.asarray(soc0, dtype=np.float64)
        z = np.zeros(soc0.shape)
        fresh = EkfState(soc0.copy(), z, z + 1e-4, z.copy(), z.copy())
        self._state = fresh if which is None or self._state is None else self._state.merged(fresh, which)

    def step(self, current_a, voltage_v, temperature_c, dt_s, soh, active=None):
        s = self._state
        nan = np.full(s.soc.shape, np.nan)
        return EkfOutput(s.soc, s.soc_std, s.soc_std, s.vrc_v, nan, nan, nan)


def test_a_new_estimator_is_one_class_and_one_registry_line(tmp_path, monkeypatch, batch):
    monkeypatch.setitem(registry.ESTIMATORS, "hold", HoldEstimator)
    rec = synthetic.make_scenarios([0])[0]
    src = tmp_path / "in.csv"
    with open(src, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "current_a", "voltage_v", "temperature_c", "soc0"])
        w.writerows(
            zip(rec.time_s, rec.current_a, rec.voltage_v, rec.temperature_c, [0.42] * len(rec), strict=True)
        )
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    args = ["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", cell, "--estimator", "hold"]
    assert main(args) == 0
    with open(tmp_path / "out.csv") as fh:
        soc = np.array([float(r["soc"]) for r in csv.DictReader(fh)])
    np.testing.assert_allclose(soc, 0.42)


def test_estimate_runs_coulomb_counting_by_name(tmp_path):
    rec = synthetic.make_scenarios([1])[0]
    src = tmp_path / "in.csv"
    with open(src, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "current_a", "voltage_v", "temperature_c", "soh"])
        w.writerows(
            zip(
                rec.time_s, rec.current_a, rec.voltage_v, rec.temperature_c, [rec.soh] * len(rec), strict=True
            )
        )
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    out_csv = tmp_path / "out.csv"
    assert main(["estimate", str(src), "-o", str(out_csv), "--cell", cell, "--estimator", "coulomb"]) == 0
    with open(out_csv) as fh:
        soc = np.array([float(r["soc"]) for r in csv.DictReader(fh)])
    expected = estimator.run(CoulombCounter(PROFILE, FilterConfig()), SequenceBatch.from_records([rec])).soc[
        0
    ]
    np.testing.assert_allclose(soc, expected, rtol=0.0, atol=1e-9)
