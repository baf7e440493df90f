"""``diagnostic_msgs/DiagnosticArray`` building blocks (diagnostic_updater is not on PyPI).

Each node publishes one :class:`DiagnosticStatus` per period on ``/diagnostics``, named
``<fully qualified node name>: <topic of concern>`` so several pipelines stay apart. Values
are key/value strings: counts, rates in Hz, rejected samples by reason, the mean normalised
innovation squared (NIS, about 1 for a consistent filter), model status.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def _text(value: object) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def make_status(
    name: str, level: bytes, message: str, values: dict[str, object], hardware_id: str = ""
) -> DiagnosticStatus:
    """One status; ``values`` become key/value strings in the given order."""
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()],
    )


def make_array(stamp: Time, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """The message a node publishes on ``/diagnostics``."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = statuses
    return msg


@dataclass
class StreamCounters:
    """Counts of one stream between two diagnostics periods and in total."""

    received: int = 0
    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)
    received_in_period: int = 0
    rejected_in_period: int = 0
    nis_sum_in_period: float = 0.0
    nis_count_in_period: int = 0

    def count(self, accepted: bool, reason: str | None = None, nis: float | None = None) -> None:
        """Record one received sample and its fate."""
        self.received += 1
        self.received_in_period += 1
        if accepted:
            self.accepted += 1
            if nis is not None and math.isfinite(nis):
                self.nis_sum_in_period += nis
                self.nis_count_in_period += 1
        else:
            self.rejected[reason or "unknown"] += 1
            self.rejected_in_period += 1

    @property
    def nis_mean(self) -> float:
        """Mean NIS of the accepted samples of this period (NaN if none)."""
        if self.nis_count_in_period == 0:
            return math.nan
        return self.nis_sum_in_period / self.nis_count_in_period

    def period_values(self, period_s: float) -> dict[str, object]:
        """Key values of this period, then the running totals by rejection reason."""
        values: dict[str, object] = {
            "rate_hz": self.received_in_period / period_s if period_s > 0 else math.nan,
            "received": self.received,
            "accepted": self.accepted,
            "rejected": sum(self.rejected.values()),
            "rejected_this_period": self.rejected_in_period,
            "nis_mean": self.nis_mean,
        }
        values.update({f"rejected: {reason}": n for reason, n in sorted(self.rejected.items())})
        return values

    def next_period(self) -> None:
        """Start a new diagnostics period."""
        self.received_in_period = 0
        self.rejected_in_period = 0
        self.nis_sum_in_period = 0.0
        self.nis_count_in_period = 0
