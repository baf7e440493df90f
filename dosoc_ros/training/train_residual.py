"""Training of the residual network (section 2.3.3): DO-EKF features in, SOC residual out.

The paper's recipe: Adam (lr 1e-4), at most 60 epochs, ReduceLROnPlateau on the validation
residual RMSE (patience 5, factor 0.5, floor 1e-5), early stopping after 15 epochs without
improvement, and the weights of the best validation epoch are kept.

What an epoch is, is this project's choice (the paper does not say): every ``stride``-th
causal window of each training record, starting at a fresh random offset per record and
epoch, so successive epochs see different windows and ``stride`` epochs cover all of them
once on average. Stride 1 is the plain every-window epoch. Validation always uses the same
fixed windows (every ``val_stride``-th of each validation record), so epochs compare.

A streaming network (``settings.arch`` "gru" or "lstm") trains on whole records instead
(:mod:`~dosoc_ros.training.train_streaming`); the schedule, early stopping, best-epoch
selection, validation gate and model file are the same.

Runs are deterministic for a given seed and thread count: one numpy Generator orders the
windows, ``torch.manual_seed`` initialises the weights, and deterministic algorithms are on.
"""

from __future__ import annotations

import contextlib
import copy
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.features import FEATURE_NAMES
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import Network, ResidualNet, corrector_for, fit_scaling, model_metadata
from dosoc_ros.estimation.residual_streaming import streaming_net
from dosoc_ros.training import train_streaming
from dosoc_ros.training.residual_settings import ResidualSettings
from dosoc_ros.training.validation_gate import (
    WILCOXON,
    BlockErrors,
    consistency_test_for,
    wilcoxon_less_p,
)
from dosoc_ros.training.windows import WindowSet

#: Windows per forward pass when evaluating (no gradients, so larger is fine).
EVAL_BATCH = 1024
#: Features that move one for one with an offset of the measured voltage (the EKF's
#: predicted voltage does not: it comes from the cell profile).
MEASURED_VOLTAGE_CHANNELS = [FEATURE_NAMES.index("voltage_v"), FEATURE_NAMES.index("innovation_v")]


@dataclass
class ResidualResult:
    """The best network (by validation residual RMSE) and the training history."""

    net: Network
    val_rmse: float
    val_rmse_uncorrected: float
    best_epoch: int
    epochs: int
    seconds: float
    n_train_windows: int
    n_val_windows: int
    history: list[dict] = field(default_factory=list)

    def summary(self, settings: ResidualSettings) -> dict:
        """What the model file records about its training."""
        return {
            "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(settings).items()},
            "validation_residual_rmse": self.val_rmse,
            "validation_residual_rmse_uncorrected": self.val_rmse_uncorrected,
            "best_epoch": self.best_epoch,
            "epochs_run": self.epochs,
            "seconds": round(self.seconds, 1),
            "train_windows_stride_1": self.n_train_windows,
            "val_windows": self.n_val_windows,
        }


@contextlib.contextmanager
def torch_settings(threads: int, seed: int) -> Iterator[None]:
    """Thread count, seed and deterministic algorithms for one run; restored afterwards."""
    old_threads = torch.get_num_threads()
    old_deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)
    try:
        yield
    finally:
        torch.set_num_threads(old_threads)
        torch.use_deterministic_algorithms(old_deterministic)


def new_network(samples: np.ndarray, settings: ResidualSettings) -> Network:
    """An untrained network of ``settings``, its feature scaling fitted on ``samples`` ``(..., 14)``.

    Call it inside :func:`torch_settings` for seeded weights.
    """
    sizes = {
        "window": settings.window,
        "clip": settings.clip,
        "hidden": settings.hidden,
        "layers": settings.layers,
        "head": settings.head,
        "used_features": settings.features,
    }
    if settings.streaming:
        return streaming_net(settings.arch, *fit_scaling(samples), **sizes)
    return ResidualNet(*fit_scaling(samples), **sizes)


