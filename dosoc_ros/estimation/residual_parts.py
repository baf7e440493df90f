"""What every residual network and its corrector share: feature scaling, the feature subset, the
checked correction and the offline thread pool.

The windowed BiLSTM (:mod:`~dosoc_ros.estimation.residual`) and the streaming recurrent
networks (:mod:`~dosoc_ros.estimation.residual_streaming`) both build on these, so a correction
is clipped, checked and counted the same way whichever network made it.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np
import torch
from torch import nn

from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES

#: Version of the model file layout; bump it when the module's interface or metadata change.
FORMAT_VERSION = 1
#: Smallest feature standard deviation used for scaling (a constant feature is centred only).
MIN_FEATURE_STD = 1e-6
#: How far beyond its clip bound a correction may lie (float32 rounding) before it is refused.
CLIP_TOLERANCE = 1e-6

T = TypeVar("T")
R = TypeVar("R")


def feature_subset(names: tuple[str, ...] | list[str]) -> list[str]:
    """The features a network uses, in pipeline order; empty means all. Unknown names are refused."""
    unknown = [n for n in names if n not in FEATURE_NAMES]
    if unknown:
        raise ValueError(f"unknown feature(s) {unknown}; the features are {list(FEATURE_NAMES)}")
    return [n for n in FEATURE_NAMES if n in names] if names else list(FEATURE_NAMES)


def as_feature_vector(values: np.ndarray, name: str) -> torch.Tensor:
    """``values`` as a float32 tensor of one finite number per feature."""
    arr = np.asarray(values, dtype=np.float32)
    if arr.shape != (N_FEATURES,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {N_FEATURES} finite numbers, got shape {arr.shape}")
    return torch.from_numpy(arr.copy())


def fit_scaling(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature mean and standard deviation over samples ``(..., 14)``."""
    flat = np.asarray(features, dtype=np.float64).reshape(-1, N_FEATURES)
    return flat.mean(axis=0), flat.std(axis=0)


def register_scaling(
    net: nn.Module, feature_mean: np.ndarray, feature_std: np.ndarray, used_features: Sequence[str]
) -> int:
    """Store the scaling and the used-feature index as buffers of ``net``; the number of inputs used."""
    net.used_features = feature_subset(tuple(used_features))
    index = [FEATURE_NAMES.index(name) for name in net.used_features]
    net.register_buffer("feature_index", torch.tensor(index, dtype=torch.long))
    net.register_buffer("feature_mean", as_feature_vector(feature_mean, "feature_mean"))
    std = as_feature_vector(feature_std, "feature_std")
    net.register_buffer("feature_scale", 1.0 / torch.clamp(std, min=MIN_FEATURE_STD))
    return len(index)


def dense_head(n_in: int, head: tuple[int, ...]) -> nn.Sequential:
    """Dense layers ``head`` with ReLU, then one linear output (the paper's 128-ReLU-64-ReLU-1)."""
    sizes = (n_in, *head)
    blocks: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        blocks += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*blocks, nn.Linear(sizes[-1], 1))


def silence_head(head: nn.Sequential) -> None:
    """Zero the output layer: the network then corrects nothing (``clip * tanh(0)``)."""
    with torch.no_grad():
        last = head[-1]
        last.weight.zero_()
        last.bias.zero_()


def run_threads() -> int:
    """Worker threads of offline runs: every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _one_torch_thread() -> None:
    torch.set_num_threads(1)


def map_threads(call: Callable[[T], R], items: Sequence[T], threads: int) -> list[R]:
    """``call`` on every item, in order, on ``threads`` worker threads of one torch thread each.

    torch releases the GIL inside its kernels, so independent chunks of work fill the cores
    without a second process. One torch thread per worker avoids oversubscription. A chunk's
    result is the same on any worker; whether the chunks depend on the thread count is the
    caller's choice.
    """
    if threads <= 1 or len(items) <= 1:
        return [call(item) for item in items]
    with ThreadPoolExecutor(min(threads, len(items)), initializer=_one_torch_thread) as pool:
        return list(pool.map(call, items))


@dataclass
class CheckedCorrector:
    """The part of every residual corrector that checks, counts and reports its corrections.

    ``threads`` is the torch intra-op thread count used while correcting online; one thread is
    the fastest for the per-sample calls of the nodes and keeps a busy machine responsive.
    ``run_threads`` is the worker count of offline runs (``None``: every core).
    """

    module: torch.jit.ScriptModule | nn.Module
    metadata: dict
    path: Path | None = None
    threads: int = 1
    run_threads: int | None = None
    #: Corrections that were non-finite or beyond ``clip`` and fell back to 0.
    fallbacks: int = 0
    #: Which corrections of the last call fell back.
    last_fallback: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def window(self) -> int:
        return int(self.metadata["window"])

    @property
    def clip(self) -> float:
        return float(self.metadata["clip"])

    @property
    def arch(self) -> str:
        return str(self.metadata.get("arch", "bilstm"))

    @property
    def n_parameters(self) -> int:
        """Trainable parameters of the network (the stored scaling is not counted)."""
        return int(sum(p.numel() for p in self.module.parameters()))

    @property
    def min_filter_soc_std(self) -> float:
        """The filter SOC standard deviation below which the correction is held at zero (0: never).

        An estimate the filter already knows better than the network's own error (a known
        start, counted since) gains nothing from a correction and can only lose.
        """
        return float(self.metadata.get("min_filter_soc_std", 0.0))

    @property
    def training_seconds(self) -> float | None:
        """Wall time of the training run that produced the model, if recorded."""
        seconds = self.metadata.get("training", {}).get("seconds")
        return None if seconds is None else float(seconds)

    def checked(self, raw: np.ndarray) -> np.ndarray:
        """``raw`` with non-finite values and values beyond the clip bound replaced by 0, counted.

        A model can pass the load-time dry run and still give NaN, infinity or a value beyond
        its clip bound on real inputs. Such a correction is replaced by 0, so that sample
        carries the estimator's own SOC, and counted in :attr:`fallbacks` (and marked in
        :attr:`last_fallback`). The nodes and ``dosoc estimate`` both correct through here,
        so they fall back alike.
        """
        bad = ~np.isfinite(raw) | (np.abs(raw) > self.clip + CLIP_TOLERANCE)
        self.last_fallback = bad
        if bad.any():
            self.fallbacks += int(bad.sum())
            raw = np.where(bad, 0.0, raw)
        return raw

    def set_threads(self) -> None:
        """Use :attr:`threads` torch threads in the calling thread."""
        if torch.get_num_threads() != self.threads:
            torch.set_num_threads(self.threads)

    def workers(self) -> int:
        """Worker threads of an offline run."""
        return self.run_threads if self.run_threads is not None else run_threads()
