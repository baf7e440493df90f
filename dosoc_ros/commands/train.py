"""``dosoc train``: the offline fits the nodes load.

``train qr`` optimises the EKF noise covariances (DO-EKF, section 2.3.2) into a Q/R file;
``train residual`` trains the residual network (section 2.3.3) on the DO-EKF of a Q/R
file into one TorchScript model file.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from tqdm import tqdm

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.commands.arg_types import (
    fraction,
    non_negative_float,
    non_negative_int,
    open_fraction,
    positive_float,
    positive_int,
    probability,
)
from dosoc_ros.commands.train_calibrate import (
    add_calibrate_parser,
    calibrated,
    result_line,
    warn_if_uncalibrated,
)
from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.estimation.features import FEATURE_NAMES
from dosoc_ros.estimation.filter_config import (
    DEFAULT_P0,
    DEFAULT_P0_KNOWN_SOC,
    DEFAULT_SOC_BOUNDS,
    FilterConfig,
)
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.files import FileFormatError
from dosoc_ros.provenance import provenance
from dosoc_ros.training.counting_check import compare_with_counting
from dosoc_ros.training.datasets import TrainingData
from dosoc_ros.training.fit_quality import MIN_FIT_SAMPLES
from dosoc_ros.training.innovation_noise import GAINS, select_innovation_noise_gain
from dosoc_ros.training.mid_starts import mid_start_records
from dosoc_ros.training.optimise_qr import (
    GRAD_METHODS,
    INIT_METHODS,
    MIN_USEFUL_GAIN,
    AdamSettings,
    QrResult,
    optimise_qr,
)
from dosoc_ros.training.residual_settings import (
    ARCHITECTURES,
    BILSTM,
    MAX_VAL_WINDOWS,
    MAX_WINDOWS_PER_EPOCH,
    STREAMING_DEFAULTS,
    ResidualSettings,
    automatic_stride,
    windows_at_stride_1,
)
from dosoc_ros.training.validation_gate import MIN_WILCOXON_RECORDS, WILCOXON, gate_note, gate_problem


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
    qr.add_argument(
        "--soc-bounds",
        type=float,
        nargs=2,
        default=DEFAULT_SOC_BOUNDS,
        metavar=("LOW", "HIGH"),
        help="SOC clip bounds (default 0 1; the paper: 0.01 0.99)",
    )
    qr.add_argument(
        "--mid-starts",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="add N copies of every training and validation record cut at a random sample, with no "
        "SOC hint, so the fit is judged also on starts after a reset (default 0: off)",
    )
    qr.add_argument("--mid-start-seed", type=int, default=0, help="seed of the cuts (default 0)")
    qr.add_argument(
        "--load-noise",
        type=float,
        default=0.0,
        metavar="A",
        help="measurement variance r + (A (R0 + R1) I)^2: how uncertain the resistance is, as a fraction "
        "(default 0: the paper's constant r); written to the Q/R file",
    )
    qr.add_argument(
        "--voltage-error-v",
        type=non_negative_float,
        default=0.0,
        metavar="V",
        help="standard deviation of the cell model's own, persistent voltage error, considered in the "
        "filter's gain so a biased model cannot drag the SOC (default 0: the paper's EKF); written to "
        "the Q/R file",
    )
    qr.add_argument(
        "--p0-known-soc",
        type=positive_float,
        default=DEFAULT_P0_KNOWN_SOC,
        metavar="VAR",
        help="initial SOC variance of a start whose SOC is known, such as full after a CC-CV charge "
        f"(default {DEFAULT_P0_KNOWN_SOC:g}); written to the Q/R file",
    )
    qr.add_argument(
        "--resolution-gate-v",
        type=non_negative_float,
        default=0.0,
        metavar="V",
        help="no SOC correction while |dOCV/dSOC| sqrt(P_SOC) is below V volts: a known start stays the "
        "charge count until the voltage can resolve the SOC (default 0: the paper's EKF; not with "
        "hysteresis); written to the Q/R file",
    )
    qr.add_argument(
        "--innovation-noise-gain",
        type=gain_or_auto,
        default=0.0,
        metavar="A|auto",
        help="measurement variance at least A times the innovation's running mean square, so a model that "
        "misses the voltage is trusted less (default 0: the paper's constant r); auto: the best of "
        f"{', '.join(f'{g:g}' for g in GAINS)} on the validation records",
    )
    qr.add_argument("-o", "--output", required=True, help="Q/R YAML to write")
    qr.add_argument("--quiet", action="store_true")
    qr.set_defaults(func=run_qr)
    add_residual_parser(which)
    add_calibrate_parser(which)


def with_mid_starts(data: TrainingData, copies: int, seed: int) -> TrainingData:
    """``data`` with ``copies`` mid-run copies of each training and validation record."""
    if copies == 0:
        return data
    train = mid_start_records(data.train, copies, seed)
    val = mid_start_records(data.val, copies, seed + 1)
    print(
        f"dosoc train qr: note: {len(train)} training and {len(val)} validation records cut mid-run "
        f"(no SOC hint) added to {len(data.train)} and {len(data.val)}",
        file=sys.stderr,
    )
    return dataclasses.replace(data, train=data.train + train, val=data.val + val)


AUTO = "auto"


def gain_or_auto(text: str) -> float | str:
    """A non-negative innovation noise gain, or ``auto``."""
    return AUTO if text == AUTO else non_negative_float(text)


def innovation_line(scores: dict[float, float]) -> str:
    """Validation RMSE per innovation noise gain."""
    return "validation RMSE " + ", ".join(f"{g:g}: {100 * v:.4f} %" for g, v in scores.items())


def gain_line(result: QrResult) -> str:
    """The validation RMSE against theta0's, relative and absolute."""
    delta = 100 * (result.val_rmse - result.theta0_val_rmse)
    return (
        f"val RMSE {100 * result.val_rmse:.4f} % (theta0 {100 * result.theta0_val_rmse:.4f} %: "
        f"{100 * result.gain_over_theta0:.1f} % lower, {delta:+.4f} points)"
    )


