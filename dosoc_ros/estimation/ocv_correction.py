"""The error of a profile's OCV curve, learned online, as a correction the estimators apply.

The online capacity (:mod:`.capacity`) learns, from the cell's rests, the SOC error a rested
voltage read through the profile's OCV curve has at a few SOC knots: ``e(s) = read - true``.
The same error biases every other use of that curve, so the filter takes it back out:

- the model voltage: the cell's OCV at SOC ``s`` is the profile's at ``s + e(s)``, about
  ``OCV(s) + dOCV/dSOC e(s)`` (:attr:`OcvCorrection.offset_v` at the knots);
- a start from a rested voltage: the SOC read is ``s + e(s)``, so ``s`` is about ``read - e(read)``.

Linear between the knots, per cell; a cell with nothing learned has zeros (no correction). The
filter's Jacobian keeps the profile's slope alone: the correction's own slope (a few mV over a
tenth of SOC) is small beside it wherever the curve pins the SOC at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def knot_weights(soc: np.ndarray, n_knots: int) -> np.ndarray:
    """Weights ``(..., n_knots)`` of ``n_knots`` knots spread evenly over SOC 0 to 1 that interpolate
    linearly to ``soc`` (clipped to [0, 1]; NaN reads as 0)."""
    soc = np.clip(np.nan_to_num(np.asarray(soc, dtype=np.float64)), 0.0, 1.0)
    position = soc * (n_knots - 1)
    low = np.minimum(np.floor(position).astype(int), n_knots - 2)
    frac = position - low
    weights = np.zeros((*soc.shape, n_knots))
    np.put_along_axis(weights, low[..., None], (1.0 - frac)[..., None], -1)
    np.put_along_axis(weights, low[..., None] + 1, frac[..., None], -1)
    return weights


def _interpolate_one(table: np.ndarray, soc: float) -> float:
    """A row of knot values at one SOC, on Python floats (the one-cell filter's path)."""
    n = len(table)
    if soc != soc:  # NaN (a rejected sample, which the filter discards): as knot_weights reads it
        soc = 0.0
    position = min(max(soc, 0.0), 1.0) * (n - 1)
    low = min(int(position), n - 2)
    frac = position - low
    return float(table[low]) * (1.0 - frac) + float(table[low + 1]) * frac


@dataclass(frozen=True)
class OcvCorrection:
    """Per cell, at SOC knots spread evenly over 0 to 1: the SOC error of a rested reading and the
    OCV offset it means (``(n_cells, n_knots)`` each)."""

    soc_error: np.ndarray
    offset_v: np.ndarray

    def offset_at(self, soc):
        """The OCV offset (V) at each cell's ``soc`` (``(n,)``), or at one float for one cell."""
        if np.ndim(soc) == 0:
            return _interpolate_one(self.offset_v[0], float(soc))
        return np.sum(knot_weights(soc, self.offset_v.shape[-1]) * self.offset_v, axis=-1)

    def true_soc(self, read_soc: np.ndarray) -> np.ndarray:
        """The SOC a rested reading of ``read_soc`` (through the profile's curve) means, per cell."""
        weights = knot_weights(read_soc, self.soc_error.shape[-1])
        return np.asarray(read_soc, dtype=np.float64) - np.sum(weights * self.soc_error, axis=-1)
