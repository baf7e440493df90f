"""Identify a temperature-dependent profile the way a lab does: OCV from rests, resistances from load.

The OCV surface comes from the ends of long rests (``|I|`` below C/40, :func:`rest_current_a`, for
at least ``min_rest_s``), where the terminal voltage has relaxed to the OCV: an HPPC test
rests at every tenth of SOC, a C/20 or C/30 test is itself nearly at rest. Rest points are
grouped by temperature (closer than ``gap_c`` join) and each group gives one monotonic,
smooth OCV row on the knot grid, at the group's median temperature. With the surface held,
the remaining voltage ``V - OCV(SOC, T)`` of the loaded records at each temperature is
linear in R0 and R1 for a given RC time constant; a grid search over the time constant
picks the best, and the resistances become tables over the same temperature grid.

This separates what drive cycles alone confound (an OCV offset against a resistance), which
matters most at low temperature, where polarisation is large.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.training.identify import (
    DEFAULT_KNOTS,
    DEFAULT_TAUS_S,
    _curvature,
    _hat_basis,
    _low_pass,
    fit_mask,
    resistance_bounds_ohm,
    rest_current_a,
    sample_temperature_range,
)
from dosoc_ros.training.identify_temperature import DEFAULT_GAP_C, group_by_gap, group_by_temperature

#: Shortest rest whose last sample is taken as an OCV point, seconds.
DEFAULT_MIN_REST_S = 600.0
#: Weight of the OCV curvature penalty relative to the rest points (per sqrt(point)).
OCV_SMOOTHNESS = 0.02


@dataclass(frozen=True)
class RestPoint:
    """The relaxed voltage at the end of one rest: an OCV sample."""

    soc: float
    voltage_v: float
    temperature_c: float


@dataclass(frozen=True)
class TemperatureRow:
    """What one temperature of the tables was fitted from, and how well."""

    temperature_c: float
    n_rest_points: int
    ocv_rmse_v: float
    fit_records: tuple[str, ...]
    fit_rmse_v: float
    tau_s: float


@dataclass(frozen=True)
class RestIdentifyResult:
    """The tabulated profile and one row of fit figures per table temperature."""

    profile: CellProfile
    rows: tuple[TemperatureRow, ...]

    @property
    def row_rmse_v(self) -> tuple[float, ...]:
        """Voltage-fit RMSE of the loaded records at each table row, in table order."""
        return tuple(r.fit_rmse_v for r in self.rows)

    @property
    def rmse_v(self) -> float:
        """The largest per-temperature voltage-fit RMSE of the loaded records."""
        return max(self.row_rmse_v)


def rest_points(record: Record, rest_a: float, min_rest_s: float = DEFAULT_MIN_REST_S) -> list[RestPoint]:
    """The last sample of every rest (``|I|`` below ``rest_a``) of at least ``min_rest_s`` in ``record``."""
    if record.soc_true is None:
        return []
    rest = np.abs(record.current_a) < rest_a
    edges = np.flatnonzero(np.diff(np.r_[0, rest.astype(np.int8), 0]))
    points = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        last = stop - 1
        if record.time_s[last] - record.time_s[start] >= min_rest_s:
            points.append(
                RestPoint(
                    float(record.soc_true[last]),
                    float(record.voltage_v[last]),
                    float(record.temperature_c[last]),
                )
            )
    return points


def fit_ocv_row(points: list[RestPoint], knots: np.ndarray) -> tuple[np.ndarray, float]:
    """A monotonic, smooth OCV row on ``knots`` through rest points, and its RMSE (V)."""
    soc = np.array([p.soc for p in points])
    volt = np.array([p.voltage_v for p in points])
    cumulative = np.tril(np.ones((len(knots), len(knots))))
    basis = _hat_basis(soc, knots) @ cumulative
    smooth = OCV_SMOOTHNESS * np.sqrt(len(volt)) * _curvature(knots) @ cumulative
    design = np.vstack([basis, smooth])
    lower = np.r_[0.0, np.zeros(len(knots) - 1)]
    upper = np.r_[10.0, np.full(len(knots) - 1, 10.0)]
    sol = lsq_linear(design, np.r_[volt, np.zeros(len(smooth))], bounds=(lower, upper), method="bvls")
    row = np.cumsum(np.r_[sol.x[0], np.maximum(sol.x[1:], 0.0)])
    return row, float(np.sqrt(np.mean(sol.fun[: len(volt)] ** 2)))


def _fit_resistances(
    profile: CellProfile, records: list[Record], taus_s: np.ndarray
) -> tuple[float, float, float, float]:
    """R0, R1, tau and the RMSE of ``V - OCV(SOC, T) = -R0 I - R1 i_tau`` on loaded records."""
    batch = SequenceBatch.from_records(records)
    mask = fit_mask(batch, rest_current_a(profile.capacity_ah))
    residual = batch.voltage_v - profile.ocv_surface.value(
        np.clip(batch.soc_true, 0.0, 1.0), batch.temperature_c
    )
    target, current = residual[mask], batch.current_a[mask]
    best = None
    for tau in taus_s:
        i_tau = _low_pass(batch, float(tau))[mask]
        design = np.column_stack([-current, -i_tau])
        r_min, r_max = resistance_bounds_ohm(profile.capacity_ah)
        sol = lsq_linear(design, target, bounds=([0.0, r_min], [r_max, r_max]), method="bvls")
        rmse = float(np.sqrt(np.mean(sol.fun**2)))
        if best is None or rmse < best[3]:
            best = (float(sol.x[0]), float(sol.x[1]), float(tau), rmse)
    return best


#: What makes a record one to fit the resistances on: this share of its samples under load (a
#: drive cycle), or this many load steps from rest (an HPPC test, mostly rests).
LOADED_SHARE = 0.2
MIN_PULSES = 5


def _loaded(record: Record, rest_a: float) -> bool:
    """Whether ``record`` is a drive cycle or a pulse test (see :data:`LOADED_SHARE`)."""
    loaded = np.abs(record.current_a) >= rest_a
    return bool(np.mean(loaded) > LOADED_SHARE or np.count_nonzero(loaded[1:] & ~loaded[:-1]) >= MIN_PULSES)


def identify_from_rests(
    records: list[Record],
    nominal_capacity_ah: float,
    t_ref_c: float = 25.0,
    gap_c: float = DEFAULT_GAP_C,
    knots: np.ndarray = DEFAULT_KNOTS,
    taus_s: np.ndarray = DEFAULT_TAUS_S,
    min_rest_s: float = DEFAULT_MIN_REST_S,
    name: str = "identified",
) -> RestIdentifyResult:
    """OCV surface from the rests of ``records``, resistance tables from their loaded samples.

    Raises ``ValueError`` naming what is missing: rests at two or more temperatures, or at a
    temperature too few of them to draw an OCV row (fewer than five).
    """
    rest_a = rest_current_a(nominal_capacity_ah)
    points = [p for r in records for p in rest_points(r, rest_a, min_rest_s)]
    groups = [g for g in group_by_gap(points, lambda p: p.temperature_c, gap_c) if len(g) >= 5]
    if len(groups) < 2:
        temps = sorted({round(p.temperature_c) for p in points})
        raise ValueError(
            f"an OCV surface needs five or more rests of {min_rest_s:g} s at each of two or more "
            f"temperatures (an HPPC or C/20 test per temperature); found rests at {temps} degC"
        )
    temps = np.array([float(np.median([p.temperature_c for p in g])) for g in groups])
    fitted = [fit_ocv_row(g, knots) for g in groups]
    rows = tuple(tuple(float(v) for v in row) for row, _ in fitted)
    nearest = int(np.argmin(np.abs(temps - t_ref_c)))
    base = CellProfile(
        name=name,
        capacity_ah=float(nominal_capacity_ah),
        r0_ohm=0.01,
        r1_ohm=0.01,
        c1_farad=1000.0,
        temp_coeff_v_per_c=0.0,
        t_ref_c=float(t_ref_c),
        ocv_soc=tuple(float(s) for s in knots),
        ocv_v=rows[nearest],
        table_temperature_c=tuple(round(float(t), 2) for t in temps),
        ocv_v_at_t=rows,
    )
    loaded = [r for r in records if r.soc_true is not None and _loaded(r, rest_a)]
    by_temperature = group_by_temperature(loaded, gap_c)
    fits = [
        (float(np.median(np.concatenate([r.temperature_c for r in g]))), g, _fit_resistances(base, g, taus_s))
        for g in by_temperature
    ]
    if not fits:
        raise ValueError("no loaded records (drive cycles or pulses) to fit the resistances on")
    grid = np.array([f[0] for f in fits])
    order = np.argsort(grid)

    def on_grid(k: int) -> tuple[float, ...]:
        return tuple(
            float(v) for v in np.interp(temps, grid[order], np.array([f[2][k] for f in fits])[order])
        )

    r0, r1, tau = on_grid(0), on_grid(1), on_grid(2)
    profile = base.replace(
        r0_ohm=r0[nearest],
        r1_ohm=r1[nearest],
        c1_farad=tau[nearest] / r1[nearest],
        r0_ohm_at_t=r0,
        r1_ohm_at_t=r1,
        c1_farad_at_t=tuple(t / r for t, r in zip(tau, r1, strict=True)),
        description=f"OCV from {len(points)} rests at {', '.join(f'{t:.0f}' for t in temps)} degC; "
        f"resistances from {len(loaded)} loaded records; by dosoc identify.",
        fit_temperature_c=sample_temperature_range(records),
    )
    row_figures = []
    for k, t in enumerate(temps):
        fit = min(fits, key=lambda f: abs(f[0] - t))
        row_figures.append(
            TemperatureRow(
                round(float(t), 2),
                len(groups[k]),
                fitted[k][1],
                tuple(r.name for r in fit[1]),
                fit[2][3],
                fit[2][2],
            )
        )
    return RestIdentifyResult(profile, tuple(row_figures))
