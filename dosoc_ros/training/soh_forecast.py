"""Fit a cell profile's SOH forecast: capacity fade per record and recovery after rest.

The causal SOH of a record (Appendix B.2) is the previous record's capacity. Measured on the
NASA cells, a record's real capacity differs from it in a way its rest foretells: about
-0.5 % per ordinary cycle, and +2 to +10 % after rests of days (capacity recovery). Every
record with a known rest and a (nearly) complete reference discharge gives one point::

    y = ln(Q_record / (SOH * capacity_ah)),   x = max(ln(rest_s / soh_rest_ref_s), 0)

where ``Q_record`` is the charge it delivered over the reference SOC it spanned. A least
squares line ``y = fade + recovery * x`` (recovery >= 0) gives the two coefficients that
:meth:`~dosoc_ros.cell.profile.CellProfile.forecast_soh` applies. With too few such records
nothing is fitted and the profile keeps no forecast.

The SOH prior is the median capacity, over ``capacity_ah``, of the records whose SOH was a
placeholder (a cell's first record): what a new cell of the type holds (the median, as
there are few such records and one unusual cell should not move it).

Where nothing is fitted, :func:`soh_forecast_fit` and :func:`soh_prior_fit` say why, so the
profile's header and the command's output give the reason rather than a guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.data.records import Record, counted_charge_ah

#: Records needed (with a known rest and a complete discharge) before a forecast is fitted.
MIN_RECORDS = 10
#: A record must span this much reference SOC for its capacity to count as measured.
MIN_SOC_SPAN = 0.8
#: Reference SOC at and below which a record counts as empty (clipped, no longer linear in charge).
EMPTY_SOC = 0.01
#: Largest fade per record or recovery per ln(rest) a profile accepts (10 %).
MAX_STEP = 0.1
#: Largest SOH prior a profile accepts (:class:`~dosoc_ros.cell.profile.CellProfile`).
MAX_PRIOR = 2.0
#: Rest below which a cell is taken as not recovering (the reference of ``x``).
DEFAULT_REST_REF_S = 4 * 3600.0


@dataclass(frozen=True)
class SohForecastFit:
    """The fitted coefficients, with how well they explain the records' capacities."""

    fade_per_record: float
    recovery_per_log_rest: float
    rest_ref_s: float
    n_records: int
    rms_error_before: float
    rms_error_after: float

    def profile_fields(self) -> dict[str, float]:
        """The cell profile keys this fit sets."""
        return {
            "soh_fade_per_record": self.fade_per_record,
            "soh_recovery_per_log_rest": self.recovery_per_log_rest,
            "soh_rest_ref_s": self.rest_ref_s,
        }


def reference_capacity_ah(record: Record) -> float | None:
    """The capacity the reference SOC of a record implies: charge over SOC, up to where it bottoms out
    (its lowest point above empty, the last sample there: a test that discharges and then charges
    again is judged on its discharge).

    None when the record spans less than :data:`MIN_SOC_SPAN` of reference SOC.
    """
    charge_ah = counted_charge_ah(record.time_s, record.current_a)
    above = record.soc_true > EMPTY_SOC
    if not above.any():
        return None
    lowest = np.min(record.soc_true[above])
    last = int(np.flatnonzero(above & (record.soc_true == lowest))[-1])
    span = float(record.soc_true[0] - record.soc_true[last])
    if span < MIN_SOC_SPAN or charge_ah[last] <= 0.0:
        return None
    return float(charge_ah[last] / span)


