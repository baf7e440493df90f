"""A residual model file that passes the load-time dry run (zero windows) but fails on real data."""

import io
import json
from pathlib import Path

import torch
from torch import nn

from dosoc_ros.estimation.features import FEATURE_NAMES
from dosoc_ros.estimation.residual import FORMAT_VERSION, METADATA_ENTRY


class FaultyResidual(nn.Module):
    """Corrects a zero window by 0 and any other window by ``bad`` (NaN, or beyond ``clip``)."""

    format_version: int
    feature_names: list[str]
    used_features: list[str]
    window: int
    clip: float
    bad: float

    def __init__(self, window: int, clip: float, bad: float):
        super().__init__()
        self.format_version = FORMAT_VERSION
        self.feature_names = list(FEATURE_NAMES)
        self.used_features = list(FEATURE_NAMES)
        self.window = window
        self.clip = clip
        self.bad = bad

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        real = windows.abs().sum(dim=(1, 2)) > 0
        zero = torch.zeros(windows.shape[0], dtype=windows.dtype)
        return torch.where(real, torch.full_like(zero, self.bad), zero)


def write_faulty_model(path: Path, bad: float, window: int = 3, clip: float = 0.1) -> Path:
    """Save a :class:`FaultyResidual` with the metadata ``load_residual`` checks."""
    meta = {
        "format": "dosoc_ros residual model",
        "format_version": FORMAT_VERSION,
        "feature_names": list(FEATURE_NAMES),
        "used_features": list(FEATURE_NAMES),
        "window": window,
        "clip": clip,
        "training": {},
    }
    buffer = io.BytesIO()
    torch.jit.save(
        torch.jit.script(FaultyResidual(window, clip, bad)),
        buffer,
        _extra_files={METADATA_ENTRY: json.dumps(meta)},
    )
    path.write_bytes(buffer.getvalue())
    return path
