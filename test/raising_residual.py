"""A scripted residual model whose forward raises (a ``torch.jit.Error`` at run time, not a RuntimeError).

No ``from __future__ import annotations`` here: TorchScript reads the class annotations.
"""

import torch

from dosoc_ros.estimation.features import FEATURE_NAMES
from dosoc_ros.estimation.residual import FORMAT_VERSION


class RaisingResidual(torch.nn.Module):
    """Fails on every non-empty batch of windows."""

    format_version: int
    feature_names: list[str]
    used_features: list[str]
    window: int
    clip: float

    def __init__(self):
        super().__init__()
        self.format_version = FORMAT_VERSION
        self.feature_names = list(FEATURE_NAMES)
        self.used_features = list(FEATURE_NAMES)
        self.window = 3
        self.clip = 0.1

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        if windows.shape[0] > 0:
            raise ValueError("this model always fails")
        return windows.sum(dim=(1, 2))
