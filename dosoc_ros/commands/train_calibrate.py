"""``dosoc train calibrate``: fit a Q/R file's published ``soc_std`` on validation records.

The estimate does not change; only the standard deviation the estimator reports, so that
about 95 % of the truth lies within two of them (:mod:`dosoc_ros.training.std_calibration_fit`).
``dosoc train qr`` ends with the same step; this command calibrates an existing file.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.commands.arg_types import non_negative_int
from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.data.records import Record
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.files import load_yaml_mapping
from dosoc_ros.provenance import provenance
from dosoc_ros.training.mid_starts import mid_start_records
from dosoc_ros.training.std_calibration_fit import (
    CHOICES,
    COVERAGE_TOLERANCE,
    SHARPEST,
    TARGET_COVERAGE,
    WORST_RECORD,
    CalibrationResult,
    fit_std_calibration,
)


def add_calibrate_parser(which: argparse._SubParsersAction) -> None:
    cal = which.add_parser(
        "calibrate", help="fit the published SOC standard deviation of a Q/R file on validation records"
    )
    add_data_arguments(cal)
    cal.add_argument("--qr", required=True, help="Q/R YAML whose soc_std is calibrated")
    cal.add_argument(
        "--mid-starts",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="add N mid-run copies (no SOC hint) of every validation record (default 0)",
    )
    cal.add_argument("--mid-start-seed", type=int, default=1, help="seed of the cuts (default 1)")
    cal.add_argument(
        "--include-train",
        action="store_true",
        help="calibrate on the training records too: more loads and temperatures than a small "
        "validation set shows (the calibration has four numbers, so fitting them in-sample costs little)",
    )
    cal.add_argument(
        "--choose",
        choices=CHOICES,
        default=SHARPEST,
        help="among the bands whose mean coverage is within the tolerance of the target: the "
        f"sharpest ({SHARPEST}, default), or the one whose worst-covered record is covered best "
        f"({WORST_RECORD}: for records whose model error differs, e.g. across temperatures)",
    )
    cal.add_argument("-o", "--output", required=True, help="Q/R YAML to write (may be --qr itself)")
    cal.set_defaults(func=run_calibrate)


def calibrated(
    profile: CellProfile, config: FilterConfig, records: list[Record], choice: str = SHARPEST
) -> tuple[FilterConfig, CalibrationResult]:
    """``config`` with its ``soc_std`` calibrated on ``records``, and what the fit found."""
    result = fit_std_calibration(profile, config, records, choice)
    return dataclasses.replace(config, std_calibration=result.calibration), result


def result_line(result: CalibrationResult) -> str:
    """Coverage and NEES before and after, and the chosen calibration."""
    cal = result.calibration
    return (
        f"2-sigma coverage on {result.n_records} calibration records {100 * result.before.coverage:.1f} % "
        f"-> {100 * result.after.coverage:.1f} % (worst record {100 * result.before.worst_coverage:.1f} -> "
        f"{100 * result.after.worst_coverage:.1f} %; "
        f"NEES {result.before.nees:.3g} -> {result.after.nees:.3g}); "
        f"white_scale {cal.white_scale:g}, voltage_error_v {cal.voltage_error_v:g}, "
        f"innovation_weight {cal.innovation_weight:g}, capacity_error_rel {cal.capacity_error_rel:g}"
    )


def warn_if_uncalibrated(result: CalibrationResult, command: str) -> None:
    """Say so when no calibration in the grid reaches the target on the validation records."""
    if not result.calibrated:
        print(
            f"{command}: warning: no calibration brings the validation coverage within "
            f"{100 * COVERAGE_TOLERANCE:g} points of {100 * TARGET_COVERAGE:g} % (best "
            f"{100 * result.after.coverage:.1f} %): the model errs in ways the band cannot follow; "
            "check the profile's fit per temperature (dosoc identify)",
            file=sys.stderr,
        )


def run_calibrate(args: argparse.Namespace) -> int:
    profile = CellProfile.load(args.cell)
    config = FilterConfig.load(args.qr)
    data = training_data(args)
    chosen = data.train + data.val if args.include_train else data.val
    records = chosen + mid_start_records(chosen, args.mid_starts, args.mid_start_seed)
    fitted, result = calibrated(profile, config, records, args.choose)
    kept = {k: v for k, v in load_yaml_mapping(args.qr, "Q/R file").items() if k not in config.to_dict()}
    fitted.save(
        args.output,
        provenance={
            **kept,
            "soc_std_calibration_fit": {
                **result.to_dict(),
                "records": data.description,
                "mid_starts": args.mid_starts,
                "include_train": args.include_train,
                **provenance(),
            },
        },
        header="DO-EKF noise covariances, written by dosoc train qr; soc_std by dosoc train calibrate.",
    )
    print(f"dosoc train calibrate: {args.output}  {result_line(result)}")
    warn_if_uncalibrated(result, "dosoc train calibrate")
    return 0
