"""Open-circuit voltage as a piecewise-linear table: value, slope and inverse.

Piecewise-linear interpolation is what Appendix B.9.3 prescribes. The slope is the slope
of the segment a SOC falls in (the right-hand segment at a knot), so value and slope are
consistent for the EKF's measurement Jacobian.
"""

from __future__ import annotations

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
        soc = clip(soc, self.soc[0], self.soc[-1], xp)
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