def nothing_found_line(result: QrResult, init: str) -> str:
    """Why a fit that did not beat theta0 is not worth using, and what to try (``init``: the start
    the fit already took)."""
    options = (
        "more --epochs, or --mid-starts" if init == "grid" else "--init grid, more --epochs, or --mid-starts"
    )
    return (
        f"the fit lowers the validation RMSE by {100 * result.gain_over_theta0:.1f} % against theta0, "
        f"less than {100 * MIN_USEFUL_GAIN:g} % (best epoch {result.best_epoch} of {result.epochs}, theta "
        f"moved at most {result.theta_shift:.2f} in log space): the optimiser found nothing better than "
        "its start. Check the cell profile's voltage fit first (dosoc identify; a filter with a poor "
        f"model cannot be tuned), then try {options}"
    )


#: Fewest samples ``train qr`` fits on and scores with: fewer, and the noise it fits is the noise
#: of a handful of samples (the fit of a profile needs as many: ``fit_quality.MIN_FIT_SAMPLES``).
MIN_QR_SAMPLES = MIN_FIT_SAMPLES


def check_qr_samples(data: TrainingData) -> None:
    """Refuse training or validation records too short to fit noise covariances on."""
    for kind, records in (("training", data.train), ("validation", data.val)):
        n = sum(len(r.time_s) for r in records)
        if n < MIN_QR_SAMPLES:
            raise FileFormatError(
                f"train qr: the {kind} records hold {n} samples, fewer than the {MIN_QR_SAMPLES} a Q/R fit "
                "needs (its noise would be fitted to a handful of samples); give longer records"
            )


