"""Error metrics of section 2.4: per-sequence RMSE/MAE, and the LOBO macro average.

Inputs are SOC fractions; results are fractions too (multiply by 100 for percent in reports).
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import SequenceBatch


def rmse(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Root-mean-square error over all samples."""
    err = np.asarray(estimate, dtype=np.float64) - np.asarray(truth, dtype=np.float64)
    return float(np.sqrt(np.mean(err**2)))


def mae(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Mean absolute error over all samples."""
    err = np.asarray(estimate, dtype=np.float64) - np.asarray(truth, dtype=np.float64)
    return float(np.mean(np.abs(err)))


def per_sequence(batch: SequenceBatch, estimate: np.ndarray, kind: str = "rmse") -> np.ndarray:
    """RMSE (or MAE) of each sequence of a padded batch, padding excluded."""
    if batch.soc_true is None:
        raise ValueError("the batch has no reference SOC (soc_true)")
    mask = batch.mask
    err = np.where(mask, estimate - batch.soc_true, 0.0)
    count = mask.sum(axis=1)
    if kind == "rmse":
        return np.sqrt((err**2).sum(axis=1) / count)
    if kind == "mae":
        return np.abs(err).sum(axis=1) / count
    raise ValueError(f"kind must be 'rmse' or 'mae', got {kind!r}")


def macro_average(per_cycle: np.ndarray, groups: list[str]) -> tuple[float, dict[str, float]]:
    """Mean per group (battery), then the mean of the group means (section 2.4)."""
    per_cycle = np.asarray(per_cycle, dtype=np.float64)
    groups_arr = np.asarray(groups)
    means = {g: float(per_cycle[groups_arr == g].mean()) for g in dict.fromkeys(groups)}
    return float(np.mean(list(means.values()))), means


# Uncertainty and worst-case metrics. Each takes a padded batch and ``(n_sequences, n_steps)``
# arrays and returns one value per sequence, over its real samples only (padding excluded).

#: Half-width of the coverage interval, in standard deviations (about 95 % for a Gaussian).
COVERAGE_SIGMAS = 2.0
#: Error bound of :func:`per_sequence_time_to_within` (SOC fraction: 2 percentage points).
SETTLE_TOLERANCE = 0.02


def _errors(batch: SequenceBatch, estimate: np.ndarray) -> np.ndarray:
    """``estimate - soc_true``, NaN on padding, so padding never counts."""
    if batch.soc_true is None:
        raise ValueError("the batch has no reference SOC (soc_true)")
    err = np.asarray(estimate, dtype=np.float64) - batch.soc_true
    return np.where(batch.mask, err, np.nan)


def _spread_samples(
    batch: SequenceBatch, estimate: np.ndarray, soc_std: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Errors, standard deviations and the samples where both are finite; None without a std."""
    if soc_std is None:
        return None
    err = _errors(batch, estimate)
    std = np.asarray(soc_std, dtype=np.float64)
    return err, std, np.isfinite(err) & np.isfinite(std)


def _mean_where(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per-row mean of ``values`` over ``valid`` samples; NaN for a row with none."""
    count = valid.sum(axis=1)
    total = np.where(valid, values, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def per_sequence_coverage(
    batch: SequenceBatch,
    estimate: np.ndarray,
    soc_std: np.ndarray | None,
    sigmas: float = COVERAGE_SIGMAS,
) -> np.ndarray:
    """Fraction of each sequence's samples with ``|SOC - truth| <= sigmas * soc_std``.

    A filter whose standard deviation is honest covers about 95 % at two sigmas; much less
    means it is overconfident, close to 100 % that its bound is too loose to be useful.
    Samples with a non-finite SOC or std are left out; a sequence with none (an estimator
    without a covariance, ``soc_std`` None or all NaN) gives NaN.
    """
    spread = _spread_samples(batch, estimate, soc_std)
    if spread is None:
        return np.full(batch.n_sequences, np.nan)
    err, std, valid = spread
    with np.errstate(invalid="ignore"):
        inside = np.abs(err) <= sigmas * std
    return _mean_where(inside.astype(np.float64), valid)


def per_sequence_nees(batch: SequenceBatch, estimate: np.ndarray, soc_std: np.ndarray | None) -> np.ndarray:
    """Mean normalised estimation error squared ``(SOC - truth)^2 / soc_std^2`` of each sequence.

    About 1 for a consistent filter; above 1 it is overconfident. A zero std with a nonzero
    error gives inf. Non-finite samples and padding are left out; no std gives NaN.
    """
    spread = _spread_samples(batch, estimate, soc_std)
    if spread is None:
        return np.full(batch.n_sequences, np.nan)
    err, std, valid = spread
    with np.errstate(divide="ignore", invalid="ignore"):
        nees = np.where(valid, err**2 / std**2, 0.0)
    valid &= ~np.isnan(nees)  # 0 / 0: a zero error with a zero std says nothing
    return _mean_where(nees, valid)


def per_sequence_max_error(batch: SequenceBatch, estimate: np.ndarray) -> np.ndarray:
    """Largest ``|SOC - truth|`` of each sequence (fraction); NaN where no sample is finite."""
    err = np.abs(_errors(batch, estimate))
    finite = np.isfinite(err)
    largest = np.where(finite, err, -np.inf).max(axis=1)
    return np.where(finite.any(axis=1), largest, np.nan)


def per_sequence_time_to_within(
    batch: SequenceBatch, estimate: np.ndarray, tolerance: float = SETTLE_TOLERANCE
) -> np.ndarray:
    """Seconds from each record's first sample until its error stays within ``tolerance``.

    The time of the first sample after the last one outside ``|SOC - truth| <= tolerance``
    (0 when the record never leaves it; a non-finite SOC counts as outside). ``inf`` when the
    last real sample is outside: the estimate never settles within the record.
    """
    err = _errors(batch, estimate)
    with np.errstate(invalid="ignore"):
        outside = ~(np.abs(err) <= tolerance) & batch.mask
    settled = np.zeros(batch.n_sequences)
    for row in np.flatnonzero(outside.any(axis=1)):
        last = int(np.flatnonzero(outside[row])[-1])
        n = int(batch.length[row])
        settled[row] = np.inf if last >= n - 1 else batch.time_s[row, last + 1] - batch.time_s[row, 0]
    return settled
