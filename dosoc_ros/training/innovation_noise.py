"""Choose the DO-EKF's innovation noise gain on validation records (``--innovation-noise-gain auto``).

The gain lets a large running innovation raise the measurement variance
(:class:`~dosoc_ros.estimation.filter_config.FilterConfig`); it is picked after the Q/R fit,
from a short grid, by the validation RMSE the fit itself is selected on, and 0 (the paper's
filter) stays unless a gain does better.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.filter_config import FilterConfig

GAINS = (0.0, 4.0, 16.0, 64.0, 256.0)


def validation_rmse(profile: CellProfile, config: FilterConfig, batch: SequenceBatch) -> float:
    """Mean per-record RMSE of ``config``'s filter over ``batch``."""
    out = run_ekf(BatchEkf.from_config(profile, config), batch)
    return float(np.mean(metrics.per_sequence(batch, out.soc)))


def select_innovation_noise_gain(
    profile: CellProfile, config: FilterConfig, records: list[Record], gains: tuple[float, ...] = GAINS
) -> tuple[float, dict[float, float]]:
    """The gain of ``gains`` with the lowest validation RMSE, and every gain's RMSE."""
    batch = SequenceBatch.from_records(records).forecast(profile)
    scores = {
        g: validation_rmse(profile, dataclasses.replace(config, innovation_noise_gain=g), batch)
        for g in gains
    }
    return min(scores, key=scores.get), scores
