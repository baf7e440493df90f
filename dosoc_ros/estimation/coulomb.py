"""Coulomb counting with the causal capacity: the baseline any SOC estimator must beat."""

from __future__ import annotations

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch


def coulomb_count(
    batch: SequenceBatch,
    profile: CellProfile,
    soc0: np.ndarray | float = 1.0,
    soc_bounds: tuple[float, float] = (0.0, 1.0),
) -> np.ndarray:
    """``soc0 - cumsum(I dt) / (3600 Q_eff)`` with ``Q_eff`` from the profile at (T, SOH)."""
    q_eff = profile.effective(batch.temperature_c, batch.soh[:, None]).q_eff_ah
    used = np.cumsum(batch.current_a * batch.dt_s / (3600.0 * q_eff), axis=1)
    soc = np.asarray(soc0, dtype=np.float64).reshape(-1, 1) - used
    return np.clip(soc, *soc_bounds)
