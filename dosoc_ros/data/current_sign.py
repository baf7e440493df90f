"""Does a record's current look negated? Evidence from the voltage, gathered a chunk at a time.

The core counts current positive on discharge. A file with the other convention (BatteryState's,
or a logger's) makes every estimator count charge the wrong way: the SOC climbs to its upper
bound, or the voltage drags it to the lower one, and stays there while the voltage falls.
Nothing in the samples themselves is wrong, so the screen passes them; only the physics tells,
twice. The voltage trend: over one record a least-squares fit ``V = a + b Q + c I`` (``Q`` the
Ah discharged so far, ``I`` the current as a nuisance term for the load) must give ``b < 0``,
the OCV falling as the cell empties. The load steps: where the current jumps by C/10 or more
from one sample to the next, the voltage must move the other way (``dV/dI`` is minus the cell's
resistance). A clear positive ``b`` (charge counted against the voltage trend) or step
``dV/dI`` (the voltage rising with the discharge current), with neither clearly negative, says
the sign is inverted; so does the SOC held at a bound for much of a record while the voltage
falls. On every NASA, synthetic, Panasonic and partial-cycling record shipped, this flags none
as they are and all of them negated. Sums only: memory does not grow with the record.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.units import S_PER_H

#: Least charge swing (share of the capacity) and voltage it must explain for ``b`` to count.
MIN_SWING_OF_CAPACITY = 0.05
MIN_TREND_V = 0.05
#: Least current spread (std, in C) for the fit's load term; least current step (in C) between
#: two samples that counts as a load step, and the voltage the steps must move for ``dV/dI`` to count.
MIN_CURRENT_STD_C = 0.05
MIN_STEP_C = 0.1
MIN_SAG_V = 0.01
#: Share of a record's samples with the SOC at a bound, and voltage fall over them, that count as
#: "pinned while the voltage falls" (a normal discharge reaches its lower bound only at the end).
PINNED_SHARE = 0.25
PINNED_FALL_V = 0.1
#: How close to a bound the SOC counts as at it.
BOUND_TOLERANCE = 1e-6


@dataclass
class SignEvidence:
    """Running sums of one record of a cell of ``capacity_ah`` whose SOC the estimator keeps within
    ``soc_bounds``: of ``Q, I, V`` and their products (``V`` less the first voltage, for
    precision), the charge's range, the load steps, and the samples with the SOC at a bound."""

    capacity_ah: float
    soc_bounds: tuple[float, float]
    n: int = 0
    q_ah: float = 0.0
    q_min_ah: float = 0.0
    q_max_ah: float = 0.0
    last_time_s: float | None = None
    v_ref_v: float | None = None
    sums: np.ndarray = field(default_factory=lambda: np.zeros(9))
    last_sample: tuple[float, float] | None = None
    step_sums: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pinned: int = 0
    pinned_first_v: float | None = None
    pinned_last_v: float | None = None

    def add(self, time_s: np.ndarray, current_a: np.ndarray, voltage_v: np.ndarray, soc: np.ndarray) -> None:
        """Take in consecutive accepted samples of the record and the SOC estimated at them."""
        if len(time_s) == 0:
            return
        prior = time_s[0] if self.last_time_s is None else self.last_time_s
        dt = np.clip(np.diff(time_s, prepend=prior), 0.0, MAX_DT_S)
        q = self.q_ah + np.cumsum(current_a * dt) / S_PER_H
        self.q_ah, self.last_time_s = float(q[-1]), float(time_s[-1])
        self.q_min_ah, self.q_max_ah = min(self.q_min_ah, float(q.min())), max(self.q_max_ah, float(q.max()))
        if self.v_ref_v is None:
            self.v_ref_v = float(voltage_v[0])
        v, i = voltage_v - self.v_ref_v, current_a
        self.sums += [len(q), q.sum(), i.sum(), v.sum(), q @ q, i @ i, q @ i, q @ v, i @ v]
        self.n += len(q)
        self._add_steps(current_a, voltage_v)
        lo, hi = self.soc_bounds
        self._add_pinned(voltage_v[(soc <= lo + BOUND_TOLERANCE) | (soc >= hi - BOUND_TOLERANCE)])

    def _add_steps(self, current_a: np.ndarray, voltage_v: np.ndarray) -> None:
        """Take in the load steps (``|dI|`` at least :data:`MIN_STEP_C`): sums of dV dI and dI**2."""
        if self.last_sample is not None:
            current_a = np.r_[self.last_sample[0], current_a]
            voltage_v = np.r_[self.last_sample[1], voltage_v]
        self.last_sample = (float(current_a[-1]), float(voltage_v[-1]))
        di, dv = np.diff(current_a), np.diff(voltage_v)
        step = np.abs(di) >= MIN_STEP_C * self.capacity_ah
        self.step_sums += [step.sum(), dv[step] @ di[step], di[step] @ di[step]]

    def _add_pinned(self, voltage_v: np.ndarray) -> None:
        if len(voltage_v):
            self.pinned += len(voltage_v)
            if self.pinned_first_v is None:
                self.pinned_first_v = float(voltage_v[0])
            self.pinned_last_v = float(voltage_v[-1])

    def charge_slope(self) -> float | None:
        """dV/dQ of the fit (V per Ah discharged), None where the record swings too little charge."""
        n, sq, si, sv, sqq, sii, sqi, sqv, siv = self.sums
        if n < 3 or self.q_max_ah - self.q_min_ah < MIN_SWING_OF_CAPACITY * self.capacity_ah:
            return None
        cqq, cii, cqi = sqq - sq * sq / n, sii - si * si / n, sqi - sq * si / n
        cqv, civ = sqv - sq * sv / n, siv - si * sv / n
        if cqq <= 0.0:
            return None
        det = cqq * cii - cqi * cqi
        if cii / n >= (MIN_CURRENT_STD_C * self.capacity_ah) ** 2 and det > 1e-9 * cqq * cii:
            return (cqv * cii - civ * cqi) / det
        return cqv / cqq

    def step_slope(self) -> tuple[float | None, float]:
        """dV/dI over the load steps (V/A, None with fewer than two), and their rms size (A)."""
        n, dvdi, didi = self.step_sums
        if n < 2:
            return None, 0.0
        return dvdi / didi, float(np.sqrt(didi / n))

    def finding(self) -> SignFinding | None:
        """What says this record's current is negated, or None where nothing does."""
        b = self.charge_slope()
        c, step_a = self.step_slope()
        trend_v = None if b is None else b * (self.q_max_ah - self.q_min_ah)
        sag_v = None if c is None else c * step_a
        votes = [_vote(trend_v, MIN_TREND_V), _vote(sag_v, MIN_SAG_V)]
        pinned_share = self.pinned / self.n if self.n else 0.0
        pinned_fall_v = self.pinned_first_v - self.pinned_last_v if self.pinned_first_v is not None else 0.0
        pinned = pinned_share >= PINNED_SHARE and pinned_fall_v >= PINNED_FALL_V
        if -1 in votes or not (1 in votes or pinned):
            return None
        return SignFinding(b, c, self.q_ah, pinned_share, pinned_fall_v)


