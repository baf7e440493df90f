"""The OCV curve's error learned at rest, taken back out by the filter (estimation/ocv_correction.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.capacity import OCV_ERROR_KNOTS, CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.ocv_correction import OcvCorrection, knot_weights
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.paths import params_dir

PROFILE = CellProfile.load(params_dir() / "synthetic" / "cell.yaml")
CONFIG = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")


def correction_for(profile: CellProfile, offset_v, n_cells: int) -> OcvCorrection:
    """The correction of a cell whose OCV is ``profile``'s plus ``offset_v(soc)``."""
    t_ref = np.full(OCV_ERROR_KNOTS.shape, profile.t_ref_c)
    _, slope = profile.ocv_surface.value_and_slope(OCV_ERROR_KNOTS, t_ref)
    offset = np.array([offset_v(s) for s in OCV_ERROR_KNOTS])
    return OcvCorrection(np.tile(offset / slope, (n_cells, 1)), np.tile(offset, (n_cells, 1)))


def test_the_float_and_array_paths_interpolate_alike():
    correction = OcvCorrection(np.zeros((1, 11)), np.linspace(-0.01, 0.02, 11)[None, :] ** 2)
    for soc in (0.0, 0.05, 0.33, 0.999, 1.0, 1.2, -0.1):
        assert correction.offset_at(soc) == pytest.approx(float(correction.offset_at(np.array([soc]))[0]))
    np.testing.assert_allclose(knot_weights(np.array([0.25, 1.0]), 11).sum(axis=-1), 1.0)


def test_a_rested_reading_is_taken_back_to_the_true_soc():
    error = np.full((2, 11), 0.02)  # every reading 2 % high
    correction = OcvCorrection(error, np.zeros((2, 11)))
    np.testing.assert_allclose(correction.true_soc(np.array([0.52, 0.92])), [0.50, 0.90])


def test_no_correction_learned_changes_nothing(tmp_path):
    records = synthetic.make_scenarios([0, 1])
    batch = SequenceBatch.from_records(records)
    plain = estimator.run(make_estimator("do_ekf", PROFILE, CONFIG), batch)
    ekf = make_estimator("do_ekf", PROFILE, CONFIG)
    ekf.ocv_correction = RestCapacityEstimator(PROFILE, batch.soh).ocv_correction()  # zeros
    np.testing.assert_array_equal(estimator.run(ekf, batch).soc, plain.soc)


def test_the_filter_with_the_curve_error_taken_out_follows_a_cell_whose_ocv_is_off():
    # The estimator's own profile as the true cell but its OCV 10 mV high over the middle: the
    # filter reading through the uncorrected curve is pulled off, the corrected one is not.
    def bump(soc: float) -> float:
        return 0.010 * np.exp(-0.5 * ((soc - 0.5) / 0.2) ** 2)

    table = np.array(PROFILE.ocv_soc)
    cell = PROFILE.replace(ocv_v=tuple(np.array(PROFILE.ocv_v) + [bump(s) for s in table]))
    records = synthetic.make_scenarios([0, 1, 2])
    current = [r.current_a for r in records]
    truth = [
        synthetic.simulate(cell, c[None], np.array([r.soc_true[0]]), np.array([r.soh]), np.array([25.0]))
        for r, c in zip(records, current, strict=True)
    ]
    cells = [
        dataclasses.replace(r, voltage_v=t["voltage_v"][0], soc_true=t["soc"][0])
        for r, t in zip(records, truth, strict=True)
    ]
    batch = SequenceBatch.from_records(cells)
    plain = estimator.run(make_estimator("do_ekf", PROFILE, CONFIG), batch)
    ekf = make_estimator("do_ekf", PROFILE, CONFIG)
    ekf.ocv_correction = correction_for(PROFILE, bump, len(cells))
    corrected = estimator.run(ekf, batch)
    before, after = metrics.per_sequence(batch, plain.soc), metrics.per_sequence(batch, corrected.soc)
    assert np.all(after < 0.75 * before) and after.mean() < 0.4 * before.mean()  # 1.16 -> 0.36 % measured


def test_the_sage_husa_filter_takes_the_correction_too():
    sage = make_estimator("sage_husa", PROFILE, CONFIG)
    correction = OcvCorrection(np.zeros((1, 11)), np.full((1, 11), 0.01))
    sage.ocv_correction = correction
    assert sage.ekf.ocv_correction is correction


def test_a_rejected_sample_after_an_anchor_does_not_stop_the_one_cell_filter():
    correction = OcvCorrection(np.zeros((1, 11)), np.full((1, 11), 0.01))
    assert correction.offset_at(float("nan")) == pytest.approx(0.01)  # as the array path reads NaN
    limits = ScreenLimits.around_ocv(PROFILE.ocv_surface.v_min, PROFILE.ocv_surface.v_max, 1.0, 20.0)
    stream = EkfStream(Pipeline(PROFILE, CONFIG), 1, limits, 600.0, capacity=CapacitySettings(rest_s=100.0))
    ocv = float(PROFILE.ocv_surface.value(0.8, 25.0))
    stamp = 10**18
    for _ in range(20):  # a rest long enough for an anchor
        stamp += 10 * 10**9
        stream.step(stamp, np.zeros(1), np.full(1, ocv), np.full(1, 25.0))
    assert stream.ekf_state.is_valid().all()
    step = stream.step(stamp + 10**10, np.full(1, np.nan), np.full(1, ocv), np.full(1, 25.0))  # rejected
    assert not step.accepted[0]
    step = stream.step(stamp + 2 * 10**10, np.full(1, 1.0), np.full(1, ocv - 0.03), np.full(1, 25.0))
    assert step.accepted[0] and np.isfinite(step.ekf.soc[0])
