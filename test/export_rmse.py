"""Per-cycle SOC RMSE of a `dosoc estimate` output against the `soc_true` of the CSV it read."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def per_cycle_rmse(export: Path, estimate: Path) -> list[float]:
    """RMSE (fraction) of the estimate's ``soc`` against the export's ``soc_true``, per ``cycle``."""
    table = np.genfromtxt(export, delimiter=",", names=True)
    soc = np.genfromtxt(estimate, delimiter=",", names=True)["soc"]
    return [
        float(np.sqrt(np.mean((soc[table["cycle"] == c] - table["soc_true"][table["cycle"] == c]) ** 2)))
        for c in np.unique(table["cycle"])
    ]
