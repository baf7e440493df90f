"""The epochs of a streaming residual network: whole records, the state carried from their start.

A streaming network is deployed from a zero state at the start of each record, so it is
trained the same way: each mini-batch holds ``batch_size`` whole records in random order, the
network runs over all their samples, and the loss is the mean squared residual error over the
samples from the ``window``-th on (the samples the windowed network's windows end at). The
validation figure is the residual RMSE over every such sample of the validation records.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch

from dosoc_ros.estimation.residual_streaming import StreamingNet
from dosoc_ros.training.residual_settings import ResidualSettings
from dosoc_ros.training.windows import WindowSet

#: Records per forward pass when evaluating.
EVAL_RECORDS = 16


def usable(data: WindowSet) -> np.ndarray:
    """Records long enough for at least one target sample."""
    return np.flatnonzero(data.length >= data.window)


def masked_squared_error(net: StreamingNet, x: np.ndarray, y: np.ndarray, due: np.ndarray) -> torch.Tensor:
    """Sum of squared residual errors over the ``due`` samples of records ``x``."""
    out = net(torch.from_numpy(np.ascontiguousarray(x)))
    err = (out - torch.from_numpy(y)) * torch.from_numpy(due)
    return torch.sum(err**2)


def train_epoch(
    net: StreamingNet,
    optimiser: torch.optim.Optimizer,
    data: WindowSet,
    rng: np.random.Generator,
    settings: ResidualSettings,
    voltage_channels: list[int],
) -> float:
    """One pass over the training records in random order; the training residual RMSE."""
    net.train()
    order = rng.permutation(usable(data))
    offsets_v = rng.normal(0.0, settings.voltage_offset_v, len(data.length)).astype(np.float32)
    total, count = 0.0, 0
    for start in range(0, len(order), settings.batch_size):
        seq = order[start : start + settings.batch_size]
        x, y, due = data.records(seq)
        if settings.voltage_offset_v > 0.0:
            x = x.copy()
            x[..., voltage_channels] += offsets_v[seq, None, None]
        n_due = float(due.sum())
        optimiser.zero_grad(set_to_none=True)
        sq = masked_squared_error(net, x, y, due.astype(np.float32))
        (sq / n_due).backward()
        optimiser.step()
        total += float(sq.detach())
        count += int(n_due)
    return float(np.sqrt(total / count))


def evaluate(net: StreamingNet, data: WindowSet) -> float:
    """Residual RMSE of ``net`` over every due sample of ``data`` (the early-stopping criterion)."""
    net.eval()
    seqs = usable(data)
    sq, count = 0.0, 0
    with torch.inference_mode():
        for start in range(0, len(seqs), EVAL_RECORDS):
            x, y, due = data.records(seqs[start : start + EVAL_RECORDS])
            sq += float(masked_squared_error(net, x, y, due.astype(np.float32)))
            count += int(due.sum())
    return float(np.sqrt(sq / count))


def n_due(data: WindowSet) -> int:
    """Target samples of ``data``."""
    return int(data.due().sum())


def plan(net: StreamingNet, train: WindowSet, val: WindowSet, settings: ResidualSettings) -> dict:
    """Records and batches per epoch, and the run time extrapolated from timing one training step
    on a copy of ``net`` (the network itself and its optimiser are not touched)."""
    seqs = usable(train)
    n_batch = min(settings.batch_size, len(seqs))
    probe = copy.deepcopy(net).train()
    optimiser = torch.optim.Adam(probe.parameters(), lr=settings.learning_rate)
    # A random batch, like the epochs' (each is cut to its longest record, so the first records
    # of a set of short and long ones would underestimate).
    x, y, due = train.records(np.random.default_rng(settings.seed).permutation(seqs)[:n_batch])
    times = []
    for _ in range(2):
        start = time.perf_counter()
        optimiser.zero_grad(set_to_none=True)
        (masked_squared_error(probe, x, y, due.astype(np.float32)) / max(float(due.sum()), 1.0)).backward()
        optimiser.step()
        times.append(time.perf_counter() - start)
    batch_s = times[-1]
    probe.eval()
    with torch.inference_mode():
        start = time.perf_counter()
        probe(torch.from_numpy(np.ascontiguousarray(x)))
        eval_per_sample_s = (time.perf_counter() - start) / max(x.shape[0] * x.shape[1], 1)
    epoch_s = batch_s * len(seqs) / n_batch + eval_per_sample_s * float(val.length.sum())
    return {
        "records_per_epoch": len(seqs),
        "batches_per_epoch": -(-len(seqs) // settings.batch_size),
        "samples_per_epoch": n_due(train),
        "val_samples": n_due(val),
        "batch_s": batch_s,
        "epoch_s": epoch_s,
        "max_epochs": settings.max_epochs,
        "max_s": epoch_s * settings.max_epochs,
    }
