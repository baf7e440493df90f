"""A reference SOC counted from a known start, for training files that carry none.

A lab's test files hold time, current, voltage and temperature, and rarely a reference SOC; the
one the published sets give is the tester's amp-hour counter from a full charge (the Panasonic
18650PF set's ``soc_true`` is ``1 + Ah / 2.9``). :func:`counted_reference` counts the same from
a known start SOC, against the charge the caller says the cell holds (the rated capacity, times
an SOH the file gives), with the sample intervals the filter integrates. Not against the causal
SOH (the previous record's delivered charge): a lab file's records at several temperatures or
rates deliver less at the cold or fast ones without the cell having aged. A count that
leaves [0, 1] by more than :data:`COUNT_TOLERANCE` is refused by record: the start SOC or the
capacity is then not the cell's, and a profile fitted to that reference would be silently wrong.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dosoc_ros.data.records import Record, counted_charge_ah
from dosoc_ros.files import FileFormatError

#: How far a counted reference may leave [0, 1]: a real cell delivers a few per cent more or less
#: than its rating, and a charge may end a little above the rated full.
COUNT_TOLERANCE = 0.05


def counted_soc(record: Record, soc0: float, capacity_ah: float) -> np.ndarray:
    """The SOC counted from ``soc0`` at the record's first sample against ``capacity_ah``."""
    return soc0 - counted_charge_ah(record.time_s, record.current_a) / capacity_ah


def counted_reference(record: Record, soc0: float, capacity_ah: float) -> Record:
    """``record`` with ``soc_true`` counted from its own ``soc0`` if it has one, else from ``soc0``.

    Raises :class:`FileFormatError` naming the record, where and how far the count leaves [0, 1],
    and the charge the record moves, when it goes beyond :data:`COUNT_TOLERANCE`.
    """
    start = soc0 if record.soc0 is None else record.soc0
    soc = counted_soc(record, start, capacity_ah)
    worst = int(np.argmax(np.maximum(-soc, soc - 1.0)))
    if not -COUNT_TOLERANCE <= soc[worst] <= 1.0 + COUNT_TOLERANCE:
        delivered_ah = (start - soc[worst]) * capacity_ah
        moved = f"net {abs(delivered_ah):.4g} Ah {'discharged' if delivered_ah > 0 else 'charged'} by then"
        raise FileFormatError(
            f"record {record.name}: the reference SOC counted from {start:g} against {capacity_ah:.4g} Ah "
            f"reaches {soc[worst]:.3f} at time_s {record.time_s[worst]:g} ({moved}): the record does not "
            f"start at SOC {start:g}, or the capacity is not the cell's (give the capacity in Ah, a soc0 "
            "column, or a soc_true column), or the units or sign of current_a are off (it must be in A, "
            "positive on discharge)"
        )
    return replace(record, soc_true=soc)
