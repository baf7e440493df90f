"""The causal SOH of Appendix B.2, the one rule used by every reader and by live streams.

A record's SOH is the capacity its previous record delivered over the cell's nominal
capacity; a cell's first record has no previous one and gets the placeholder 1.0 (the
profile's ``soh_prior`` may replace it, see :meth:`CellProfile.forecast_soh`).

The delivered charge is a capacity only when the previous record was a full discharge. A
partial one (a drive that stops at half charge, an HPPC test) gives far less, and a drive
cycle's regenerative pulses make the positive-current sum count charge twice; either would
give an SOH far from the truth and every SOC of the record with it. So a ratio outside
:data:`PLAUSIBLE_SOH` measures nothing: the record takes the placeholder, as a first one does.

Nor does a plausible ratio make a partial record a full one: a record cut from a cell at 80 %
(a log started mid-discharge) delivers about 0.75 of a capacity, and its next record took that as
its SOH (B0005's cycles so cut, without an ``soh`` column: 13-14 % RMSE against 2 % with the SOH).
Where a reader can tell (:data:`FULL_SWING_SOC`: the previous record's first SOC, given or read
from its voltage, and its last), a record that did not run from full to empty measures nothing.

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

from collections.abc import Callable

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


#: SOC at most at which a record ended and at least at which it began for its delivered charge to
#: be a capacity (read from the voltage at each end, where no SOC is given).
FULL_SWING_SOC = (0.1, 0.9)


def full_swing(first_soc: np.ndarray | float, last_soc: np.ndarray | float) -> np.ndarray:
    """Whether a record from ``first_soc`` to ``last_soc`` ran from full to empty
    (:data:`FULL_SWING_SOC`); a NaN SOC (unknown) does not say it did not."""
    empty, full = FULL_SWING_SOC
    return ~(np.asarray(first_soc) < full) & ~(np.asarray(last_soc) > empty)


#: SOCs read from samples' voltages, one per sample: ``(voltage_v, current_a, temperature_c, soh)
#: -> soc`` (an estimator's start guess), what tells where a record began and ended.
SocReader = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def ran_full_swing(
    read_soc: SocReader | None,
    ends: tuple[np.ndarray, np.ndarray, np.ndarray],
    soh: float,
    soc0: float | None,
) -> bool:
    """Whether a record ran from full to empty (:func:`full_swing`), from the voltage, current and
    temperature at its first and last samples (``ends``, two of each) and its SOH: its first SOC
    ``soc0`` where given, else read; True where nothing reads them (``read_soc`` None)."""
    if read_soc is None:
        return True
    soc = read_soc(*(np.asarray(x, dtype=float) for x in ends), np.full(2, soh))
    return bool(full_swing(soc[0] if soc0 is None else soc0, soc[1]))


def causal_soh(
    previous_capacity_ah: float | None,
    capacity_ah: float,
    temperature_change_c: float = 0.0,
    swing: bool = True,
) -> float:
    """SOH of a record: the charge delivered in the previous record over the nominal capacity.

    The first record (no previous one, or one that delivered nothing) and a record after one
    that was no full discharge or ran at another temperature (:func:`soh_refused`;
    ``temperature_change_c``: this record's first temperature minus the previous one's lowest,
    NaN if unknown; ``swing``: whether it ran from full to empty, :func:`full_swing`, True where
    unknown) have SOH 1.0.
    """
    if not soh_was_measured(previous_capacity_ah, capacity_ah, temperature_change_c, swing):
        return 1.0
    return previous_capacity_ah / capacity_ah


def _delivered(previous_capacity_ah: float | None) -> bool:
    """Whether there was a previous record and it delivered charge."""
    return previous_capacity_ah is not None and previous_capacity_ah > 0.0


def soh_was_measured(
    previous_capacity_ah: float | None,
    capacity_ah: float,
    temperature_change_c: float = 0.0,
    swing: bool = True,
) -> bool:
    """Whether :func:`causal_soh` measures an SOH (the previous record ran from full to empty and
    delivered a plausible capacity at this record's temperature; an unknown change passes) or
    gives 1.0."""
    low, high = PLAUSIBLE_SOH
    return (
        _delivered(previous_capacity_ah)
        and swing
        and low <= previous_capacity_ah / capacity_ah <= high
        and not abs(temperature_change_c) > SOH_TEMPERATURE_WINDOW_C
    )


def soh_refused(
    previous_capacity_ah: float | None,
    capacity_ah: float,
    temperature_change_c: float = 0.0,
    swing: bool = True,
) -> bool:
    """Whether the previous record delivered charge that is no capacity (it did not run from full
    to empty, or its ratio lies outside :data:`PLAUSIBLE_SOH`) or ran at another temperature: the
    record then takes the placeholder, and a tool should say so."""
    return _delivered(previous_capacity_ah) and not soh_was_measured(
        previous_capacity_ah, capacity_ah, temperature_change_c, swing
    )