def _vote(effect_v: float | None, threshold_v: float) -> int:
    """+1 where an effect clearly has the inverted sign, -1 where it clearly has the physical one."""
    if effect_v is None:
        return 0
    return 1 if effect_v >= threshold_v else -1 if effect_v <= -threshold_v else 0


@dataclass(frozen=True)
class SignFinding:
    """The evidence of one record: the fitted slopes, the net charge counted, the pinned SOC."""

    dv_dq_v_per_ah: float | None
    dv_di_v_per_a: float | None
    counted_ah: float
    pinned_share: float
    pinned_fall_v: float

    def describe(self) -> str:
        """``"the voltage falls as charge is counted in (+0.41 V per Ah discharged), ..."``."""
        parts = []
        if self.dv_dq_v_per_ah is not None and self.dv_dq_v_per_ah > 0.0:
            parts.append(
                f"charge is counted against the voltage trend ({self.dv_dq_v_per_ah:+.3g} V per Ah "
                f"discharged; {self.counted_ah:+.3g} Ah counted in all)"
            )
        if self.dv_di_v_per_a is not None and self.dv_di_v_per_a > 0.0:
            parts.append(f"the voltage rises with the discharge current ({self.dv_di_v_per_a:+.3g} V/A)")
        if self.pinned_share >= 0.05 and self.pinned_fall_v > 0.0:
            parts.append(
                f"the SOC sat at a bound for {100 * self.pinned_share:.0f} % of the samples "
                f"while the voltage fell {self.pinned_fall_v:.2f} V"
            )
        return ", ".join(parts)