def run_qr(args: argparse.Namespace) -> int:
    profile = CellProfile.load(args.cell)
    data = training_data(args)
    check_qr_samples(data)
    data = with_mid_starts(data, args.mid_starts, args.mid_start_seed)
    try:
        config = FilterConfig(
            NoiseModel.paper_default(),
            tuple(args.soc_bounds),
            DEFAULT_P0,
            p0_known_soc=args.p0_known_soc,
            load_noise_rel=args.load_noise,
            voltage_error_v=args.voltage_error_v,
            resolution_gate_v=args.resolution_gate_v,
        )
    except ValueError as exc:
        raise FileFormatError(f"train qr: {exc}") from exc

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
    fitted = dataclasses.replace(config, noise=NoiseModel(result.theta))
    gain_note = {}
    if args.innovation_noise_gain == AUTO:
        gain, scores = select_innovation_noise_gain(profile, fitted, data.val)
        fitted = dataclasses.replace(fitted, innovation_noise_gain=gain)
        result = dataclasses.replace(result, val_rmse=scores[gain])  # the written file's figure
        gain_note = {"innovation_noise_gain_validation_rmse": {f"{g:g}": v for g, v in scores.items()}}
        print(f"dosoc train qr: innovation noise gain {gain:g} ({innovation_line(scores)})")
    else:
        fitted = dataclasses.replace(fitted, innovation_noise_gain=args.innovation_noise_gain)
    fitted, calibration = calibrated(profile, fitted, data.val)
    mid = {"mid_starts": args.mid_starts, "mid_start_seed": args.mid_start_seed} if args.mid_starts else {}
    fitted.save(
        args.output,
        provenance={
            "fitted_on": data.description,
            "cell_profile": str(args.cell),
            "grad": args.grad,
            "init": args.init,
            **mid,
            "n_train": len(data.train),
            "n_val": len(data.val),
            "validation_rmse": result.val_rmse,
            "training_rmse": result.train_rmse,
            "theta0_validation_rmse": result.theta0_val_rmse,
            "best_epoch": result.best_epoch,
            "epochs_run": result.epochs,
            "seconds": round(result.seconds, 2),
            **gain_note,
            "soc_std_calibration_fit": calibration.to_dict(),
            **provenance(),
        },
        header="DO-EKF noise covariances, written by dosoc train qr.",
    )
    print(
        f"dosoc train qr: {args.output}  {gain_line(result)}  "
        f"(best epoch {result.best_epoch}/{result.epochs}, {result.seconds:.1f} s)"
    )
    print(f"dosoc train qr: soc_std: {result_line(calibration)}")
    versus = compare_with_counting(profile, fitted, data.val)
    print(
        f"dosoc train qr: validation: the DO-EKF {100 * versus.filter_rmse:.4f} %, Coulomb counting from "
        f"the same starts {100 * versus.counting_rmse:.4f} % (the DO-EKF worse on {versus.filter_worse} "
        f"of {versus.records} records)"
    )
    if versus.counting_wins:
        print(
            "dosoc train qr: warning: counting from the validation records' starts does better than the "
            "fitted filter: its voltage corrections move the SOC by the cell model's error (a profile "
            "fitted at one temperature, or on another cell); refit the profile on records like these "
            "(dosoc identify), or give the filter less trust in the voltage (--resolution-gate-v, "
            "--innovation-noise-gain auto)",
            file=sys.stderr,
        )
    if result.found_nothing():
        print(f"dosoc train qr: warning: {nothing_found_line(result, args.init)}", file=sys.stderr)
    warn_if_uncalibrated(calibration, "dosoc train qr")
    return 0


