"""Coverage, NEES, largest error and time to within 2 %, on batches small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics


def _batch(truths: list[list[float]], dt_s: float = 1.0) -> SequenceBatch:
    """Records with the given reference SOC, sampled every ``dt_s``; shorter ones are padded."""
    records = []
    for i, truth in enumerate(truths):
        n = len(truth)
        records.append(
            Record(
                name=f"r{i}",
                time_s=100.0 + dt_s * np.arange(n),
                current_a=np.ones(n),
                voltage_v=np.full(n, 3.7),
                temperature_c=np.full(n, 25.0),
                soc_true=np.asarray(truth, dtype=np.float64),
            )
        )
    return SequenceBatch.from_records(records)


def _padded(rows: list[list[float]], n_steps: int, fill: float = 99.0) -> np.ndarray:
    """Rows padded with a value that would spoil every metric if padding counted."""
    return np.array([row + [fill] * (n_steps - len(row)) for row in rows])


def test_coverage_counts_samples_within_two_sigma_and_ignores_padding():
    batch = _batch([[0.5, 0.5, 0.5, 0.5], [0.8, 0.8]])
    estimate = _padded([[0.5, 0.51, 0.53, 0.47], [0.8, 0.9]], 4)
    std = _padded([[0.01, 0.01, 0.01, 0.01], [0.01, 0.01]], 4, fill=1e-9)
    coverage = metrics.per_sequence_coverage(batch, estimate, std)
    # |err| = 0, 0.01, 0.03, 0.03 against 2 sigma = 0.02: two of four inside; then 0 and 0.1: one of two.
    assert coverage == pytest.approx([0.5, 0.5])
    assert metrics.per_sequence_coverage(batch, estimate, std, sigmas=3.5) == pytest.approx([1.0, 0.5])


def test_nees_is_the_mean_squared_error_over_variance():
    batch = _batch([[0.5, 0.5, 0.5], [0.2]])
    estimate = _padded([[0.5, 0.52, 0.47], [0.25]], 3)
    std = _padded([[0.01, 0.01, 0.03], [0.05]], 3, fill=1e-9)
    nees = metrics.per_sequence_nees(batch, estimate, std)
    assert nees == pytest.approx([(0.0 + 4.0 + 1.0) / 3.0, 1.0])


def test_no_covariance_gives_nan_and_nan_samples_are_left_out():
    batch = _batch([[0.5, 0.5], [0.5, 0.5]])
    estimate = np.array([[0.5, 0.53], [0.5, 0.5]])
    for value in (
        metrics.per_sequence_coverage(batch, estimate, None),
        metrics.per_sequence_nees(batch, estimate, None),
        metrics.per_sequence_coverage(batch, estimate, np.full((2, 2), np.nan)),
        metrics.per_sequence_nees(batch, estimate, np.full((2, 2), np.nan)),
    ):
        assert np.isnan(value).all()
    std = np.array([[np.nan, 0.01], [0.01, np.nan]])
    assert metrics.per_sequence_coverage(batch, estimate, std) == pytest.approx([0.0, 1.0])
    assert metrics.per_sequence_nees(batch, estimate, std) == pytest.approx([9.0, 0.0])


def test_a_zero_std_gives_inf_nees_for_an_error_and_no_sample_for_none():
    batch = _batch([[0.5, 0.5]])
    assert metrics.per_sequence_nees(batch, np.array([[0.5, 0.6]]), np.zeros((1, 2))) == [np.inf]
    assert metrics.per_sequence_coverage(batch, np.array([[0.5, 0.6]]), np.zeros((1, 2))) == [0.5]
    assert np.isnan(metrics.per_sequence_nees(batch, np.array([[0.5, 0.5]]), np.zeros((1, 2))))


def test_max_error_is_the_largest_absolute_error_of_real_samples():
    batch = _batch([[0.5, 0.5, 0.5], [0.9]])
    estimate = _padded([[0.49, 0.56, 0.47], [0.85]], 3)
    assert metrics.per_sequence_max_error(batch, estimate) == pytest.approx([0.06, 0.05])
    estimate[0, 1] = np.nan
    assert metrics.per_sequence_max_error(batch, estimate) == pytest.approx([0.03, 0.05])
    assert np.isnan(metrics.per_sequence_max_error(batch, np.full((2, 3), np.nan))).all()


def test_time_to_within_two_percent_counts_from_the_record_start():
    truth = [[0.5] * 6] * 4 + [[0.5, 0.5, 0.5]]
    batch = _batch(truth, dt_s=10.0)
    estimate = _padded(
        [
            [0.5, 0.5, 0.5, 0.5, 0.5, 0.5],  # always within: 0 s
            [0.6, 0.55, 0.51, 0.5, 0.5, 0.5],  # within from the third sample on: 20 s
            [0.5, 0.5, 0.53, 0.5, 0.5, 0.5],  # leaves once, back from the fourth sample: 30 s
            [0.6, 0.5, 0.5, 0.5, 0.5, 0.53],  # outside at the last sample: never
            [0.6, 0.6, 0.5],  # within at the last real sample only, padding outside: 20 s
        ],
        6,
    )
    settled = metrics.per_sequence_time_to_within(batch, estimate)
    assert settled == pytest.approx([0.0, 20.0, 30.0, np.inf, 20.0])
    assert metrics.per_sequence_time_to_within(batch, estimate, tolerance=0.2) == pytest.approx([0.0] * 5)
    estimate[1, 4] = np.nan  # a non-finite SOC is not within the bound
    assert metrics.per_sequence_time_to_within(batch, estimate)[1] == pytest.approx(50.0)


def test_metrics_need_a_reference():
    batch = _batch([[0.5]])
    bare = SequenceBatch(**{**batch.__dict__, "soc_true": None})
    with pytest.raises(ValueError, match="soc_true"):
        metrics.per_sequence_coverage(bare, np.zeros((1, 1)), np.ones((1, 1)))
    with pytest.raises(ValueError, match="soc_true"):
        metrics.per_sequence_time_to_within(bare, np.zeros((1, 1)))
