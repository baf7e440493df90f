"""Open-circuit voltage as a piecewise-linear table: value, slope and inverse.

Piecewise-linear interpolation is what Appendix B.9.3 prescribes. The slope is the slope
of the segment a SOC falls in (the right-hand segment at a knot), so value and slope are
consistent for the EKF's measurement Jacobian.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from array_api_compat import is_numpy_namespace

from dosoc_ros.scalars import SCALARS


def clip(x, low, high, xp=np):
    """``xp.clip(x, low, high)`` (``high`` may be None); for numpy as two ufuncs, same values.

    ``np.clip``'s Python wrapper costs several times a ufunc call, more than the arithmetic
    of one EKF step for one cell: this is the hot path of the nodes.
    """
    if xp is not np:
        return xp.clip(x, low, high)
    low_clipped = np.maximum(x, low)
    return low_clipped if high is None else np.minimum(low_clipped, high)


@dataclass(frozen=True)
class OcvTable:
    """An OCV(SOC) lookup table with strictly increasing SOC and non-decreasing voltage."""

    soc: np.ndarray
    voltage_v: np.ndarray

    def __post_init__(self) -> None:
        soc = np.asarray(self.soc, dtype=np.float64)
        volt = np.asarray(self.voltage_v, dtype=np.float64)
        if soc.ndim != 1 or soc.shape != volt.shape:
            raise ValueError(
                f"ocv_soc and ocv_v must be 1-D lists of equal length, got {soc.shape} and {volt.shape}"
            )
        if len(soc) < 2:
            raise ValueError("ocv_soc needs at least two points")
        if not (np.all(np.isfinite(soc)) and np.all(np.isfinite(volt))):
            raise ValueError("ocv_soc and ocv_v must be finite")
        if np.any(np.diff(soc) <= 0.0):
            raise ValueError("ocv_soc must be strictly increasing")
        if soc[0] < 0.0 or soc[-1] > 1.0:
            raise ValueError(f"ocv_soc must lie in [0, 1], got [{soc[0]}, {soc[-1]}]")
        if np.any(np.diff(volt) < 0.0):
            raise ValueError("ocv_v must be non-decreasing in SOC (monotonic OCV table)")
        object.__setattr__(self, "soc", soc)
        object.__setattr__(self, "voltage_v", volt)
        object.__setattr__(self, "_slopes", np.diff(volt) / np.diff(soc))
        object.__setattr__(self, "_lists", (soc.tolist(), volt.tolist(), self._slopes.tolist()))

    @property
    def v_min(self) -> float:
        return float(self.voltage_v[0])

    @property
    def v_max(self) -> float:
        return float(self.voltage_v[-1])

    def value(self, soc: np.ndarray | float) -> np.ndarray:
        """OCV in volts; flat beyond the table ends."""
        return np.interp(soc, self.soc, self.voltage_v)

    def slope(self, soc: np.ndarray | float) -> np.ndarray:
        """dOCV/dSOC in volts per unit SOC, from the segment containing ``soc``."""
        idx = np.searchsorted(self.soc, soc, side="right") - 1
        return self._slopes[np.clip(idx, 0, len(self._slopes) - 1)]

    def value_and_slope(self, soc: np.ndarray, xp=np) -> tuple[np.ndarray, np.ndarray]:
        """OCV and its slope in one table lookup (the EKF's hot path).

        ``xp`` is the array namespace of ``soc`` (numpy, torch for autograd, or
        :data:`~dosoc_ros.scalars.SCALARS` for one float).
        """
        knots, volts, slopes = self._tables(xp)
        ends = self._lists[0] if xp is SCALARS else self.soc  # floats for floats: no numpy scalars
        soc = clip(soc, ends[0], ends[-1], xp)
        idx = clip(xp.searchsorted(knots, soc, side="right") - 1, 0, len(self._slopes) - 1, xp)
        slope = slopes[idx]
        return volts[idx] + slope * (soc - knots[idx]), slope

    def _tables(self, xp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if xp is SCALARS:
            return self._lists
        if is_numpy_namespace(xp):
            return self.soc, self.voltage_v, self._slopes
        return tuple(xp.asarray(a) for a in (self.soc, self.voltage_v, self._slopes))

    def inverse(self, voltage_v: np.ndarray | float) -> np.ndarray:
        """SOC whose OCV is ``voltage_v``, clipped to the table's SOC range.

        Flat segments make the inverse ambiguous; ``np.interp`` then returns the lower end.
        """
        return np.interp(voltage_v, self.voltage_v, self.soc)


class OcvSurface:
    """OCV as a function of SOC and temperature: one :class:`OcvTable` row per temperature.

    Every row shares the SOC grid; between grid temperatures the OCV (and its slope) is
    interpolated linearly, beyond them the nearest row holds. A surface of one row is the
    temperature-free table itself, with exactly its numbers.
    """

    def __init__(self, soc: np.ndarray, temperatures_c: np.ndarray, voltage_v: np.ndarray) -> None:
        temps = np.atleast_1d(np.asarray(temperatures_c, dtype=np.float64))
        volts = np.atleast_2d(np.asarray(voltage_v, dtype=np.float64))
        if volts.shape[0] != len(temps):
            raise ValueError(f"one OCV row per temperature: {len(temps)} temperatures, {volts.shape[0]} rows")
        if len(temps) > 1 and np.any(np.diff(temps) <= 0.0):
            raise ValueError("OCV temperatures must be strictly increasing")
        self.rows = tuple(OcvTable(np.asarray(soc), row) for row in volts)
        self.temperatures_c = temps
        self.soc = self.rows[0].soc
        self._volts = volts
        self._slopes = np.stack([r._slopes for r in self.rows])
        self._lists = (self.soc.tolist(), volts.tolist(), self._slopes.tolist(), temps.tolist())

    @property
    def v_min(self) -> float:
        return float(self._volts[:, 0].min())

    @property
    def v_max(self) -> float:
        return float(self._volts[:, -1].max())

    def _bracket(self, temperature_c, xp=np):
        """Row index below each temperature and the weight of the row above (0 at the ends)."""
        temps = self.temperatures_c
        if xp is SCALARS:
            grid = self._lists[3]  # the temperatures as floats: no numpy scalars on this path
            t = min(max(float(temperature_c), grid[0]), grid[-1])
            i = min(max(bisect.bisect_right(grid, t) - 1, 0), len(grid) - 2)
            return i, (t - grid[i]) / (grid[i + 1] - grid[i])
        t = np.clip(np.asarray(temperature_c, dtype=np.float64), temps[0], temps[-1])
        i = np.clip(np.searchsorted(temps, t, side="right") - 1, 0, len(temps) - 2)
        return i, (t - temps[i]) / (temps[i + 1] - temps[i])

    def value_and_slope(self, soc, temperature_c, xp=np):
        """OCV and dOCV/dSOC at ``(soc, temperature_c)`` (the EKF's hot path)."""
        if len(self.rows) == 1:
            return self.rows[0].value_and_slope(soc, xp)
        i, w = self._bracket(temperature_c, xp)
        if xp is SCALARS:
            v0, s0 = self.rows[i].value_and_slope(soc, xp)
            v1, s1 = self.rows[i + 1].value_and_slope(soc, xp)
            return v0 + w * (v1 - v0), s0 + w * (s1 - s0)
        knots = self.soc if is_numpy_namespace(xp) else xp.asarray(self.soc)
        volts, slopes = (a if is_numpy_namespace(xp) else xp.asarray(a) for a in (self._volts, self._slopes))
        soc = clip(soc, float(self.soc[0]), float(self.soc[-1]), xp)
        j = clip(xp.searchsorted(knots, soc, side="right") - 1, 0, self._slopes.shape[1] - 1, xp)
        if not is_numpy_namespace(xp):
            i, w = xp.asarray(i), xp.asarray(w)
        dx = soc - knots[j]
        s0, s1 = slopes[i, j], slopes[i + 1, j]
        v0, v1 = volts[i, j] + s0 * dx, volts[i + 1, j] + s1 * dx
        return v0 + w * (v1 - v0), s0 + w * (s1 - s0)

    def value(self, soc, temperature_c) -> np.ndarray:
        """OCV in volts at ``(soc, temperature_c)``."""
        return self.value_and_slope(np.asarray(soc, dtype=np.float64), temperature_c)[0]

    def inverse(self, voltage_v, temperature_c) -> np.ndarray:
        """SOC whose OCV at ``temperature_c`` is ``voltage_v``, clipped to the SOC grid."""
        if len(self.rows) == 1:
            return self.rows[0].inverse(voltage_v)
        v = np.asarray(voltage_v, dtype=np.float64)
        i, w = self._bracket(np.broadcast_to(temperature_c, v.shape))
        curves = self._volts[i] + w[..., None] * (self._volts[i + 1] - self._volts[i])
        j = np.clip(np.sum(curves < v[..., None], axis=-1) - 1, 0, len(self.soc) - 2)
        lo = np.take_along_axis(curves, j[..., None], -1)[..., 0]
        hi = np.take_along_axis(curves, j[..., None] + 1, -1)[..., 0]
        frac = np.clip(np.where(hi > lo, (v - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0), 0.0, 1.0)
        soc = self.soc[j] + frac * (self.soc[j + 1] - self.soc[j])
        return np.where(v <= curves[..., 0], self.soc[0], np.where(v >= curves[..., -1], self.soc[-1], soc))
