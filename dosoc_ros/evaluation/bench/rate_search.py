"""Search for the highest rate a pipeline sustains: double while it passes, then bisect.

Pure logic (no ROS), so the search is tested on its own; the latency probe runs it with
trials that publish at a rate for a fixed time and pass when no sample is lost.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class SearchSettings:
    """Where to start, the ceiling, how many bisection steps, and each trial's length."""

    start_hz: float
    max_hz: float
    refine_steps: int
    duration_s: float
    #: Rates are rounded to this many hertz.
    resolution_hz: float = 5.0

    def __post_init__(self) -> None:
        if not 0.0 < self.start_hz <= self.max_hz:
            raise ValueError(f"need 0 < start_hz <= max_hz, got {self.start_hz}, {self.max_hz}")
        if self.refine_steps < 0 or self.duration_s <= 0.0:
            raise ValueError(f"refine_steps must be >= 0 and duration_s > 0, got {self}")


def search_rate(trial: Callable[[float], bool], settings: SearchSettings) -> tuple[float | None, list]:
    """Highest passing rate found (``None`` if none passed) and the ``(rate, passed)`` trials.

    Doubling from ``start_hz`` up to ``max_hz`` brackets the limit; a first failure halves the
    rate (three times at most) instead. Bisection then narrows the bracket.
    """
    trials: list[tuple[float, bool]] = []

    def run(rate: float) -> bool:
        ok = bool(trial(rate))
        trials.append((rate, ok))
        return ok

    passed, failed = None, None
    rate = settings.start_hz
    if run(rate):
        passed = rate
        while passed < settings.max_hz:
            rate = min(2.0 * passed, settings.max_hz)
            if not run(rate):
                failed = rate
                break
            passed = rate
    else:
        failed = rate
        for _ in range(3):
            rate = _rounded(rate / 2.0, settings.resolution_hz)
            if run(rate):
                passed = rate
                break
            failed = rate
    if passed is None or failed is None:
        return passed, trials
    for _ in range(settings.refine_steps):
        mid = _rounded((passed + failed) / 2.0, settings.resolution_hz)
        if mid <= passed or mid >= failed:
            break
        if run(mid):
            passed = mid
        else:
            failed = mid
    return passed, trials


def _rounded(rate: float, resolution: float) -> float:
    return max(resolution, round(rate / resolution) * resolution)
