"""Which equivalent-circuit structure explains the cold Panasonic 18650PF drive cycles?

For every temperature group of the fit set (Cycle 1-4) it fits candidate voltage models by
bounded linear least squares, the time constants by grid search, and scores each on the
validation file (NN) at the same temperature. The test drives (US06, HWFET) are not read.

    .venv/bin/python scripts/panasonic_model_study.py        # about 2 minutes

Candidates: the shipped recipe (one RC branch, OCV knots fitted from the drives), a second
slow RC branch, an ``asinh(I / 1 A)`` overpotential (Butler-Volmer-like), and the OCV held
at the HPPC rests with one or two RC branches.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from functools import partial

import numpy as np
from scipy.optimize import lsq_linear

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.training.identify import (
    DEFAULT_KNOTS,
    DEFAULT_SMOOTHNESS,
    _curvature,
    _empty_rest_floor,
    _hat_basis,
    _low_pass,
    fit_mask,
    resistance_bounds_ohm,
    rest_current_a,
)
from dosoc_ros.training.identify_rests import identify_from_rests
from dosoc_ros.training.identify_temperature import group_by_temperature

REST_A = rest_current_a(panasonic.NOMINAL_CAPACITY_AH)
R_MIN_OHM, R_MAX_OHM = resistance_bounds_ohm(panasonic.NOMINAL_CAPACITY_AH)
FAST_TAUS_S = (5.0, 10.0, 20.0, 40.0, 80.0)
SLOW_TAUS_S = (150.0, 300.0, 600.0, 1200.0, 2400.0, 4800.0)
#: Current scale of the asinh overpotential term, amperes.
ASINH_SCALE_A = 1.0

Columns = Callable[[SequenceBatch, np.ndarray], list[np.ndarray]]


def load_columns(taus: tuple[float, ...], asinh: bool) -> Columns:
    """Load columns: ``-I``, ``-lowpass(I, tau)`` per branch, optionally ``-asinh(I / 1 A)``."""

    def columns(batch: SequenceBatch, mask: np.ndarray) -> list[np.ndarray]:
        out = [-batch.current_a[mask]] + [-_low_pass(batch, tau)[mask] for tau in taus]
        if asinh:
            out.append(-np.arcsinh(batch.current_a / ASINH_SCALE_A)[mask])
        return out

    return columns


def fit_free_ocv(train: SequenceBatch, val: SequenceBatch, columns: Columns) -> tuple[float, float]:
    """Fit and validation RMSE (V) with monotonic OCV knots fitted beside the load terms."""
    knots = DEFAULT_KNOTS
    cumulative = np.tril(np.ones((len(knots), len(knots))))

    def design(batch: SequenceBatch) -> tuple[np.ndarray, np.ndarray]:
        mask = fit_mask(batch, REST_A)
        ocv = _hat_basis(batch.soc_true[mask], knots) @ cumulative
        return np.column_stack([ocv, *columns(batch, mask)]), batch.voltage_v[mask]

    a, v = design(train)
    n_load = a.shape[1] - len(knots)
    smooth = np.hstack(
        [
            DEFAULT_SMOOTHNESS * np.sqrt(len(v)) * _curvature(knots) @ cumulative,
            np.zeros((len(knots) - 2, n_load)),
        ]
    )
    lower = np.r_[_empty_rest_floor(train, REST_A), np.zeros(len(knots) - 1), np.full(n_load, R_MIN_OHM)]
    upper = np.r_[10.0, np.full(len(knots) - 1, 10.0), np.full(n_load, R_MAX_OHM)]
    sol = lsq_linear(
        np.vstack([a, smooth]), np.r_[v, np.zeros(len(smooth))], bounds=(lower, upper), method="bvls"
    )
    a_val, v_val = design(val)
    return _rms(sol.fun[: len(v)]), _rms(a_val @ sol.x - v_val)


def fit_held_ocv(
    train: SequenceBatch, val: SequenceBatch, columns: Columns, ocv: CellProfile
) -> tuple[float, float]:
    """Fit and validation RMSE (V) with the OCV surface of ``ocv`` held (rests of the HPPC tests)."""

    def design(batch: SequenceBatch) -> tuple[np.ndarray, np.ndarray]:
        mask = fit_mask(batch, REST_A)
        rest = ocv.ocv_surface.value(np.clip(batch.soc_true, 0.0, 1.0), batch.temperature_c)
        return np.column_stack(columns(batch, mask)), (batch.voltage_v - rest)[mask]

    a, y = design(train)
    sol = lsq_linear(
        a, y, bounds=(np.full(a.shape[1], R_MIN_OHM), np.full(a.shape[1], R_MAX_OHM)), method="bvls"
    )
    a_val, y_val = design(val)
    return _rms(sol.fun), _rms(a_val @ sol.x - y_val)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def best_over_taus(fit: Callable[[Columns], tuple[float, float]], two_branches: bool, asinh: bool):
    """The lowest fit RMSE over the time-constant grid, with its validation RMSE."""
    grids = (
        [(f, s) for f in FAST_TAUS_S for s in SLOW_TAUS_S] if two_branches else [(f,) for f in FAST_TAUS_S]
    )
    return min((fit(load_columns(taus, asinh)) for taus in grids), key=lambda pair: pair[0])


def study(train: list[Record], val: list[Record], hppc: list[Record]) -> list[tuple[float, dict]]:
    """Per temperature group: each candidate's (fit, validation) RMSE in volts."""
    rests = identify_from_rests(hppc + train, panasonic.NOMINAL_CAPACITY_AH).profile
    pairs = zip(group_by_temperature(train), group_by_temperature(val), strict=True)
    return [
        _study_group(SequenceBatch.from_records(t), SequenceBatch.from_records(v), rests) for t, v in pairs
    ]


def _study_group(train: SequenceBatch, val: SequenceBatch, rests: CellProfile) -> tuple[float, dict]:
    free = partial(fit_free_ocv, train, val)
    held = partial(fit_held_ocv, train, val, ocv=rests)
    figures = {
        "one RC (shipped)": best_over_taus(free, False, False),
        "two RC": best_over_taus(free, True, False),
        "one RC + asinh": best_over_taus(free, False, True),
        "rest OCV, one RC": best_over_taus(held, False, False),
        "rest OCV, two RC": best_over_taus(held, True, False),
    }
    return float(np.median(train.temperature_c[train.mask])), figures


def markdown(rows: list[tuple[float, dict]]) -> str:
    names = list(rows[0][1])
    head = "| degC | " + " | ".join(f"{n} fit / val (mV)" for n in names) + " |"
    lines = [head, "| --- " * (len(names) + 1) + "|"]
    for temperature, figures in rows:
        cells = " | ".join(f"{1000 * f:.1f} / {1000 * v:.1f}" for f, v in figures.values())
        lines.append(f"| {temperature:.1f} | {cells} |")
    return "\n".join(lines)


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    fit_files = [f for f in panasonic.fit_files() if f.profile.startswith("Cycle")]
    train = [panasonic.load_file(f) for f in fit_files]
    val = [panasonic.load_file(f) for f in panasonic.select(None, "NN")]
    hppc = [panasonic.load_file(f) for f in panasonic.select(None, "HPPC")]
    print(markdown(study(train, val, hppc)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
