"""``diagnostic_msgs/DiagnosticArray`` building blocks (diagnostic_updater is not on PyPI).

Each node publishes one :class:`DiagnosticStatus` per period on ``/diagnostics``, named
``<fully qualified node name>: <topic of concern>`` so several pipelines stay apart. Values
are key/value strings: counts, rates in Hz, rejected samples by reason, the mean normalised
innovation squared (NIS, about 1 for a consistent filter), model status, and the lost and
late samples the stamps of a node's input show (:mod:`dosoc_ros.data.stamp_gaps`).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from dosoc_ros.data.stamp_gaps import StampGapMonitor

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
    """Counts of one stream between two diagnostics periods and in total.

    ``received``, ``accepted`` and ``rejected`` count cell samples. With ``whole_messages`` (a
    stream whose every message carries several cells: a pack message), a message refused as a
    whole (malformed, of another cell count, or every cell rejected for one same reason, such as a
    stamp running back) counts once in ``messages_rejected`` and not once per cell, so a bad
    96-cell message is one rejection, not 96. Without it a message is one sample, and a refused
    message is one rejected sample.
    """

    received: int = 0
    accepted: int = 0
    rejected: Counter = field(default_factory=Counter)
    received_in_period: int = 0
    rejected_in_period: int = 0
    nis_sum_in_period: float = 0.0
    nis_count_in_period: int = 0
    whole_messages: bool = False
    messages_rejected: Counter = field(default_factory=Counter)
    messages_rejected_in_period: int = 0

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

    def reject_message(self, reason: str) -> None:
        """Record one message refused as a whole: once, as a message (``whole_messages``) or as
        its one sample."""
        if not self.whole_messages:
            self.count(False, reason)
            return
        self.messages_rejected[reason or "unknown"] += 1
        self.messages_rejected_in_period += 1

    def count_step(self, accepted: np.ndarray, reasons: list[str | None], nis: np.ndarray) -> None:
        """Record one filter step of every cell of a message: :meth:`count_cells` when all were
        accepted (the usual case: no further test), :meth:`reject_message` when none was and all
        for one reason, else each cell on its own."""
        if accepted.all():
            self.count_cells(accepted, "", nis)
        elif self.whole_messages and reasons.count(reasons[0]) == len(reasons) and not accepted.any():
            self.reject_message(reasons[0])
        else:
            for ok, reason, value in zip(accepted, reasons, nis, strict=True):
                self.count(bool(ok), reason, float(value) if ok else None)

    @property
    def arrived_in_period(self) -> bool:
        """Whether any message arrived this period (counted as samples or refused whole)."""
        return bool(self.received_in_period or self.messages_rejected_in_period)

    def count_cells(self, accepted: np.ndarray, reason: str, nis: np.ndarray | None = None) -> None:
        """Record one sample of every cell at once: exactly what :meth:`count` per cell records
        (the NIS of the accepted cells summed in cell order, ``reason`` for the others)."""
        n = len(accepted)
        n_ok = int(np.count_nonzero(accepted))
        self.received += n
        self.received_in_period += n
        self.accepted += n_ok
        if n_ok < n:
            self.rejected[reason or "unknown"] += n - n_ok
            self.rejected_in_period += n - n_ok
        if nis is not None and n_ok:
            nis = np.asarray(nis, dtype=np.float64)
            for value in (nis if n_ok == n else nis[np.asarray(accepted, dtype=bool)]).tolist():
                if math.isfinite(value):
                    self.nis_sum_in_period += value
                    self.nis_count_in_period += 1

    @property
    def nis_mean(self) -> float:
        """Mean NIS of the accepted samples of this period (NaN if none)."""
        if self.nis_count_in_period == 0:
            return math.nan
        return self.nis_sum_in_period / self.nis_count_in_period

    def period_values(self, period_s: float) -> dict[str, object]:
        """Key values of this period, then the running totals by rejection reason (samples, then
        with ``whole_messages`` the messages refused whole)."""
        values: dict[str, object] = {
            "rate_hz": self.received_in_period / period_s if period_s > 0 else math.nan,
            "received": self.received,
            "accepted": self.accepted,
            "rejected": sum(self.rejected.values()),
            "rejected_this_period": self.rejected_in_period,
            "nis_mean": self.nis_mean,
        }
        values.update({f"rejected: {reason}": n for reason, n in sorted(self.rejected.items())})
        if self.whole_messages:
            values["messages_rejected"] = sum(self.messages_rejected.values())
            values["messages_rejected_this_period"] = self.messages_rejected_in_period
            # rate_hz counts cell samples: a pack whose every message is refused would read 0 Hz.
            values["messages_rejected_rate_hz"] = (
                self.messages_rejected_in_period / period_s if period_s > 0 else math.nan
            )
            values.update(
                {f"messages rejected: {reason}": n for reason, n in sorted(self.messages_rejected.items())}
            )
        return values

    def next_period(self) -> None:
        """Start a new diagnostics period."""
        self.received_in_period = 0
        self.rejected_in_period = 0
        self.messages_rejected_in_period = 0
        self.nis_sum_in_period = 0.0
        self.nis_count_in_period = 0


def loss_values(monitors: list[StampGapMonitor]) -> dict[str, object]:
    """Lost and late samples of a node's input streams (summed over them), in total and this period."""
    if len(monitors) == 1:
        return monitors[0].values()
    periods = {m.period_ns for m in monitors}
    period = periods.pop() if len(periods) == 1 else None
    return {
        "lost_samples": sum(m.lost for m in monitors),
        "late_samples": sum(m.late for m in monitors),
        "lost_this_period": sum(m.lost_in_period for m in monitors),
        "late_this_period": sum(m.late_in_period for m in monitors),
        "expected_period_s": period * 1e-9 if period else "learning or mixed",
    }


def loss_warning(
    monitors: list[StampGapMonitor], warn_fraction: float, lost_means: str = "lost"
) -> str | None:
    """Why this period's losses deserve a WARN (their share above ``warn_fraction``), or ``None``.

    ``lost_means`` names what a hole in the stamps means for this input.
    """
    lost = sum(m.lost_in_period for m in monitors)
    late = sum(m.late_in_period for m in monitors)
    due = sum(m.received_in_period + m.lost_in_period for m in monitors)
    if not due or (lost + late) / due <= warn_fraction:
        return None
    return (
        f"{lost} sample(s) {lost_means} and {late} late this period ({(lost + late) / due:.1%} of {due} due)"
    )


def with_warning(level: bytes, message: str, warning: str | None) -> tuple[bytes, str]:
    """``level`` and ``message`` raised to at least WARN, the warning appended, when there is one."""
    if warning is None:
        return level, message
    if level == OK:
        return WARN, warning
    return level, f"{message}; {warning}"


def next_loss_period(monitors: list[StampGapMonitor]) -> None:
    for monitor in monitors:
        monitor.next_period()