def add_residual_parser(which: argparse._SubParsersAction) -> None:
    d = ResidualSettings()
    res = which.add_parser("residual", help="train the residual network on the DO-EKF (DO-EKFRes)")
    add_data_arguments(res)
    res.add_argument("--qr", required=True, help="Q/R YAML of the DO-EKF whose residual is learnt")
    res.add_argument("-o", "--output", required=True, help="TorchScript model file to write")
    streaming = STREAMING_DEFAULTS
    res.add_argument(
        "--arch",
        choices=ARCHITECTURES,
        default=BILSTM,
        help=f"network: the paper's windowed {BILSTM} (default), or a streaming gru or lstm that carries its "
        "state from sample to sample (O(1) per sample; trained on whole records)",
    )
    res.add_argument(
        "--hidden",
        type=positive_int,
        help=f"units per recurrent layer, per direction for {BILSTM} (default {d.hidden}; "
        f"streaming {streaming['hidden']})",
    )
    res.add_argument(
        "--epochs",
        type=positive_int,
        help=f"at most (default {d.max_epochs}; streaming {streaming['max_epochs']})",
    )
    res.add_argument(
        "--stride",
        type=positive_int,
        help=f"every S-th training window per epoch, random offset each epoch (default {d.stride}, more "
        f"where an epoch would exceed {MAX_WINDOWS_PER_EPOCH:,} windows and --batch-size is not given)",
    )
    res.add_argument(
        "--val-stride",
        type=positive_int,
        help=f"validation windows (default {d.val_stride}, more beyond {MAX_VAL_WINDOWS:,} windows)",
    )
    res.add_argument(
        "--batch-size",
        type=positive_int,
        help=f"windows per step (default {d.batch_size}); streaming: records per step "
        f"(default {streaming['batch_size']})",
    )
    res.add_argument(
        "--lr",
        type=positive_float,
        help=f"Adam learning rate (default {d.learning_rate}; streaming {streaming['learning_rate']})",
    )
    res.add_argument("--seed", type=int, default=d.seed, help=f"(default {d.seed})")
    res.add_argument(
        "--threads", type=positive_int, default=d.threads, help=f"torch threads (default {d.threads})"
    )
    res.add_argument(
        "--clip",
        type=open_fraction,
        default=d.clip,
        metavar="FRACTION",
        help="bound of the network's SOC correction, and of its training target (default "
        f"{d.clip:g}, the paper's): how far it may move the filter's SOC",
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
        help="validation gate: zero the network also unless a one-sided test that it lowers the error "
        f"gives p below this: Wilcoxon over records, or with fewer than {MIN_WILCOXON_RECORDS} records a "
        f"bootstrap over blocks of samples (default {d.max_val_p}; 1 disables the test)",
    )
    res.add_argument(
        "--val-block",
        type=positive_int,
        default=d.val_block,
        metavar="SAMPLES",
        help=f"validation gate with fewer than {MIN_WILCOXON_RECORDS} validation records: the size of the "
        f"blocks its bootstrap draws (default {d.val_block})",
    )
    res.add_argument(
        "--min-filter-soc-std",
        type=fraction,
        default=d.min_filter_soc_std,
        metavar="FRACTION",
        help="hold the correction at zero wherever the filter's own SOC standard deviation is below this "
        "(a known start, counted since); stored in the model file, used by every door and by the "
        f"validation gate (default {d.min_filter_soc_std}: never held)",
    )
    res.add_argument("--quiet", action="store_true", help="no progress bar")
    res.set_defaults(func=run_residual)


def residual_settings(args: argparse.Namespace, data: TrainingData) -> tuple[ResidualSettings, list[str]]:
    """The settings of a run, with the strides chosen for the data size where the user gave none,
    and a line for each choice made."""
    d = ResidualSettings.for_arch(args.arch)
    notes = []
    stride, val_stride, batch = args.stride, args.val_stride, args.batch_size
    if stride is None:
        stride = d.stride
        if batch is None and not d.streaming:
            n = windows_at_stride_1([len(r) for r in data.train], d.window)
            stride = automatic_stride(n, d.stride, MAX_WINDOWS_PER_EPOCH)
            if stride != d.stride:
                notes.append(f"stride {stride} (automatic: {n:,} training windows; --stride chooses)")
    if val_stride is None and d.streaming:
        val_stride = d.val_stride
    if val_stride is None:
        n = windows_at_stride_1([len(r) for r in data.val], d.window)
        val_stride = automatic_stride(n, d.val_stride, MAX_VAL_WINDOWS)
        if val_stride != d.val_stride:
            notes.append(f"validation stride {val_stride} (automatic: {n:,} windows; --val-stride chooses)")
    settings = ResidualSettings.for_arch(
        args.arch,
        hidden=d.hidden if args.hidden is None else args.hidden,
        max_epochs=d.max_epochs if args.epochs is None else args.epochs,
        stride=stride,
        val_stride=val_stride,
        batch_size=d.batch_size if batch is None else batch,
        learning_rate=d.learning_rate if args.lr is None else args.lr,
        seed=args.seed,
        threads=args.threads,
        voltage_offset_v=args.voltage_offset,
        clip=args.clip,
        features=tuple(args.features),
        min_val_gain=args.min_val_gain,
        max_val_p=args.max_val_p,
        val_block=args.val_block,
        min_filter_soc_std=args.min_filter_soc_std,
    )
    return settings, notes


def check_validation_gate(data: TrainingData, settings: ResidualSettings) -> str | None:
    """Refuse, before any training, validation data on which the gate could never keep a network;
    otherwise the line that says which test it uses, if not the Wilcoxon test over records."""
    lengths = [len(r) for r in data.val]
    problem = gate_problem(lengths, settings.val_block, settings.max_val_p)
    if problem is not None:
        raise FileFormatError(f"validation data: {problem}")
    return None if settings.max_val_p >= 1.0 else gate_note(lengths, settings.val_block)


