"""The flat-OCV family with hysteresis, scored: SOC from starts with no hint, with and without the model.

The held-out drive records of :mod:`dosoc_ros.data.flat_ocv` (a seed no fit saw) run through
the shipped ``params/flat_ocv`` files as ``dosoc estimate`` runs them (the same pipeline), from
two starts: FULL (the record's first sample, at rest, SOC from the OCV) and MID (from 20 % of
the rows, often at rest on the plateau, no SOC hint). Beside the DO-EKF with the identified
hysteresis model: the same recipe identified without hysteresis, Coulomb counting from the same
OCV start, and the DO-EKF on the true cell (what the data allow at best). ``scripts/flat_ocv.py``
writes the report.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import flat_ocv
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.paths import params_dir

FOLDER = params_dir() / "flat_ocv"
TARGET_MID_RMSE_PCT = 2.0
COMMAND = "python scripts/flat_ocv.py"


def methods() -> dict[str, Pipeline]:
    """The estimators compared, each a pipeline as `dosoc estimate` builds it."""
    cell, qr = CellProfile.load(FOLDER / "cell.yaml"), FilterConfig.load(FOLDER / "qr.yaml")
    plain = CellProfile.load(FOLDER / "cell_no_hysteresis.yaml")
    plain_qr = FilterConfig.load(FOLDER / "qr_no_hysteresis.yaml")
    return {
        "DO-EKF, hysteresis model": Pipeline(cell, qr),
        "DO-EKF, no hysteresis model": Pipeline(plain, plain_qr),
        "Coulomb counting, same start": Pipeline(cell, qr, estimator="coulomb"),
        "DO-EKF on the true cell": Pipeline(flat_ocv.reference_profile(), qr),
    }


def evaluate(start: str) -> dict[str, dict]:
    """Per-record RMSE, MAE, largest error, time to within 2 % and 2-sigma coverage for every method."""
    batch = SequenceBatch.from_records(flat_ocv.test_set(start))
    rows = {}
    for name, pipeline in methods().items():
        out = pipeline.run(batch)
        soc = out.soc
        rows[name] = {
            "coverage_2sigma_pct": (
                100 * metrics.per_sequence_coverage(batch, soc, out.ekf.soc_std)
            ).tolist(),
            "rmse_pct": (100 * metrics.per_sequence(batch, soc)).tolist(),
            "mae_pct": (100 * metrics.per_sequence(batch, soc, "mae")).tolist(),
            "max_error_pct": (100 * metrics.per_sequence_max_error(batch, soc)).tolist(),
            "time_to_2pct_s": metrics.per_sequence_time_to_within(batch, soc, 0.02).tolist(),
        }
    return rows


def markdown(results: dict[str, dict[str, dict]]) -> str:
    """The report: one table per start, means and medians over the held-out records."""
    lines = [
        "# Flat-OCV family with hysteresis",
        "",
        f"Written by `{COMMAND}`: {flat_ocv.N_TEST} held-out drive records (seed {flat_ocv.TEST_SEED}; "
        f"the fits used seed {flat_ocv.DEFAULT_SEED} only), the files of params/flat_ocv.",
        "",
    ]
    for start, rows in results.items():
        lines += [
            f"## {start.upper()} start",
            "",
            "| method | mean RMSE (%) | worst RMSE (%) | mean MAE (%) | mean max error (%) "
            "| median time to 2 % (s) | never within 2 % | 2σ coverage (%) |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name, row in rows.items():
            t2 = np.array(row["time_to_2pct_s"])
            lines.append(
                f"| {name} | {np.mean(row['rmse_pct']):.2f} | {np.max(row['rmse_pct']):.2f} | "
                f"{np.mean(row['mae_pct']):.2f} | {np.mean(row['max_error_pct']):.2f} | "
                f"{np.median(t2):.0f} | {int(np.sum(~np.isfinite(t2)))} of {t2.size} | "
                f"{np.nanmean(row['coverage_2sigma_pct']):.1f} |"
            )
        lines.append("")
    mid = np.mean(results["mid"]["DO-EKF, hysteresis model"]["rmse_pct"])
    verdict = "pass" if mid <= TARGET_MID_RMSE_PCT else "miss"
    floor = np.mean(results["mid"]["DO-EKF on the true cell"]["rmse_pct"])
    lines += [
        f"Target (issue 9): MID mean RMSE at most {TARGET_MID_RMSE_PCT:.1f} % with the hysteresis model: "
        f"{mid:.2f} %, {verdict}.",
        "",
        f"The same filter on the true cell does {floor:.2f} %: a MID start on the plateau (half of them "
        "land in a rest) cannot tell where between the branches the cell sits, so the OCV read means an SOC "
        "anywhere within about half-gap / slope (12 mV at 0.7 mV per %) until enough charge has moved "
        "to set the hysteresis state. The limit there is the data, not the fit.",
    ]
    return "\n".join(lines) + "\n"
