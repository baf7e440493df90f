"""Identify a temperature-dependent cell profile: one ECM fit per temperature, as tables.

Records are grouped by their median cell temperature (groups whose medians lie closer than
``gap_c`` join), each group is fitted on its own by :func:`identify_profile` (OCV table, R0,
R1 and C1 at that temperature), and the fits become the profile's tables over the groups'
median temperatures: ``r0_ohm_at_t``, ``r1_ohm_at_t``, ``c1_farad_at_t`` and one OCV row per
temperature (``ocv_v_at_t``) on the shared knot grid. Between the grid temperatures the
filter interpolates linearly; beyond them it holds the nearest fit. The scalar fields hold
the fit nearest the reference temperature, so tools that ignore the tables still see a cell
that exists.

The capacity is the given nominal one at every temperature: the reference SOC of the
training records counts charge against it, so what the cell cannot deliver when cold shows
in its OCV and resistance, not in a smaller ``Q_eff``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record
from dosoc_ros.training.identify import (
    DEFAULT_KNOTS,
    IdentifyResult,
    identify_profile,
    sample_temperature_range,
)

T = TypeVar("T")
#: Record temperatures (median, degC) closer than this form one group.
DEFAULT_GAP_C = 4.0


@dataclass(frozen=True)
class TemperatureFit:
    """One temperature's fit: its grid temperature, the records in it and what it found."""

    temperature_c: float
    records: tuple[str, ...]
    result: IdentifyResult


@dataclass(frozen=True)
class TemperatureIdentifyResult:
    """The tabulated profile and the per-temperature fits it was built from."""

    profile: CellProfile
    fits: tuple[TemperatureFit, ...]

    @property
    def row_rmse_v(self) -> tuple[float, ...]:
        """Voltage-fit RMSE of each table row, in table order."""
        return tuple(f.result.rmse_v for f in self.fits)

    @property
    def rmse_v(self) -> float:
        """The largest per-temperature voltage-fit RMSE (the weakest table row)."""
        return max(self.row_rmse_v)


def group_by_gap(items: list[T], key: Callable[[T], float], gap: float) -> list[list[T]]:
    """``items`` sorted by ``key`` and split wherever two neighbours lie more than ``gap`` apart."""
    groups: list[list[T]] = []
    last = None
    for item in sorted(items, key=key):
        value = key(item)
        if last is None or value - last > gap:
            groups.append([])
        groups[-1].append(item)
        last = value
    return groups


def group_by_temperature(records: list[Record], gap_c: float = DEFAULT_GAP_C) -> list[list[Record]]:
    """Records grouped by median cell temperature, coldest group first."""
    return group_by_gap(records, lambda r: float(np.median(r.temperature_c)), gap_c)


def identify_over_temperature(
    records: list[Record],
    nominal_capacity_ah: float,
    t_ref_c: float = 25.0,
    gap_c: float = DEFAULT_GAP_C,
    knots: np.ndarray = DEFAULT_KNOTS,
    name: str = "identified",
    hysteresis_rates: np.ndarray | None = None,
) -> TemperatureIdentifyResult:
    """Fit one ECM per temperature group and tabulate the fits (see the module docstring).

    With ``hysteresis_rates`` each group fits its own hysteresis too: the half-gaps become the
    table ``hysteresis_v_at_t`` (0 where a group found none) and the rate is the median of the
    groups that found one.
    Raises ``ValueError`` when the records span one temperature only: tables need two.
    """
    groups = group_by_temperature(records, gap_c)
    if len(groups) < 2:
        temps = sorted({round(float(np.median(r.temperature_c)), 1) for r in records})
        raise ValueError(
            f"temperature tables need records at two or more temperatures (more than {gap_c:g} degC "
            f"apart); these records lie at {temps} degC: fit one profile without tables instead"
        )
    fits = tuple(_fit_group(group, nominal_capacity_ah, knots, name, hysteresis_rates) for group in groups)
    profile = _tabulate(fits, nominal_capacity_ah, t_ref_c, knots, name)
    profile = profile.replace(fit_temperature_c=sample_temperature_range(records))
    found = [f.result.profile for f in fits if f.result.profile.has_hysteresis]
    if found:
        table = tuple(f.result.profile.hysteresis_v for f in fits)
        profile = profile.replace(
            hysteresis_v=float(np.interp(t_ref_c, profile.table_temperature_c, table)),
            hysteresis_rate=float(np.median([p.hysteresis_rate for p in found])),
            hysteresis_v_at_t=table,
        )
    return TemperatureIdentifyResult(profile, fits)


def _fit_group(
    group: list[Record],
    nominal_capacity_ah: float,
    knots: np.ndarray,
    name: str,
    hysteresis_rates: np.ndarray | None = None,
) -> TemperatureFit:
    temperature = float(np.median(np.concatenate([r.temperature_c for r in group])))
    result = identify_profile(
        group,
        nominal_capacity_ah,
        t_ref_c=temperature,
        knots=knots,
        name=name,
        temp_coeff=False,
        hysteresis_rates=hysteresis_rates,
        activation_k=0.0,
    )
    return TemperatureFit(round(temperature, 2), tuple(r.name for r in group), result)


def _tabulate(
    fits: tuple[TemperatureFit, ...], nominal_capacity_ah: float, t_ref_c: float, knots: np.ndarray, name: str
) -> CellProfile:
    """The per-temperature fits as one profile with tables (scalars from the fit nearest ``t_ref_c``)."""
    nearest = min(fits, key=lambda f: abs(f.temperature_c - t_ref_c)).result.profile
    profiles = [f.result.profile for f in fits]
    temps = ", ".join(f"{f.temperature_c:g}" for f in fits)
    return CellProfile(
        name=name,
        description=f"Identified per temperature ({temps} degC) from "
        f"{sum(len(f.records) for f in fits)} records by dosoc identify.",
        capacity_ah=float(nominal_capacity_ah),
        r0_ohm=nearest.r0_ohm,
        r1_ohm=nearest.r1_ohm,
        c1_farad=nearest.c1_farad,
        temp_coeff_v_per_c=0.0,
        t_ref_c=float(t_ref_c),
        ocv_soc=tuple(float(s) for s in knots),
        ocv_v=nearest.ocv_v,
        soh_prior=nearest.soh_prior,
        table_temperature_c=tuple(f.temperature_c for f in fits),
        r0_ohm_at_t=tuple(p.r0_ohm for p in profiles),
        r1_ohm_at_t=tuple(p.r1_ohm for p in profiles),
        c1_farad_at_t=tuple(p.c1_farad for p in profiles),
        ocv_v_at_t=tuple(p.ocv_v for p in profiles),
    )
