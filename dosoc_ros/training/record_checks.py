"""Unit and sign checks of a training record against its own reference SOC.

A training file's columns carry the project's names but not always its units: a logger's
current in mA under ``current_a``, a time in ms, a voltage in mV, a reference SOC in percent,
or the current counted positive on charge. The fit then runs on and writes a profile, with
warnings that point elsewhere (and a capacity the data "deliver" 1000 times the cell's). With
``soc_true`` beside the current such mistakes show at once: the charge counted from the current
must fall as the reference falls, by about the capacity per unit SOC. :func:`check_record`
refuses a record where it does not, naming the column and the likely fix.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import Record, counted_charge_ah
from dosoc_ros.files import FileFormatError

#: Highest reference SOC a fraction may reach (a charge a little above the rated full).
SOC_TRUE_MAX = 1.5
#: Highest median voltage of one cell (V); a cell's voltage in mV lies far above it.
CELL_VOLTAGE_MAX_V = 10.0
#: Least span of the reference SOC over which the charge per unit SOC is judged.
MIN_SPAN = 0.2
#: Charge per unit SOC over the capacity beyond which (or below one over which) the units are off:
#: a real cell lies within a few tens of per cent of its rating, a unit slip a factor 60 to 1000.
CAPACITY_RATIO_MAX = 10.0


def check_record(record: Record, capacity_ah: float | None, path: str) -> None:
    """Raise :class:`FileFormatError` naming ``path``, the record and the likely unit or sign
    slip where the record's columns contradict its ``soc_true`` (see the module docstring);
    ``capacity_ah=None`` (not known yet) skips the charge-per-SOC test."""
    where = f"input {path}: record {record.name}"
    known = np.isfinite(record.soc_true)
    if not known.any():
        raise FileFormatError(f"{where}: soc_true is empty in every row (the reference SOC training fits to)")
    soc = record.soc_true[known]
    if soc.max() > SOC_TRUE_MAX:
        raise FileFormatError(
            f"{where}: soc_true reaches {soc.max():g}; it must be a fraction in [0, 1] (a percentage? "
            "divide by 100)"
        )
    if np.nanmedian(record.voltage_v) > CELL_VOLTAGE_MAX_V:
        raise FileFormatError(
            f"{where}: voltage_v has a median of {np.nanmedian(record.voltage_v):g}; it must be one cell's "
            "voltage in volts (in mV? divide by 1000)"
        )
    charge_ah = counted_charge_ah(record.time_s, record.current_a)[known]
    charge_ah, fall = charge_ah - charge_ah[0], soc[0] - soc
    end = int(np.argmax(np.abs(fall)))
    if abs(fall[end]) < MIN_SPAN:
        return
    per_soc_ah = charge_ah[end] / fall[end]
    if per_soc_ah < 0.0:
        raise FileFormatError(
            f"{where}: the charge counted from current_a ({charge_ah[end]:+.4g} Ah) runs against the "
            f"fall of soc_true ({fall[end]:+.3f}): current_a must be positive on discharge (negate the "
            "column if the logger counts discharge negative)"
        )
    if capacity_ah is None:
        return
    ratio = per_soc_ah / capacity_ah
    if ratio > CAPACITY_RATIO_MAX or ratio < 1.0 / CAPACITY_RATIO_MAX:
        slip = "current_a in mA (divide by 1000) or time_s in ms" if ratio > 1.0 else "time_s in hours"
        raise FileFormatError(
            f"{where}: current_a counts {per_soc_ah:.4g} Ah per unit of soc_true, {ratio:.3g} times the "
            f"capacity ({capacity_ah:g} Ah): give the cell's capacity (--capacity-ah, or the --cell "
            f"profile's), or, if that is the cell's, the columns' units are off ({slip}?)"
        )