def plan_line(plan: dict, settings: ResidualSettings) -> str:
    """The expected run time, printed before the first epoch."""
    if settings.streaming:
        return (
            f"dosoc train residual: {settings.arch}, {plan['records_per_epoch']:,} records "
            f"({plan['samples_per_epoch']:,} target samples) per epoch in {plan['batches_per_epoch']:,} "
            f"batches of {settings.batch_size} records, {plan['val_samples']:,} validation samples; one "
            f"batch takes {1000 * plan['batch_s']:.0f} ms, so about {_duration(plan['epoch_s'])} per epoch "
            f"and at most {_duration(plan['max_s'])} for {plan['max_epochs']} epochs"
        )
    return (
        f"dosoc train residual: {plan['windows_per_epoch']:,} windows per epoch (stride {settings.stride}, "
        f"{plan['batches_per_epoch']:,} batches of {settings.batch_size}) and {plan['val_windows']:,} "
        f"validation windows; one batch takes {1000 * plan['batch_s']:.0f} ms, so about "
        f"{_duration(plan['epoch_s'])} per epoch and at most {_duration(plan['max_s'])} for "
        f"{plan['max_epochs']} epochs (early stopping usually ends sooner)"
    )


def _duration(seconds: float) -> str:
    """Seconds in the unit a reader plans with."""
    if seconds < 10.0:
        return f"{seconds:.1f} s"
    if seconds < 90.0:
        return f"{seconds:.0f} s"
    if seconds < 5400.0:
        return f"{seconds / 60.0:.0f} min"
    return f"{seconds / 3600.0:.1f} h"


def run_residual(args: argparse.Namespace) -> int:
    from dosoc_ros.estimation.residual import save_residual  # torch only for this command
    from dosoc_ros.training.train_residual import apply_validation_gate, soc_report, train_residual

    profile = CellProfile.load(args.cell)
    config = FilterConfig.load(args.qr)
    data = training_data(args)
    settings, notes = residual_settings(args, data)
    gate_line = check_validation_gate(data, settings)
    for line in [*notes, *([gate_line] if gate_line else [])]:
        print(f"dosoc train residual: note: {line}", file=sys.stderr)
    bar = None if args.quiet else tqdm(total=settings.max_epochs, unit="epoch", desc="train residual")

    def progress(h: dict) -> None:
        bar.set_postfix(
            loss=f"{100 * h['train_rmse']:.3f}%",
            val=f"{100 * h['val_rmse']:.3f}%",
            best=f"{100 * h['best_val_rmse']:.3f}%",
            lr=f"{h['learning_rate']:.1e}",
        )
        bar.update(1)

    def announce(plan: dict) -> None:
        (tqdm.write if bar is not None else print)(plan_line(plan, settings), file=sys.stderr)

    try:
        result = train_residual(
            profile, config, data.train, data.val, settings, None if bar is None else progress, announce
        )
    except ValueError as exc:  # unusable records: too short for one window, no soc_true
        raise FileFormatError(f"training data: {exc}") from exc
    finally:
        if bar is not None:
            bar.close()

    def report_now() -> dict:
        return soc_report(profile, config, result.net, data.val, settings)

    report = report_now()
    gate = apply_validation_gate(result.net, report, settings.min_val_gain, settings.max_val_p)
    if not gate["kept"]:
        report = report_now()
    save_residual(
        args.output,
        result.net,
        min_filter_soc_std=settings.min_filter_soc_std,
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
            f"(needed {100 * gate['min_validation_gain']:.2f} %), {_consistency(gate)} "
            f"(needed < {gate['max_consistency_p']:g}): output layer zeroed, the model corrects nothing",
            file=sys.stderr,
        )
    return 0


def _consistency(gate: dict) -> str:
    """The gate's consistency test and its outcome, in words."""
    if gate["consistency_test"] == WILCOXON:
        return (
            f"Wilcoxon p {gate['consistency_p']:.3g} over {gate['n_records']} records "
            f"({gate['records_improved']} improved)"
        )
    return (
        f"bootstrap p {gate['consistency_p']:.3g} over {gate['n_blocks']} blocks of about "
        f"{gate['block_samples']} samples ({gate['blocks_improved']} improved)"
    )
