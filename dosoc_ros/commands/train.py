"""``dosoc train``: the offline fits the nodes load.

``train qr`` optimises the EKF noise covariances (DO-EKF, section 2.3.2) into a Q/R file;
``train residual`` trains the residual network (section 2.3.3) on the DO-EKF of a Q/R
file into one TorchScript model file.
"""

from __future__ import annotations

import argparse
import sys

from tqdm import tqdm

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.commands.arg_types import (
    fraction,
    non_negative_float,
    positive_float,
    positive_int,
    probability,
)
from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.estimation.features import FEATURE_NAMES
from dosoc_ros.estimation.filter_config import DEFAULT_P0, PAPER_SOC_BOUNDS, FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.files import FileFormatError
from dosoc_ros.provenance import provenance
from dosoc_ros.training.optimise_qr import GRAD_METHODS, INIT_METHODS, AdamSettings, optimise_qr
from dosoc_ros.training.residual_settings import ResidualSettings


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="offline training: optimised Q/R, residual network")
    which = p.add_subparsers(dest="what", required=True, metavar="WHAT")
    qr = which.add_parser("qr", help="optimise the EKF noise covariances (DO-EKF)")
    add_data_arguments(qr)
    qr.add_argument("--adaptive", action="store_true", help="6-parameter SOH-adaptive form (Appendix B.9.2)")
    qr.add_argument("--epochs", type=int, default=AdamSettings.max_epochs)
    qr.add_argument(
        "--grad", choices=GRAD_METHODS, default="fd", help="fd: forward differences (paper); exact: autograd"
    )
    qr.add_argument(
        "--init", choices=INIT_METHODS, default="theta0", help="theta0: paper's start; grid: best of a grid"
    )
    qr.add_argument("--soc-bounds", type=float, nargs=2, default=PAPER_SOC_BOUNDS, metavar=("LOW", "HIGH"))
    qr.add_argument("-o", "--output", required=True, help="Q/R YAML to write")
    qr.add_argument("--quiet", action="store_true")
    qr.set_defaults(func=run_qr)
    add_residual_parser(which)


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
        grad=args.grad,
        init=args.init,
        progress=progress,
    )
    fitted = FilterConfig(NoiseModel(result.theta), config.soc_bounds, config.p0)
    fitted.save(
        args.output,
        provenance={
            "fitted_on": data.description,
            "cell_profile": str(args.cell),
            "grad": args.grad,
            "init": args.init,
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


def add_residual_parser(which: argparse._SubParsersAction) -> None:
    d = ResidualSettings()
    res = which.add_parser("residual", help="train the residual network on the DO-EKF (DO-EKFRes)")
    add_data_arguments(res)
    res.add_argument("--qr", required=True, help="Q/R YAML of the DO-EKF whose residual is learnt")
    res.add_argument("-o", "--output", required=True, help="TorchScript model file to write")
    res.add_argument(
        "--epochs", type=positive_int, default=d.max_epochs, help=f"at most (default {d.max_epochs})"
    )
    res.add_argument(
        "--stride",
        type=positive_int,
        default=d.stride,
        help=f"every S-th training window per epoch, random offset each epoch (default {d.stride})",
    )
    res.add_argument(
        "--val-stride",
        type=positive_int,
        default=d.val_stride,
        help=f"validation windows (default {d.val_stride})",
    )
    res.add_argument(
        "--batch-size", type=positive_int, default=d.batch_size, help=f"(default {d.batch_size})"
    )
    res.add_argument(
        "--lr",
        type=positive_float,
        default=d.learning_rate,
        help=f"Adam learning rate (default {d.learning_rate})",
    )
    res.add_argument("--seed", type=int, default=d.seed, help=f"(default {d.seed})")
    res.add_argument(
        "--threads", type=positive_int, default=d.threads, help=f"torch threads (default {d.threads})"
    )
    res.add_argument(
        "--voltage-offset",
        type=non_negative_float,
        default=d.voltage_offset_v,
        metavar="VOLTS",
        help="augmentation: std of a random per-record offset of the measured voltage (default 0: off)",
    )
    res.add_argument(
        "--features",
        nargs="+",
        choices=FEATURE_NAMES,
        default=list(d.features),
        metavar="NAME",
        help="features the network uses (default: all 14); it still takes all of them. "
        f"Names: {', '.join(FEATURE_NAMES)}",
    )
    res.add_argument(
        "--min-val-gain",
        type=fraction,
        default=d.min_val_gain,
        metavar="FRACTION",
        help="validation gate: zero the network unless it lowers the validation SOC RMSE below the "
        f"DO-EKF's by this fraction (default {d.min_val_gain})",
    )
    res.add_argument(
        "--max-val-p",
        type=probability,
        default=d.max_val_p,
        metavar="P",
        help="validation gate: zero the network also unless a one-sided Wilcoxon test over the "
        f"validation records gives p below this (default {d.max_val_p}; 1 disables the test)",
    )
    res.add_argument("--quiet", action="store_true", help="no progress bar")
    res.set_defaults(func=run_residual)


def run_residual(args: argparse.Namespace) -> int:
    from dosoc_ros.estimation.residual import save_residual  # torch only for this command
    from dosoc_ros.training.train_residual import apply_validation_gate, soc_report, train_residual

    profile = CellProfile.load(args.cell)
    config = FilterConfig.load(args.qr)
    data = training_data(args)
    settings = ResidualSettings(
        max_epochs=args.epochs,
        stride=args.stride,
        val_stride=args.val_stride,
        batch_size=args.batch_size,
        learning_rate=args.lr,
        seed=args.seed,
        threads=args.threads,
        voltage_offset_v=args.voltage_offset,
        features=tuple(args.features),
        min_val_gain=args.min_val_gain,
        max_val_p=args.max_val_p,
    )
    bar = None if args.quiet else tqdm(total=settings.max_epochs, unit="epoch", desc="train residual")

    def progress(h: dict) -> None:
        bar.set_postfix(
            loss=f"{100 * h['train_rmse']:.3f}%",
            val=f"{100 * h['val_rmse']:.3f}%",
            best=f"{100 * h['best_val_rmse']:.3f}%",
            lr=f"{h['learning_rate']:.1e}",
        )
        bar.update(1)

    try:
        result = train_residual(
            profile, config, data.train, data.val, settings, None if bar is None else progress
        )
    except ValueError as exc:  # unusable records: too short for one window, no soc_true
        raise FileFormatError(f"training data: {exc}") from exc
    finally:
        if bar is not None:
            bar.close()
    report = soc_report(profile, config, result.net, data.val, settings.threads)
    gate = apply_validation_gate(result.net, report, settings.min_val_gain, settings.max_val_p)
    if not gate["kept"]:
        report = soc_report(profile, config, result.net, data.val, settings.threads)
    save_residual(
        args.output,
        result.net,
        training={
            **result.summary(settings),
            "validation_soc": report,
            "validation_gate": gate,
            "fitted_on": data.description,
            "n_train": len(data.train),
            "n_val": len(data.val),
            "cell_profile": str(args.cell),
            "qr_file": str(args.qr),
            "qr_theta": [float(x) for x in config.noise.theta],
            **provenance(),
        },
    )
    print(
        f"dosoc train residual: {args.output}  val residual RMSE {100 * result.val_rmse:.4f} % "
        f"(uncorrected {100 * result.val_rmse_uncorrected:.4f} %)  "
        f"val SOC RMSE DO-EKF {100 * report['do_ekf_rmse']:.4f} % -> DO-EKFRes "
        f"{100 * report['do_ekfres_rmse']:.4f} %  (best epoch {result.best_epoch}/{result.epochs}, "
        f"{result.seconds:.1f} s)"
    )
    if not gate["kept"]:
        print(
            f"dosoc train residual: validation gain {100 * gate['validation_gain']:.2f} % "
            f"(needed {100 * gate['min_validation_gain']:.2f} %), Wilcoxon p {gate['wilcoxon_p']:.3g} "
            f"(needed < {gate['max_wilcoxon_p']:g}): output layer zeroed, the model corrects nothing",
            file=sys.stderr,
        )
    return 0
