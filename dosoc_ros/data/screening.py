"""Sample screening: which measurements the filter may use, and why the others were dropped.

The same rules serve ``dosoc estimate`` and the nodes, so a recorded run and the CSV of the
same run lose the same samples. A dropped sample never touches the filter state; it is
counted by reason so the operator can see what is wrong with the stream.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

NON_FINITE = "non-finite value"
TIME_NOT_INCREASING = "time not increasing"
VOLTAGE_OUT_OF_RANGE = "voltage out of range"
CURRENT_OUT_OF_RANGE = "current out of range"
TEMPERATURE_OUT_OF_RANGE = "temperature out of range"
#: Default current limit, in C of the cell's capacity (29 A for a 2.9 Ah cell): a drive cycle's
#: peaks (US06 reaches 6 C) stay in, a unit error (mA) or a pack current is still far outside.
CURRENT_MAX_C = 10.0
#: Default plausible cell temperatures, degC: beyond them a reading is a sensor fault (a BMS that
#: sends 0 K, -273.15, for "no sensor") or a unit error (kelvin), not a temperature a cell runs at;
#: the same window for ``dosoc estimate`` and ``ekf_node``.
TEMPERATURE_RANGE_C = (-50.0, 100.0)
#: Lowest plausible voltage as a share of the OCV table's lowest: below it a reading is a dropout
#: to 0 V or a loose sense wire, whatever the margin (a margin of 2 V reaches 0 V on a cell whose
#: table starts at 2 V). NASA B0007's deepest dip, 1.74 V, is 51 % of its table's 3.41 V.
VOLTAGE_FLOOR_OF_OCV_MIN = 0.4


def current_limit_a(given_a: float | None, capacity_ah: float) -> float:
    """``given_a``, or where none is given (None or 0) :data:`CURRENT_MAX_C` times the capacity.

    A limit in amperes fixed for every cell would drop a large cell's ordinary peaks, and with
    them their charge: the SOC would drift by what they carried.
    """
    return float(given_a) if given_a else CURRENT_MAX_C * capacity_ah


@dataclass(frozen=True)
class ScreenLimits:
    """Physical plausibility limits; ``None`` disables a check."""

    voltage_min_v: float | None = None
    voltage_max_v: float | None = None
    current_max_abs_a: float | None = None
    temperature_min_c: float | None = None
    temperature_max_c: float | None = None

    @classmethod
    def around_ocv(
        cls,
        v_min: float,
        v_max: float,
        margin_v: float,
        current_max_abs_a: float | None,
        temperature_range_c: tuple[float, float] | None = None,
    ) -> ScreenLimits:
        """Voltage window of the OCV table widened by ``margin_v`` (covers IR drop and rise), its
        low end never below :data:`VOLTAGE_FLOOR_OF_OCV_MIN` of the table's lowest voltage; the
        temperature window ``(low, high)`` where one is given."""
        low_c, high_c = temperature_range_c if temperature_range_c is not None else (None, None)
        return cls(
            max(v_min - margin_v, VOLTAGE_FLOOR_OF_OCV_MIN * v_min),
            v_max + margin_v,
            current_max_abs_a,
            low_c,
            high_c,
        )

    def admit_all(self, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray) -> bool:
        """Whether every value is finite and within the limits: each sample then passes the value
        tests of :meth:`SampleScreen.check` (a pack's usual sample, tested in a few array calls)."""
        if not (
            np.isfinite(current_a).all() and np.isfinite(voltage_v).all() and np.isfinite(temperature_c).all()
        ):
            return False
        return all(
            (low is None or values.min() >= low) and (high is None or values.max() <= high)
            for values, low, high in self.windows(current_a, voltage_v, temperature_c)
        )

    def windows(self, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray) -> list:
        """Each value check's values and bounds, in the order :meth:`SampleScreen.check` applies them."""
        return [
            (voltage_v, self.voltage_min_v, self.voltage_max_v),
            (np.abs(current_a), None, self.current_max_abs_a),
            (temperature_c, self.temperature_min_c, self.temperature_max_c),
        ]


@dataclass
class SampleScreen:
    """Stateful screen for one stream: remembers the last accepted time."""

    limits: ScreenLimits = field(default_factory=ScreenLimits)
    last_time_s: float | None = None
    rejected: Counter = field(default_factory=Counter)
    accepted: int = 0

    def reset_time(self) -> None:
        """Forget the last time (a new record starts; time may restart at zero)."""
        self.last_time_s = None

    def check(self, time_s: float, current_a: float, voltage_v: float, temperature_c: float) -> str | None:
        """``None`` if the sample is usable (and then remembered), else the reason it is not."""
        reason = self._reason(time_s, current_a, voltage_v, temperature_c)
        if reason is None:
            self.accept(time_s)
        else:
            self.rejected[reason] += 1
        return reason

    def accept(self, time_s: float) -> None:
        """Count a sample at ``time_s`` that passed every test (remembered as the last time)."""
        self.last_time_s = time_s
        self.accepted += 1

    def admits_time(self, time_s: float) -> bool:
        """Whether a sample at ``time_s`` passes the time test (finite, after the last accepted)."""
        return math.isfinite(time_s) and (self.last_time_s is None or time_s > self.last_time_s)

    def check_block(
        self, time_s: np.ndarray, current_a: np.ndarray, voltage_v: np.ndarray, temperature_c: np.ndarray
    ) -> np.ndarray:
        """:meth:`check` of each sample in order, True where accepted: vectorised where the finite
        samples' times increase (then none fails the time test), sample by sample otherwise."""
        columns = (time_s, current_a, voltage_v, temperature_c)
        finite = np.logical_and.reduce([np.isfinite(c) for c in columns])
        times = time_s[finite]
        last = -math.inf if self.last_time_s is None else self.last_time_s
        if len(times) and not (times[0] > last and np.all(np.diff(times) > 0.0)):
            return np.array(
                [self.check(*sample) is None for sample in zip(*columns, strict=True)], dtype=bool
            )
        with np.errstate(invalid="ignore"):
            bad = [
                self._outside(v, lo, hi) & finite
                for v, lo, hi in self.limits.windows(current_a, voltage_v, temperature_c)
            ]
        accepted = finite.copy()
        counts = {NON_FINITE: int(np.sum(~finite))}
        for reason, out in zip(
            (VOLTAGE_OUT_OF_RANGE, CURRENT_OUT_OF_RANGE, TEMPERATURE_OUT_OF_RANGE), bad, strict=True
        ):
            counts[reason] = int(np.sum(out & accepted))
            accepted &= ~out
        self.rejected.update({reason: n for reason, n in counts.items() if n})
        if accepted.any():
            self.last_time_s = time_s[accepted][-1]
            self.accepted += int(accepted.sum())
        return accepted

    @staticmethod
    def _outside(values: np.ndarray, low: float | None, high: float | None) -> np.ndarray:
        out = np.zeros(values.shape, dtype=bool)
        if low is not None:
            out |= values < low
        if high is not None:
            out |= values > high
        return out

    def _reason(self, time_s: float, current_a: float, voltage_v: float, temperature_c: float) -> str | None:
        if not all(math.isfinite(x) for x in (time_s, current_a, voltage_v, temperature_c)):
            return NON_FINITE
        if not self.admits_time(time_s):
            return TIME_NOT_INCREASING
        lim = self.limits
        if (lim.voltage_min_v is not None and voltage_v < lim.voltage_min_v) or (
            lim.voltage_max_v is not None and voltage_v > lim.voltage_max_v
        ):
            return VOLTAGE_OUT_OF_RANGE
        if lim.current_max_abs_a is not None and abs(current_a) > lim.current_max_abs_a:
            return CURRENT_OUT_OF_RANGE
        if (lim.temperature_min_c is not None and temperature_c < lim.temperature_min_c) or (
            lim.temperature_max_c is not None and temperature_c > lim.temperature_max_c
        ):
            return TEMPERATURE_OUT_OF_RANGE
        return None

    @property
    def n_rejected(self) -> int:
        return sum(self.rejected.values())

    def summary(self) -> str:
        """``"3 non-finite value, 1 time not increasing"``, or ``"none"``."""
        return ", ".join(f"{n} {reason}" for reason, n in sorted(self.rejected.items())) or "none"
