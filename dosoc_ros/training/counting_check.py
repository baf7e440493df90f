"""How a fitted filter does against Coulomb counting from the same starts, on validation records.

A fit lowers the RMSE against its starting noise (theta0), which says nothing of whether the
voltage corrections help at all: where the cell profile misfits (one temperature fitted, a cell
it was not identified on), counting from a known start can do far better than the filter that
corrects it by the model's error. ``dosoc train qr`` reports both and warns when counting wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator


@dataclass(frozen=True)
class CountingComparison:
    """Mean per-record SOC RMSE of the filter and of counting, and on how many records the filter loses."""

    filter_rmse: float
    counting_rmse: float
    filter_worse: int
    records: int

    @property
    def counting_wins(self) -> bool:
        return self.filter_rmse > self.counting_rmse


def compare_with_counting(
    profile: CellProfile, config: FilterConfig, records: list[Record]
) -> CountingComparison:
    """The DO-EKF of ``config`` and Coulomb counting, each from the records' own starts (a known
    ``soc0``, else the OCV guess), over ``records``."""
    batch = SequenceBatch.from_records(records).forecast(profile)
    rmse = {
        name: metrics.per_sequence(batch, estimator.run(make_estimator(name, profile, config), batch).soc)
        for name in ("do_ekf", "coulomb")
    }
    return CountingComparison(
        float(np.mean(rmse["do_ekf"])),
        float(np.mean(rmse["coulomb"])),
        int(np.count_nonzero(rmse["do_ekf"] > rmse["coulomb"])),
        len(records),
    )
