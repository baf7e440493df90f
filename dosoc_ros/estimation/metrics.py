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
