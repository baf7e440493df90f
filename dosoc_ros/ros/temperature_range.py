"""Whether the cells run at temperatures their profile was not fitted at, for ``/diagnostics``.

A profile fitted at 25 degC and read at 0 degC still gives an SOC, but from parameters that
were extrapolated (by its tables' nearest row, its Arrhenius law, or held as fitted): the
operator should know, as ``dosoc estimate`` says so for a file.
"""

from __future__ import annotations

import math

import numpy as np

from dosoc_ros.cell.profile import FIT_TEMPERATURE_MARGIN_C, CellProfile


class TemperatureRangeMonitor:
    """Counts the cell samples beyond the profile's fitted temperatures, in total and per period."""

    def __init__(self, profile: CellProfile) -> None:
        self.profile = profile
        self.bounds_c = profile.covered_temperature_c
        #: Cell samples beyond the fitted temperatures since the node started, and this period.
        self.total = self.period = 0
        self.last_c = math.nan

    def add(self, temperature_c: np.ndarray) -> None:
        """Count one message's cell temperatures (NaN is not beyond anything)."""
        if self.bounds_c is None:
            return
        if len(temperature_c) == 1:  # one cell: on a float, a microsecond less than numpy's test
            t = float(temperature_c[0])
            low, high = self.bounds_c
            if not low - FIT_TEMPERATURE_MARGIN_C <= t <= high + FIT_TEMPERATURE_MARGIN_C and t == t:
                self._count(1, t)
            return
        beyond = self.profile.beyond_fit(temperature_c)
        if beyond.any():
            self._count(int(np.count_nonzero(beyond)), float(temperature_c[beyond][-1]))

    def _count(self, n: int, last_c: float) -> None:
        self.total += n
        self.period += n
        self.last_c = last_c

    def values(self) -> dict:
        return {"temperature_beyond_fit": self.total}

    def warning(self) -> str | None:
        """What this period's samples beyond the fitted temperatures mean, or None."""
        if not self.period:
            return None
        low, high = self.bounds_c
        return (
            f"{self.period} cell sample(s) this period lie beyond the temperatures the cell profile was "
            f"fitted at ({low:g} to {high:g} degC), the last at {self.last_c:.1f} degC: "
            f"{self.profile.extrapolation()}; fit the profile on records at these temperatures"
        )

    def next_period(self) -> None:
        self.period = 0
