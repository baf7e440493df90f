"""The capacity the training data deliver, against the ``capacity_ah`` a profile is given.

A profile's ``capacity_ah`` scales every SOH the filter uses, and the SOH prior fitted for a
cell's first record is the first records' capacity over it; so a ``capacity_ah`` that is not
the cell's is silently made up for by a prior far from 1 (or, beyond what a profile accepts,
not at all). :func:`measure_capacity` reads the capacity from the records themselves with the
rule the prior uses (charge over reference SOC,
:func:`~dosoc_ros.training.soh_forecast.reference_capacity_ah`):

- where the files give records' SOH (an ``soh`` column), the median of capacity over SOH of
  those: the capacity their SOH values are fractions of (a NASA export's SOH is of the rated
  2.0 Ah, while its first cycle delivers 1.86);
- else, from the records whose SOH is a placeholder (a cell's first record, no capacity known
  yet), the median of what they deliver: what a new cell holds;
- else (the SOH is given by the built-in data), the median of capacity over SOH.

Records whose SOH follows the causal rule are not used: their SOH is the previous record's
capacity over ``capacity_ah``, so capacity over SOH gives back ``capacity_ah`` whatever it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.data.records import Record
from dosoc_ros.training.soh_forecast import MIN_SOC_SPAN, first_record_capacities_ah, reference_capacity_ah

#: Relative difference between the given and the measured capacity that is worth a line.
CAPACITY_TOLERANCE = 0.05


@dataclass(frozen=True)
class CapacityMeasure:
    """What the records deliver (None: nothing measures it) and from which records."""

    capacity_ah: float | None
    basis: str

    def difference(self, given_ah: float) -> float | None:
        """Measured over given, minus 1 (None when nothing was measured)."""
        return None if self.capacity_ah is None else self.capacity_ah / given_ah - 1.0

    def disagrees(self, given_ah: float) -> bool:
        """Whether the given capacity is off the measured one by more than :data:`CAPACITY_TOLERANCE`."""
        diff = self.difference(given_ah)
        return diff is not None and abs(diff) > CAPACITY_TOLERANCE


def measure_capacity(records: list[Record]) -> CapacityMeasure:
    """The capacity the records deliver (see the module docstring for which records count)."""
    given = _per_soh_capacities([r for r in records if r.meta.get("soh_given")])
    if given:
        return CapacityMeasure(
            float(np.median(given)),
            f"median capacity / SOH of {len(given)} record(s) whose soh the files give",
        )
    n_first, firsts = first_record_capacities_ah(records)
    if firsts:
        return CapacityMeasure(float(np.median(firsts)), f"median of {len(firsts)} first record(s)")
    if n_first:
        return CapacityMeasure(
            None, f"none of the {n_first} first record(s) discharges over {100 * MIN_SOC_SPAN:.0f} % of SOC"
        )
    given = _per_soh_capacities(records)
    if not given:
        return CapacityMeasure(None, f"no record discharges over {100 * MIN_SOC_SPAN:.0f} % of SOC")
    return CapacityMeasure(float(np.median(given)), f"median capacity / SOH of {len(given)} record(s)")


def _per_soh_capacities(records: list[Record]) -> list[float]:
    """Capacity over SOH of each record that measures a capacity."""
    pairs = [(reference_capacity_ah(r), r.soh) for r in records if r.soc_true is not None]
    return [c / soh for c, soh in pairs if c is not None]


def capacity_line(
    measure: CapacityMeasure,
    given_ah: float,
    used_ah: float,
    prior: float | None,
    prior_reason: str,
    auto_allowed: bool = True,
) -> str | None:
    """One line when the given capacity and the data's disagree: given, measured, what the profile
    uses, and how to take the data's; None when they agree or nothing measures the capacity."""
    if not measure.disagrees(given_ah) or measure.capacity_ah is None:
        return None
    measured = measure.capacity_ah
    if prior is not None:
        first = f"SOH prior {prior:.4f}, so a cell's first record counts {used_ah * prior:.3f} Ah"
    else:
        first = (
            f"no SOH prior ({prior_reason}), so a cell's first record counts {used_ah:.3f} Ah, "
            f"{100 * used_ah / measured:.0f} % of what the data deliver"
        )
    return (
        f"capacity: given {given_ah:.3f} Ah, the data deliver {measured:.3f} Ah ({measure.basis}, "
        f"{100 * measure.difference(given_ah):+.1f} %); the profile uses capacity_ah {used_ah:.3f} Ah "
        f"and {first}; --capacity-ah {'auto (or ' if auto_allowed else ''}{measured:.3f}"
        f"{')' if auto_allowed else ''} takes the data's"
    )
