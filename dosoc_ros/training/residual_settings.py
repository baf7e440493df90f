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

``min_val_gain`` and ``max_val_p`` (not in the paper) are the validation gate: unless the
trained network lowers the validation SOC RMSE (mean per record, through the pipeline) below
the DO-EKF's by at least ``min_val_gain`` (relative) and does so consistently over the
records (one-sided Wilcoxon signed-rank p below ``max_val_p``), its output layer is zeroed
and the file corrects nothing, so the residual stage cannot make estimates worse on the
strength of a gain validation never showed.
"""

from __future__ import annotations

from dataclasses import dataclass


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

    def __post_init__(self) -> None:
        for name in ("window", "max_epochs", "batch_size", "stride", "val_stride", "threads", "patience"):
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
        if not self.voltage_offset_v >= 0.0:
            raise ValueError(f"voltage_offset_v must be >= 0, got {self.voltage_offset_v}")
