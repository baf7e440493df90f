"""How honest each method's SOC uncertainty is: 2-sigma coverage, NEES, and the largest error.

Each :class:`~dosoc_ros.evaluation.benchmark.Method` reports, besides its SOC, the standard
deviation its estimator gives for each sample (``soc_std``). The scores here set that band
against the error of the very run that was scored. DO-EKFRes has no covariance of its own;
its column scores the corrected SOC against the DO-EKF's standard deviation, the band the
nodes publish with it. MI-ELM has no covariance at all: its coverage and NEES are NaN, shown
as a dash.
"""

from __future__ import annotations

import math

import numpy as np

from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.evaluation import benchmark as bm

#: Per-sequence scores of :func:`sequence_scores`, by key (fractions, seconds, ratios).
SCORE_KEYS = ("coverage", "nees", "max_error", "time_to_2pct_s")


def spread(method: bm.Method, batch: SequenceBatch) -> np.ndarray | None:
    """The method's SOC standard deviation over ``batch``, or None when it reports none."""
    return None if method.soc_std is None else method.soc_std(batch)


def sequence_scores(methods: list[bm.Method], batch: SequenceBatch, scores: bm.Scores) -> dict:
    """Per method that ran: per-sequence coverage, NEES, largest error and time to within 2 %.

    The SOC is the one :func:`bm.evaluate` scored (``scores.soc``), so these columns belong
    to the same run as the RMSE beside them.
    """
    out = {}
    for method in methods:
        if method.name not in scores.soc:
            continue
        soc = scores.soc[method.name]
        std = spread(method, batch)
        out[method.name] = {
            "coverage": metrics.per_sequence_coverage(batch, soc, std),
            "nees": metrics.per_sequence_nees(batch, soc, std),
            "max_error": metrics.per_sequence_max_error(batch, soc),
            "time_to_2pct_s": metrics.per_sequence_time_to_within(batch, soc),
        }
    return out


def finite_or_none(value: float) -> float | None:
    """A float for JSON: None where it is NaN or infinite (no covariance; never settled)."""
    value = float(value)
    return value if math.isfinite(value) else None


def mean_or_nan(values: np.ndarray) -> float:
    """Mean over sequences; NaN if any is NaN (a method without a covariance), inf if any is inf."""
    values = np.asarray(values, dtype=np.float64)
    return float(values.mean()) if len(values) else math.nan


def summary_row(per_sequence: dict[str, np.ndarray]) -> dict:
    """Means over sequences, in report units (percent, ratio, seconds; None where undefined)."""
    return {
        "coverage_2sigma_pct": finite_or_none(100.0 * mean_or_nan(per_sequence["coverage"])),
        "nees_mean": finite_or_none(mean_or_nan(per_sequence["nees"])),
        "max_error_pct": finite_or_none(100.0 * mean_or_nan(per_sequence["max_error"])),
        "max_error_worst_pct": finite_or_none(100.0 * float(np.max(per_sequence["max_error"]))),
    }


def per_sequence_lists(per_sequence: dict[str, np.ndarray]) -> dict:
    """The per-sequence coverage, NEES and largest error, rounded, for the JSON report."""
    return {
        "per_sequence_coverage_pct": [_rounded(100.0 * v) for v in per_sequence["coverage"]],
        "per_sequence_nees": [_rounded(v) for v in per_sequence["nees"]],
        "per_sequence_max_error_pct": [_rounded(100.0 * v) for v in per_sequence["max_error"]],
    }


def _rounded(value: float) -> float | None:
    value = finite_or_none(value)
    return None if value is None else round(value, 6)


def uncertainty_table(methods: list[bm.Method], batch: SequenceBatch, scores: bm.Scores) -> dict:
    """Per method: mean coverage, NEES and largest error over the batch, and per sequence."""
    rows = sequence_scores(methods, batch, scores)
    return {name: {**summary_row(row), **per_sequence_lists(row)} for name, row in rows.items()}


def grouped_table(groups: dict[str, dict[str, dict[str, np.ndarray]]]) -> dict:
    """Per group (a NASA battery) and method the means, then the macro average over groups.

    A method enters the macro average only where every group has it, as in Table 3; the
    worst largest error of the macro row is the worst over the groups.
    """
    cells = {
        group: {name: {**summary_row(row), **per_sequence_lists(row)} for name, row in rows.items()}
        for group, rows in groups.items()
    }
    names = list(dict.fromkeys(n for rows in groups.values() for n in rows))
    macro = {}
    for name in names:
        if not all(name in rows for rows in groups.values()):
            continue
        per_group = [summary_row(groups[g][name]) for g in groups]
        macro[name] = {key: _macro(per_group, key) for key in per_group[0]}
    return {"cells": cells, "macro": macro}


def _macro(rows: list[dict], key: str) -> float | None:
    """The mean over groups, but the largest for a worst case; None if a group has no value."""
    values = [row[key] for row in rows]
    if any(v is None for v in values):
        return None
    return float(np.max(values) if key.endswith("_worst_pct") else np.mean(values))
