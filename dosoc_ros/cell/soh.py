"""The causal SOH of Appendix B.2, the one rule used by every reader and by live streams.

A record's SOH is the capacity its previous record delivered over the cell's nominal
capacity; a cell's first record has no previous one and gets the placeholder 1.0 (the
profile's ``soh_prior`` may replace it, see :meth:`CellProfile.forecast_soh`).

The delivered charge is a capacity only when the previous record was a full discharge. A
partial one (a drive that stops at half charge, an HPPC test) gives far less, and a drive
cycle's regenerative pulses make the positive-current sum count charge twice; either would
give an SOH far from the truth and every SOC of the record with it. So a ratio outside
:data:`PLAUSIBLE_SOH` measures nothing: the record takes the placeholder, as a first one does.

Nor is it this record's capacity when the previous record ran at another temperature: a cell
delivers far less at -10 degC than at 25 degC (its resistance reaches the cut-off early)
without having aged, and a lab's file of tests at several temperatures, read without an
``soh`` column, gave SOC errors of up to 25 % so. A previous record whose lowest temperature
differs from this record's first by more than :data:`SOH_TEMPERATURE_WINDOW_C` measures
nothing either. The lowest, because a discharge warms a cell and a cell brought in warm cools
towards its surroundings: a record's lowest temperature is the nearest it came to the ambient
of its test; the first of this record, because that is what is known when it starts.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.units import S_PER_H


def discharged_ah(current_a: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
    """Charge discharged (positive current only) in Ah, summed along the last axis."""
    return np.sum(np.maximum(current_a, 0.0) * dt_s, axis=-1) / S_PER_H


#: Range of the previous record's delivered charge over the nominal capacity that is taken as an
#: SOH: a cell in service lies within it (end of life is 0.7-0.8), a partial record below it.
PLAUSIBLE_SOH = (0.5, 1.1)

#: Most difference (degC) between a record's first temperature and the previous record's lowest for
#: that record's delivered charge to be this one's SOH: a room's drift, not another test temperature.
SOH_TEMPERATURE_WINDOW_C = 5.0


def causal_soh(
    previous_capacity_ah: float | None, capacity_ah: float, temperature_change_c: float = 0.0
) -> float:
    """SOH of a record: the charge delivered in the previous record over the nominal capacity.

    The first record (no previous one, or one that delivered nothing) and a record after one
    that was no full discharge or ran at another temperature (:func:`soh_refused`;
    ``temperature_change_c``: this record's first temperature minus the previous one's lowest,
    NaN if unknown) have SOH 1.0.
    """
    if not soh_was_measured(previous_capacity_ah, capacity_ah, temperature_change_c):
        return 1.0
    return previous_capacity_ah / capacity_ah


def _delivered(previous_capacity_ah: float | None) -> bool:
    """Whether there was a previous record and it delivered charge."""
    return previous_capacity_ah is not None and previous_capacity_ah > 0.0


def soh_was_measured(
    previous_capacity_ah: float | None, capacity_ah: float, temperature_change_c: float = 0.0
) -> bool:
    """Whether :func:`causal_soh` measures an SOH (the previous record delivered a plausible
    capacity at this record's temperature; an unknown change passes) or gives 1.0."""
    low, high = PLAUSIBLE_SOH
    return (
        _delivered(previous_capacity_ah)
        and low <= previous_capacity_ah / capacity_ah <= high
        and not abs(temperature_change_c) > SOH_TEMPERATURE_WINDOW_C
    )


def soh_refused(
    previous_capacity_ah: float | None, capacity_ah: float, temperature_change_c: float = 0.0
) -> bool:
    """Whether the previous record delivered charge that is no plausible capacity (outside
    :data:`PLAUSIBLE_SOH`) or ran at another temperature: the record then takes the placeholder,
    and a tool should say so."""
    return _delivered(previous_capacity_ah) and not soh_was_measured(
        previous_capacity_ah, capacity_ah, temperature_change_c
    )
