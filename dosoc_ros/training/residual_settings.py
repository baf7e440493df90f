"""Settings of the residual network and its training, without importing torch.

The command line reads its defaults from here, so ``dosoc --help`` stays fast. The paper
gives the network, optimiser and schedule; ``stride``, ``val_stride`` and ``batch_size`` are
this project's, measured on the synthetic benchmark: stride 5 and 10 reached the same
internal-validation residual RMSE (0.328 %), and stride 10 trains in about half the time.

``voltage_offset_v`` (not in the paper, off by default) is the standard deviation of a
random voltage offset drawn per training record and epoch and added to the measured-voltage
features: an augmentation that stands for cell-to-cell differences in the voltage curve, so
the network cannot read a cell's voltage level as an SOC error.

``features`` (empty: all 14) names the features the network uses; it still takes all of
them, so the pipeline is the same for every model.

``arch`` is the network: the paper's windowed ``bilstm`` (default) or a streaming ``gru`` or
``lstm`` that carries its state per cell (:mod:`dosoc_ros.estimation.residual_streaming`). A
streaming network trains on whole records (``batch_size`` records per step; ``stride`` and
``val_stride`` do not apply) with the sizes of :data:`STREAMING_DEFAULTS` unless told
otherwise: ``hidden`` units per layer (one direction, so 64 there matches the BiLSTM's 2 x 32
per layer), and a larger learning rate and more epochs, since an epoch of whole records makes
far fewer optimiser steps than one of windows.

``min_val_gain`` and ``max_val_p`` (not in the paper) are the validation gate: unless the
trained network lowers the validation SOC RMSE (mean per record, through the pipeline) below
the DO-EKF's by at least ``min_val_gain`` (relative) and does so consistently over the
records (one-sided Wilcoxon signed-rank p below ``max_val_p``), its output layer is zeroed
and the file corrects nothing, so the residual stage cannot make estimates worse on the
strength of a gain validation never showed. With fewer than ten validation records the
consistency test is a paired bootstrap over blocks of ``val_block`` samples instead
(:mod:`dosoc_ros.training.validation_gate`): with two records the Wilcoxon p cannot go below 0.25.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

#: Training windows per epoch beyond which an automatic stride grows (the command line chooses
#: the stride only when neither ``--stride`` nor ``--batch-size`` is given). The shipped
#: recipes stay below it at stride 10: synthetic 7,690, NASA folds 7,246-8,028, NASA
#: deployment 9,922 windows per epoch.
MAX_WINDOWS_PER_EPOCH = 10_000
#: Validation windows per epoch beyond which an automatic validation stride grows (synthetic
#: 1,923, NASA deployment 2,354 at stride 10).
MAX_VAL_WINDOWS = 4_000


#: The paper's windowed network, and the streaming ones (names as ``residual_streaming.CELLS``).
BILSTM = "bilstm"
ARCHITECTURES = (BILSTM, "gru", "lstm")
#: Settings of a streaming network where they differ from the paper's windowed one, measured
#: on the synthetic benchmark's internal validation (docs/training.md, "Streaming residual").
STREAMING_DEFAULTS = {"hidden": 64, "batch_size": 4, "learning_rate": 1e-3, "max_epochs": 150}


@dataclass(frozen=True)
class ResidualSettings:
    """Network and optimiser settings; the defaults are the paper's where it gives them."""

    window: int = 100
    clip: float = 0.03
    hidden: int = 32
    layers: int = 2
    head: tuple[int, ...] = (128, 64)
    learning_rate: float = 1e-4
    max_epochs: int = 60
    plateau_patience: int = 5
    plateau_factor: float = 0.5
    min_learning_rate: float = 1e-5
    patience: int = 15
    batch_size: int = 64
    stride: int = 10
    val_stride: int = 10
    seed: int = 0
    threads: int = 1
    voltage_offset_v: float = 0.0
    features: tuple[str, ...] = ()
    min_val_gain: float = 0.01
    max_val_p: float = 0.05
    val_block: int = 1000
    arch: str = BILSTM
    #: Filter SOC std below which the trained network's correction is held at zero (0: never).
    min_filter_soc_std: float = 0.0

    @classmethod
    def for_arch(cls, arch: str, **changes) -> ResidualSettings:
        """The defaults of ``arch`` (:data:`STREAMING_DEFAULTS` for a streaming one), then ``changes``."""
        base = cls(arch=arch)
        if arch != BILSTM:
            base = replace(base, **STREAMING_DEFAULTS)
        return replace(base, **changes)

    @property
    def streaming(self) -> bool:
        return self.arch != BILSTM

    def __post_init__(self) -> None:
        if self.arch not in ARCHITECTURES:
            raise ValueError(f"arch must be one of {', '.join(ARCHITECTURES)}, got {self.arch!r}")
        for name in (
            "window",
            "max_epochs",
            "batch_size",
            "stride",
            "val_stride",
            "threads",
            "patience",
            "val_block",
            "hidden",
            "layers",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not 0.0 < self.clip < 1.0:
            raise ValueError(f"clip must be in (0, 1), got {self.clip}")
        if not self.learning_rate > 0.0:
            raise ValueError(f"learning_rate must be positive, got {self.learning_rate}")
        if not 0.0 <= self.min_val_gain < 1.0:
            raise ValueError(f"min_val_gain must be in [0, 1), got {self.min_val_gain}")
        if not 0.0 < self.max_val_p <= 1.0:
            raise ValueError(f"max_val_p must be in (0, 1], got {self.max_val_p}")
        if not 0.0 <= self.min_filter_soc_std < 1.0:
            raise ValueError(f"min_filter_soc_std must be in [0, 1), got {self.min_filter_soc_std}")
        if not self.voltage_offset_v >= 0.0:
            raise ValueError(f"voltage_offset_v must be >= 0, got {self.voltage_offset_v}")


def windows_at_stride_1(lengths: list[int], window: int) -> int:
    """Causal windows that records of these lengths hold (every sample with a full window behind it)."""
    return sum(max(n - window + 1, 0) for n in lengths)


def automatic_stride(n_windows: int, base: int, most_per_epoch: int) -> int:
    """``base``, or the smallest larger stride that keeps an epoch within ``most_per_epoch`` windows.

    Per window, a training step costs the same at batch 64 as at 128 or 256 on one CPU thread
    (measured: 0.91, 0.92 and about 1 ms), so a larger batch would not shorten an epoch; fewer
    windows per epoch do. The batch stays at its default, and with it the optimiser steps per
    window the learning rate was set for.
    """
    return max(base, math.ceil(n_windows / most_per_epoch))
