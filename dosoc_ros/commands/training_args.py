"""Command-line options shared by the training tools (``--dataset``, ``--train``, ``--val``)."""

from __future__ import annotations

import argparse

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.training.datasets import TrainingData, load_training_data


def add_data_arguments(p: argparse.ArgumentParser, cell_required: bool = True) -> None:
    p.add_argument("--dataset", choices=("synthetic", "nasa"), help="built-in data set")
    p.add_argument("--test-cell", choices=nasa.CELLS, help="NASA LOBO fold: the held-out cell")
    p.add_argument("--train", nargs="+", metavar="CSV", help="training CSV files or folders (need soc_true)")
    p.add_argument("--val", nargs="+", metavar="CSV", help="validation CSV files or folders (need soc_true)")
    p.add_argument("--cell", required=cell_required, help="cell profile YAML the filter uses")


def training_data(
    args: argparse.Namespace, capacity_ah: float | None = None, val_required: bool = True
) -> TrainingData:
    """The records of ``--dataset`` or ``--train``/``--val``, CSV SOH on ``capacity_ah`` (default:
    the ``--cell`` profile's); ``val_required=False`` lets CSV data come without ``--val``."""
    if capacity_ah is None and getattr(args, "cell", None):
        capacity_ah = CellProfile.load(args.cell).capacity_ah
    return load_training_data(args.dataset, args.test_cell, args.train, args.val, capacity_ah, val_required)
