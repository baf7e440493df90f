"""``train qr`` wall time: :func:`optimise_qr` with the paper's settings on the synthetic split.

Forward finite differences from theta0, Adam (lr 0.035), at most 160 epochs, patience 25,
on the 96 training scenarios with the 24 internal-validation scenarios for selection, as
``dosoc train qr --dataset synthetic`` runs it. The paper reports 2461.6 s.
"""

from __future__ import annotations

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.synthetic import SyntheticSplit
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr


def seconds_once(profile: CellProfile, split: SyntheticSplit, settings: AdamSettings) -> tuple[float, dict]:
    """One timed optimisation: wall seconds, and the epochs and validation RMSE it reached."""
    result, seconds = timed(lambda: optimise_qr(profile, split.train, split.internal_val, settings=settings))
    return seconds, {"epochs": result.epochs, "best_epoch": result.best_epoch, "val_rmse": result.val_rmse}


def measure(
    profile: CellProfile, split: SyntheticSplit, repeats: int, max_epochs: int | None = None
) -> tuple[list[float], dict]:
    """``repeats`` wall times in seconds; ``max_epochs`` caps the paper's 160 (quick runs)."""
    settings = AdamSettings() if max_epochs is None else AdamSettings(max_epochs=max_epochs)
    runs = [seconds_once(profile, split, settings) for _ in range(repeats)]
    return [s for s, _ in runs], {
        "train_scenarios": len(split.train),
        "val_scenarios": len(split.internal_val),
        "max_epochs": settings.max_epochs,
        **runs[-1][1],
    }