def train_residual(
    profile: CellProfile,
    config: FilterConfig,
    train: list[Record],
    val: list[Record],
    settings: ResidualSettings | None = None,
    progress: Callable[[dict], None] | None = None,
    on_start: Callable[[dict], None] | None = None,
) -> ResidualResult:
    """Fit the residual network on ``train`` windows, selecting by residual RMSE on ``val``.

    ``on_start`` gets :func:`training_plan` before the first epoch (what an epoch holds and how
    long the run may take); timing it leaves the training and its result unchanged.
    """
    settings = settings or ResidualSettings()
    start = time.perf_counter()
    train_set = _window_set(train, "training", profile, config, settings)
    val_set = _window_set(val, "validation", profile, config, settings)
    val_seq, val_end = val_set.ends(settings.val_stride)
    with torch_settings(settings.threads, settings.seed):
        net = new_network(train_set.samples(), settings)
        if on_start is not None:
            on_start(
                train_streaming.plan(net, train_set, val_set, settings)
                if settings.streaming
                else training_plan(net, train_set, len(val_seq), settings)
            )
        optimiser = torch.optim.Adam(net.parameters(), lr=settings.learning_rate)
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
            optimiser,
            mode="min",
            factor=settings.plateau_factor,
            patience=settings.plateau_patience,
            min_lr=settings.min_learning_rate,
        )
        rng = np.random.default_rng(settings.seed)
        best = (np.inf, 0, copy.deepcopy(net.state_dict()))
        history: list[dict] = []
        epoch = 0
        for epoch in range(1, settings.max_epochs + 1):
            if settings.streaming:
                loss = train_streaming.train_epoch(
                    net, optimiser, train_set, rng, settings, MEASURED_VOLTAGE_CHANNELS
                )
                val_rmse = train_streaming.evaluate(net, val_set)
            else:
                loss = _train_epoch(net, optimiser, train_set, rng, settings)
                val_rmse = evaluate(net, val_set, val_seq, val_end)
            scheduler.step(val_rmse)
            if val_rmse < best[0]:
                best = (val_rmse, epoch, copy.deepcopy(net.state_dict()))
            history.append(
                {
                    "epoch": epoch,
                    "train_rmse": loss,
                    "val_rmse": val_rmse,
                    "best_val_rmse": best[0],
                    "learning_rate": optimiser.param_groups[0]["lr"],
                    "seconds": time.perf_counter() - start,
                }
            )
            if progress is not None:
                progress(history[-1])
            if epoch - best[1] >= settings.patience:
                break
        net.load_state_dict(best[2])
    net.eval()
    return ResidualResult(
        net=net,
        val_rmse=float(best[0]),
        val_rmse_uncorrected=_uncorrected_rmse(val_set, val_seq, val_end, settings),
        best_epoch=best[1],
        epochs=epoch,
        seconds=time.perf_counter() - start,
        n_train_windows=train_set.n_windows,
        n_val_windows=train_streaming.n_due(val_set) if settings.streaming else len(val_seq),
        history=history,
    )


def _uncorrected_rmse(data: WindowSet, seq: np.ndarray, end: np.ndarray, settings: ResidualSettings) -> float:
    """Validation residual RMSE of no correction, over the samples the validation figure uses."""
    target = data.target[data.due()] if settings.streaming else data.target[seq, end]
    return float(np.sqrt(np.mean(target**2)))


#: Timed training steps of :func:`training_plan` (after one untimed warm-up step).
PLAN_STEPS = 2


