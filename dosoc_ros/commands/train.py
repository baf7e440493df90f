"""``dosoc train qr``: DO-EKF covariance optimisation (section 2.3.2), written as a Q/R file."""

from __future__ import annotations

import argparse
import sys

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.estimation.ekf import DEFAULT_P0, PAPER_SOC_BOUNDS
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.provenance import provenance
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="offline training: optimised Q/R")
    which = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    qr = which.add_parser("qr", help="optimise the EKF noise covariances (DO-EKF)")
    add_data_arguments(qr)
    qr.add_argument("--adaptive", action="store_true", help="6-parameter SOH-adaptive form (Appendix B.9.2)")
    qr.add_argument("--epochs", type=int, default=AdamSettings.max_epochs)
    qr.add_argument("--soc-bounds", type=float, nargs=2, default=PAPER_SOC_BOUNDS, metavar=("LOW", "HIGH"))
    qr.add_argument("-o", "--output", required=True, help="Q/R YAML to write")
    qr.add_argument("--quiet", action="store_true")
    qr.set_defaults(func=run_qr)


def run_qr(args: argparse.Namespace) -> int:
    profile = CellProfile.load(args.cell)
    data = training_data(args)
    config = FilterConfig(NoiseModel.paper_default(), tuple(args.soc_bounds), DEFAULT_P0)

    def progress(h: dict) -> None:
        if not args.quiet and (h["epoch"] % 10 == 0 or h["epoch"] == 1):
            print(
                f"epoch {h['epoch']:4d}  train RMSE {100 * h['train_rmse']:.4f} %  "
                f"val RMSE {100 * h['val_rmse']:.4f} %",
                file=sys.stderr,
            )

    result = optimise_qr(
        profile,
        data.train,
        data.val,
        adaptive=args.adaptive,
        config=config,
        settings=AdamSettings(max_epochs=args.epochs),
        progress=progress,
    )
    fitted = FilterConfig(NoiseModel(result.theta), config.soc_bounds, config.p0)
    fitted.save(
        args.output,
        provenance={
            "fitted_on": data.description,
            "cell_profile": str(args.cell),
            "n_train": len(data.train),
            "n_val": len(data.val),
            "validation_rmse": result.val_rmse,
            "training_rmse": result.train_rmse,
            "best_epoch": result.best_epoch,
            "epochs_run": result.epochs,
            "seconds": round(result.seconds, 2),
            **provenance(),
        },
        header="DO-EKF noise covariances, written by dosoc train qr.",
    )
    print(
        f"dosoc train qr: {args.output}  val RMSE {100 * result.val_rmse:.4f} %  "
        f"(best epoch {result.best_epoch}/{result.epochs}, {result.seconds:.1f} s)"
    )
    return 0
