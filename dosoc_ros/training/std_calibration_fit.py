"""Fit the published SOC standard deviation on validation records (``dosoc train calibrate``).

The filter runs once over the records with its own gains; its covariance ``P00``, the
sensitivities ``gb0, gq0`` and the innovation's mean square are recorded at every sample.
The published variance is linear in the four calibration numbers
(:class:`~dosoc_ros.estimation.std_calibration.StdCalibration`), so a grid over them costs a
few array operations per point and no further filter run. The choice: among the bands whose
mean per-record 2-sigma coverage lies within :data:`COVERAGE_TOLERANCE` of
:data:`TARGET_COVERAGE`, the sharpest (smallest mean standard deviation; :data:`SHARPEST`), or
the one whose worst record is covered best (:data:`WORST_RECORD`: a mean can hide records whose
band never holds the truth, typically those at the temperatures the model fits worst); else the
point closest to the target.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.std_calibration import StdCalibration

#: Share of samples the 2-sigma band should hold (a Gaussian's 95.4 %).
TARGET_COVERAGE = 0.95
#: A calibration whose validation coverage is this close to the target counts as calibrated.
COVERAGE_TOLERANCE = 0.02
WHITE_SCALES = (1.0 / 64.0, 1.0 / 16.0, 0.25, 1.0, 4.0)
VOLTAGE_ERRORS_V = (0.0, 0.005, 0.01, 0.02, 0.04, 0.08)
INNOVATION_WEIGHTS = (0.0, 0.5, 1.0, 2.0, 4.0)
CAPACITY_ERRORS = (0.0, 0.0025, 0.005, 0.01, 0.02, 0.04)
#: Choices among the bands within the tolerance: the sharpest, or the best-covered worst record.
SHARPEST, WORST_RECORD = "sharpest", "worst-record"
CHOICES = (SHARPEST, WORST_RECORD)


@dataclass(frozen=True)
class CalibrationTerms:
    """Per sample of the validation records: the squared error and the four variance terms."""

    error2: np.ndarray
    terms: np.ndarray  # (4, n_sequences, n_steps): P00, gb0^2, <innov^2> gb0^2, gq0^2
    mask: np.ndarray

    def variance(self, weights: np.ndarray) -> np.ndarray:
        return np.tensordot(weights, self.terms, axes=1)


@dataclass(frozen=True)
class CalibrationScore:
    """Mean per-record 2-sigma coverage, NEES and standard deviation of one calibration, and the
    coverage of its worst-covered record."""

    coverage: float
    nees: float
    mean_std: float
    worst_coverage: float

    def to_dict(self) -> dict:
        return {
            "coverage_2sigma": self.coverage,
            "nees": self.nees,
            "mean_soc_std": self.mean_std,
            "worst_record_coverage_2sigma": self.worst_coverage,
        }


@dataclass(frozen=True)
class CalibrationResult:
    calibration: StdCalibration
    before: CalibrationScore
    after: CalibrationScore
    n_records: int
    choice: str = SHARPEST

    @property
    def calibrated(self) -> bool:
        return abs(self.after.coverage - TARGET_COVERAGE) <= COVERAGE_TOLERANCE

    def to_dict(self) -> dict:
        return {
            "n_records": self.n_records,
            "target_coverage_2sigma": TARGET_COVERAGE,
            "choice": self.choice,
            "before": self.before.to_dict(),
            "after": self.after.to_dict(),
        }


def calibration_terms(profile: CellProfile, config: FilterConfig, records: list[Record]) -> CalibrationTerms:
    """Run the filter of ``config`` over ``records`` (need ``soc_true``) and keep what calibration needs."""
    missing = [r.name for r in records if r.soc_true is None]
    if not records or missing:
        raise ValueError(f"calibration needs records with soc_true (missing on {missing[:5] or 'all'})")
    batch = SequenceBatch.from_records(records).forecast(profile)
    window = config.std_calibration.innovation_window_s
    ekf = BatchEkf.from_config(
        profile, dataclasses.replace(config, std_calibration=StdCalibration(innovation_window_s=window))
    )
    soc, terms = [], []
    for out in estimator.iterate(ekf, batch):
        s = ekf.state
        gb2 = s.gb0 * s.gb0
        soc.append(out.soc)
        terms.append((s.p00, gb2, s.innov_ms_v2 * gb2, s.gq0 * s.gq0))
    error = np.stack(soc, axis=1) - batch.soc_true
    stacked = np.stack([np.stack([t[i] for t in terms], axis=1) for i in range(4)])
    return CalibrationTerms(error * error, stacked, batch.mask)


def score(terms: CalibrationTerms, weights: np.ndarray) -> CalibrationScore:
    """Coverage, NEES and mean standard deviation, each averaged per record, then over records."""
    var = np.maximum(terms.variance(weights), 1e-18)
    n = terms.mask.sum(axis=1)
    inside = ((terms.error2 <= 4.0 * var) & terms.mask).sum(axis=1) / n
    nees = np.where(terms.mask, terms.error2 / var, 0.0).sum(axis=1) / n
    std = np.where(terms.mask, np.sqrt(var), 0.0).sum(axis=1) / n
    return CalibrationScore(float(inside.mean()), float(nees.mean()), float(std.mean()), float(inside.min()))


def _weights(white: float, volt: float, innov: float, capacity: float) -> np.ndarray:
    return np.array([white, volt * volt, innov, capacity * capacity])


def fit_std_calibration(
    profile: CellProfile, config: FilterConfig, records: list[Record], choice: str = SHARPEST
) -> CalibrationResult:
    """The calibration of ``config``'s filter that makes its 2-sigma band hold about 95 % on
    ``records``, chosen among those that do as ``choice`` says (:data:`CHOICES`)."""
    if choice not in CHOICES:
        raise ValueError(f"calibration choice must be one of {', '.join(CHOICES)}, got {choice!r}")
    terms = calibration_terms(profile, config, records)
    grid = list(itertools.product(WHITE_SCALES, VOLTAGE_ERRORS_V, INNOVATION_WEIGHTS, CAPACITY_ERRORS))
    scores = [score(terms, _weights(*point)) for point in grid]
    gaps = np.array([abs(s.coverage - TARGET_COVERAGE) for s in scores])
    ok = np.flatnonzero(gaps <= COVERAGE_TOLERANCE)
    best = int(np.argmin(gaps)) if not ok.size else _chosen([scores[i] for i in ok], ok, choice)
    white, volt, innov, capacity = grid[best]
    calibration = StdCalibration(
        white, volt, innov, capacity, innovation_window_s=config.std_calibration.innovation_window_s
    )
    before = score(terms, _weights(1.0, config.voltage_error_v, 0.0, 0.0))
    return CalibrationResult(calibration, before, scores[best], len(records), choice)


def _chosen(scores: list[CalibrationScore], index: np.ndarray, choice: str) -> int:
    """The grid index of the chosen band among ``scores`` (those within the tolerance); ties in
    the worst record's coverage go to the sharper band."""
    if choice == SHARPEST:
        return int(index[np.argmin([s.mean_std for s in scores])])
    return int(index[min(range(len(scores)), key=lambda i: (-scores[i].worst_coverage, scores[i].mean_std))])