def capacity_points(
    records: list[Record], capacity_ah: float, rest_ref_s: float = DEFAULT_REST_REF_S
) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)`` of every record with a known rest and a reference discharge of most of its charge."""
    xs, ys = [], []
    for record in records:
        if record.rest_before_s is None or record.soc_true is None or len(record) < 2:
            continue
        capacity = reference_capacity_ah(record)
        if capacity is None:
            continue
        xs.append(max(np.log(max(record.rest_before_s, 1.0) / rest_ref_s), 0.0))
        ys.append(np.log(capacity / (record.soh * capacity_ah)))
    return np.array(xs), np.array(ys)


def fit_soh_forecast(
    records: list[Record], capacity_ah: float, rest_ref_s: float = DEFAULT_REST_REF_S
) -> SohForecastFit | None:
    """Least-squares fade and (non-negative) recovery coefficients; None with too few records or
    with coefficients no cell has (beyond :data:`MAX_STEP`)."""
    return soh_forecast_fit(records, capacity_ah, rest_ref_s)[0]


def soh_forecast_fit(
    records: list[Record], capacity_ah: float, rest_ref_s: float = DEFAULT_REST_REF_S
) -> tuple[SohForecastFit | None, str]:
    """:func:`fit_soh_forecast` with the reason when it fits nothing ("" when it fits)."""
    x, y = capacity_points(records, capacity_ah, rest_ref_s)
    if len(x) < MIN_RECORDS:
        return None, (
            f"{len(x)} record(s) with a known rest and a discharge over {100 * MIN_SOC_SPAN:.0f} % of "
            f"reference SOC, fewer than the {MIN_RECORDS} a fit needs"
        )
    design = np.column_stack([np.ones_like(x), x])
    fade, recovery = np.linalg.lstsq(design, y, rcond=None)[0]
    if recovery < 0.0 or not np.any(x > 0.0):
        fade, recovery = float(np.mean(y)), 0.0
    if abs(fade) > MAX_STEP or recovery > MAX_STEP:
        # Not a cell's fade and recovery: records of several cells, a wrong capacity or
        # records that are not full discharges.
        return None, (
            f"the fit gives fade {100 * fade:+.1f} % per record and recovery {100 * recovery:.1f} % "
            f"per ln(rest), beyond the {100 * MAX_STEP:.0f} % a cell has (records of several cells, "
            "or a capacity_ah that is not the cell's)"
        )
    residual = y - (fade + recovery * x)
    return SohForecastFit(
        fade_per_record=float(fade),
        recovery_per_log_rest=float(recovery),
        rest_ref_s=float(rest_ref_s),
        n_records=len(x),
        rms_error_before=float(np.sqrt(np.mean(y**2))),
        rms_error_after=float(np.sqrt(np.mean(residual**2))),
    ), ""


def fit_soh_prior(records: list[Record], capacity_ah: float) -> float | None:
    """Median capacity over ``capacity_ah`` of the records without a measured SOH; None if none."""
    return soh_prior_fit(records, capacity_ah)[0]


def first_record_capacities_ah(records: list[Record]) -> tuple[int, list[float]]:
    """How many records have a placeholder SOH, and the capacity of those that measure one."""
    firsts = [r for r in records if not r.soh_measured and r.soc_true is not None]
    capacities = [reference_capacity_ah(r) for r in firsts]
    return len(firsts), [c for c in capacities if c is not None]


def soh_prior_fit(records: list[Record], capacity_ah: float) -> tuple[float | None, str]:
    """:func:`fit_soh_prior` with the reason when it fits nothing ("" when it fits)."""
    n_first, capacities = first_record_capacities_ah(records)
    if n_first == 0:
        return None, "no first records (every record's SOH was measured or given)"
    if not capacities:
        return None, (
            f"none of the {n_first} first record(s) discharges over {100 * MIN_SOC_SPAN:.0f} % of "
            "reference SOC, so none measures a capacity"
        )
    median_ah = float(np.median(capacities))
    prior = median_ah / capacity_ah
    if not 0.0 < prior <= MAX_PRIOR:
        return None, (
            f"the first records deliver {median_ah:.3f} Ah, {prior:.2f} times capacity_ah "
            f"{capacity_ah:g} Ah, beyond the {MAX_PRIOR:g} a profile accepts"
        )
    return prior, ""
