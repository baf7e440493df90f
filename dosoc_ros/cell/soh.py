"""The causal SOH of Appendix B.2, the one rule used by every reader and by live streams.

A record's SOH is the capacity its previous record delivered over the cell's nominal
capacity; a cell's first record has no previous one and gets the placeholder 1.0 (the
profile's ``soh_prior`` may replace it, see :meth:`CellProfile.forecast_soh`).
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.units import S_PER_H


def discharged_ah(current_a: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
    """Charge discharged (positive current only) in Ah, summed along the last axis."""
    return np.sum(np.maximum(current_a, 0.0) * dt_s, axis=-1) / S_PER_H


def causal_soh(previous_capacity_ah: float | None, capacity_ah: float) -> float:
    """SOH of a record: the charge delivered in the previous record over the nominal capacity.

    The first record (no previous one, or one that delivered nothing) has SOH 1.0.
    """
    if not soh_was_measured(previous_capacity_ah):
        return 1.0
    return previous_capacity_ah / capacity_ah


def soh_was_measured(previous_capacity_ah: float | None) -> bool:
    """Whether :func:`causal_soh` measures an SOH (a previous record delivered charge) or gives 1.0."""
    return previous_capacity_ah is not None and previous_capacity_ah > 0.0
