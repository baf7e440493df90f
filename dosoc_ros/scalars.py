"""Python floats as an array namespace, so the batched kernels run on one cell without numpy.

For a single cell every numpy call costs about a microsecond of dispatch, more than its
arithmetic; the EKF step made of some eighty of them took 70 us. The kernels
(:meth:`BatchEkf.advance`, :meth:`OcvTable.value_and_slope`, :meth:`CellProfile.effective`)
are written against an array namespace ``xp``; :data:`SCALARS` provides the few functions
they call for plain floats, so the same code, not a copy of it, serves one cell.
"""

from __future__ import annotations

import bisect
import math


class _Scalars:
    """The subset of the array API the kernels use, for Python floats."""

    exp = staticmethod(math.exp)
    sqrt = staticmethod(math.sqrt)
    abs = staticmethod(abs)

    @staticmethod
    def sign(x: float) -> float:
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0 * x)

    @staticmethod
    def where(condition: bool, x: float, y: float) -> float:
        return x if condition else y

    @staticmethod
    def maximum(x: float, y: float) -> float:
        return x if x >= y or x != x else y  # NaN propagates, as in numpy

    @staticmethod
    def clip(x: float, low: float, high: float | None) -> float:
        if x != x:
            return x
        x = low if x < low else x
        return x if high is None or x <= high else high

    @staticmethod
    def searchsorted(sorted_values: list[float], x: float, side: str = "left") -> int:
        return (bisect.bisect_right if side == "right" else bisect.bisect_left)(sorted_values, x)


#: The namespace of Python floats.
SCALARS = _Scalars()
