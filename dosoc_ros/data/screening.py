"""Sample screening: which measurements the filter may use, and why the others were dropped.

The same rules serve ``dosoc estimate`` and the nodes, so a recorded run and the CSV of the
same run lose the same samples. A dropped sample never touches the filter state; it is
counted by reason so the operator can see what is wrong with the stream.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

NON_FINITE = "non-finite value"
TIME_NOT_INCREASING = "time not increasing"
VOLTAGE_OUT_OF_RANGE = "voltage out of range"
CURRENT_OUT_OF_RANGE = "current out of range"


@dataclass(frozen=True)
class ScreenLimits:
    """Physical plausibility limits; ``None`` disables a check."""

    voltage_min_v: float | None = None
    voltage_max_v: float | None = None
    current_max_abs_a: float | None = None

    @classmethod
    def around_ocv(
        cls, v_min: float, v_max: float, margin_v: float, current_max_abs_a: float | None
    ) -> ScreenLimits:
        """Voltage window of the OCV table widened by ``margin_v`` (covers IR drop and rise)."""
        return cls(v_min - margin_v, v_max + margin_v, current_max_abs_a)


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
            self.last_time_s = time_s
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _reason(self, time_s: float, current_a: float, voltage_v: float, temperature_c: float) -> str | None:
        if not all(math.isfinite(x) for x in (time_s, current_a, voltage_v, temperature_c)):
            return NON_FINITE
        if self.last_time_s is not None and time_s <= self.last_time_s:
            return TIME_NOT_INCREASING
        lim = self.limits
        if (lim.voltage_min_v is not None and voltage_v < lim.voltage_min_v) or (
            lim.voltage_max_v is not None and voltage_v > lim.voltage_max_v
        ):
            return VOLTAGE_OUT_OF_RANGE
        if lim.current_max_abs_a is not None and abs(current_a) > lim.current_max_abs_a:
            return CURRENT_OUT_OF_RANGE
        return None

    @property
    def n_rejected(self) -> int:
        return sum(self.rejected.values())

    def summary(self) -> str:
        """``"3 non-finite value, 1 time not increasing"``, or ``"none"``."""
        return ", ".join(f"{n} {reason}" for reason, n in sorted(self.rejected.items())) or "none"