def training_plan(net: ResidualNet, train: WindowSet, n_val_windows: int, settings: ResidualSettings) -> dict:
    """Windows and batches per epoch, and the run time extrapolated from timing training steps on a
    copy of ``net`` (the network itself, its optimiser and the random streams are not touched)."""
    seq, end = train.ends(settings.stride)
    n_batch = min(settings.batch_size, len(seq))
    probe = copy.deepcopy(net).train()
    optimiser = torch.optim.Adam(probe.parameters(), lr=settings.learning_rate)
    x, y = (torch.from_numpy(a) for a in train.gather(seq[:n_batch], end[:n_batch]))
    times = []
    for _ in range(1 + PLAN_STEPS):
        start = time.perf_counter()
        optimiser.zero_grad(set_to_none=True)
        torch.mean((probe(x) - y) ** 2).backward()
        optimiser.step()
        times.append(time.perf_counter() - start)
    batch_s = float(np.median(times[1:]))
    probe.eval()
    with torch.inference_mode():
        start = time.perf_counter()
        probe(x)
        eval_per_window_s = (time.perf_counter() - start) / n_batch
    epoch_s = batch_s * len(seq) / n_batch + eval_per_window_s * n_val_windows
    return {
        "windows_per_epoch": len(seq),
        "batches_per_epoch": -(-len(seq) // settings.batch_size),
        "val_windows": n_val_windows,
        "batch_s": batch_s,
        "epoch_s": epoch_s,
        "max_epochs": settings.max_epochs,
        "max_s": epoch_s * settings.max_epochs,
    }


def _window_set(
    records: list[Record], name: str, profile: CellProfile, config: FilterConfig, settings: ResidualSettings
) -> WindowSet:
    if not records:
        raise ValueError(f"train_residual: no {name} records")
    windows = WindowSet.from_records(records, profile, config, settings.window, settings.clip)
    if windows.n_windows == 0:
        raise ValueError(
            f"train_residual: no {name} record has the {settings.window} samples one window needs "
            f"(longest has {int(windows.length.max())})"
        )
    return windows


def _train_epoch(
    net: ResidualNet,
    optimiser: torch.optim.Optimizer,
    data: WindowSet,
    rng: np.random.Generator,
    settings: ResidualSettings,
) -> float:
    """One pass over this epoch's windows in random order; returns the training RMSE."""
    net.train()
    seq, end = data.ends(settings.stride, rng)
    order = rng.permutation(len(seq))
    offsets_v = rng.normal(0.0, settings.voltage_offset_v, len(data.length)).astype(np.float32)
    total, count = 0.0, 0
    for start in range(0, len(order), settings.batch_size):
        pick = order[start : start + settings.batch_size]
        x, y = data.gather(seq[pick], end[pick])
        if settings.voltage_offset_v > 0.0:
            x[..., MEASURED_VOLTAGE_CHANNELS] += offsets_v[seq[pick], None, None]
        optimiser.zero_grad(set_to_none=True)
        loss = torch.mean((net(torch.from_numpy(x)) - torch.from_numpy(y)) ** 2)
        loss.backward()
        optimiser.step()
        total += float(loss.detach()) * len(pick)
        count += len(pick)
    return float(np.sqrt(total / count))


def evaluate(net: ResidualNet, data: WindowSet, seq: np.ndarray, end: np.ndarray) -> float:
    """Residual RMSE of ``net`` on the given windows (the early-stopping criterion)."""
    net.eval()
    sq = 0.0
    with torch.inference_mode():
        for start in range(0, len(seq), EVAL_BATCH):
            x, y = data.gather(seq[start : start + EVAL_BATCH], end[start : start + EVAL_BATCH])
            sq += float(torch.sum((net(torch.from_numpy(x)) - torch.from_numpy(y)) ** 2))
    return float(np.sqrt(sq / len(seq)))


def apply_validation_gate(net: Network, report: dict, min_gain: float, max_p: float) -> dict:
    """Zero ``net``'s output unless it beat the DO-EKF on validation, by ``min_gain`` (relative)
    in mean per-record RMSE and consistently (p < ``max_p`` from the report's consistency test:
    a one-sided Wilcoxon over records, or with few records a bootstrap over blocks of samples,
    :mod:`~dosoc_ros.training.validation_gate`).

    ``report`` is :func:`soc_report` on the validation records. Returns what was decided, for
    the model file.
    """
    do_ekf, corrected = report["do_ekf_rmse"], report["do_ekfres_rmse"]
    gain = 1.0 - corrected / do_ekf if do_ekf > 0.0 else 0.0
    test = report.get("consistency_test", WILCOXON)
    p = report.get("consistency_p", report["wilcoxon_p"])
    kept = gain >= min_gain and p < max_p
    if not kept:
        net.silence()
    decision = {
        "validation_gain": gain,
        "min_validation_gain": min_gain,
        "wilcoxon_p": report["wilcoxon_p"],
        "max_wilcoxon_p": max_p,
        "records_improved": report["records_improved"],
        "n_records": report["n_records"],
        "consistency_test": test,
        "consistency_p": p,
        "max_consistency_p": max_p,
        "kept": kept,
    }
    for key in ("n_blocks", "blocks_improved", "block_samples"):
        if key in report:
            decision[key] = report[key]
    return decision


def soc_report(
    profile: CellProfile,
    config: FilterConfig,
    net: Network,
    records: list[Record],
    settings: ResidualSettings | None = None,
) -> dict:
    """Mean per-record SOC RMSE of the DO-EKF and of DO-EKFRes with ``net``, through the pipeline
    (the correction held as ``settings.min_filter_soc_std`` says), with how many records the
    correction improves, the one-sided Wilcoxon p that it does, and the gate's consistency test
    for this many records (with few, a bootstrap over blocks of ``settings.val_block`` samples,
    seeded by ``settings.seed``)."""
    settings = settings or ResidualSettings()
    block_samples, seed = settings.val_block, settings.seed
    batch = SequenceBatch.from_records(records)
    metadata = model_metadata(net, min_filter_soc_std=settings.min_filter_soc_std)
    corrector = corrector_for(net.eval(), metadata, threads=settings.threads)
    out = Pipeline(profile, config, corrector).run(batch)
    do_ekf = metrics.per_sequence(batch, out.ekf.soc)
    corrected = metrics.per_sequence(batch, out.soc)
    report = {
        "do_ekf_rmse": float(do_ekf.mean()),
        "do_ekfres_rmse": float(corrected.mean()),
        "n_records": len(records),
        "records_improved": int(np.sum(corrected < do_ekf)),
        "wilcoxon_p": wilcoxon_less_p(corrected, do_ekf),
        "consistency_test": consistency_test_for(len(records)),
    }
    if report["consistency_test"] == WILCOXON:
        return {**report, "consistency_p": report["wilcoxon_p"]}
    truth = batch.unpad(batch.soc_true)
    blocks = BlockErrors.from_errors(
        [e - t for e, t in zip(batch.unpad(out.soc), truth, strict=True)],
        [e - t for e, t in zip(batch.unpad(out.ekf.soc), truth, strict=True)],
        block_samples,
    )
    return {
        **report,
        "consistency_p": blocks.bootstrap_p(np.random.default_rng(seed)),
        "n_blocks": blocks.n_blocks,
        "blocks_improved": blocks.improved(),
        "block_samples": block_samples,
    }
