"""Command-line options shared by the training tools (``--dataset``, ``--train``, ``--val``)."""

from __future__ import annotations

import argparse
import functools
import sys

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.commands.arg_types import soc
from dosoc_ros.commands.listing import counted
from dosoc_ros.commands.read_args import add_read_arguments, read_options
from dosoc_ros.data import nasa
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.estimation.estimator import soc_from_voltage
from dosoc_ros.training.datasets import CsvNotes, TrainingData, load_training_data


def add_data_arguments(p: argparse.ArgumentParser, cell_required: bool = True) -> None:
    p.add_argument("--dataset", choices=("synthetic", "nasa"), help="built-in data set")
    p.add_argument("--test-cell", choices=nasa.CELLS, help="NASA LOBO fold: the held-out cell")
    p.add_argument(
        "--train",
        nargs="+",
        metavar="CSV",
        help="training CSV files or folders (with soc_true, or see --reference-soc0)",
    )
    p.add_argument("--val", nargs="+", metavar="CSV", help="validation CSV files or folders (as --train)")
    p.add_argument("--cell", required=cell_required, help="cell profile YAML the filter uses")
    add_read_arguments(p)
    p.add_argument(
        "--reference-soc0",
        type=soc,
        metavar="SOC",
        help="files without soc_true: count their reference SOC from this SOC at each record's start "
        "(1 for tests that start from a full charge; a soc0 column sets it per record), against the "
        "capacity (times a soh column), as a tester's amp-hour counter does",
    )


def training_data(
    args: argparse.Namespace,
    capacity_ah: float | None = None,
    val_required: bool = True,
    capacity_known: bool = True,
) -> TrainingData:
    """The records of ``--dataset`` or ``--train``/``--val``, CSV SOH on ``capacity_ah`` (default:
    the ``--cell`` profile's, whose OCV also tells which records ran from full to empty);
    ``val_required=False`` lets CSV data come without ``--val``, and
    ``capacity_known=False`` reads them to measure the capacity."""
    profile = CellProfile.load(args.cell) if getattr(args, "cell", None) else None
    if capacity_ah is None and profile is not None:
        capacity_ah = profile.capacity_ah
    read_soc = None if profile is None else functools.partial(soc_from_voltage, profile)
    data = load_training_data(
        args.dataset,
        args.test_cell,
        args.train,
        args.val,
        capacity_ah,
        val_required,
        args.reference_soc0,
        capacity_known,
        read_options(args),
        read_soc,
    )
    if capacity_known:  # else a first read, to measure the capacity: the second says it all
        _print_notes(data.notes, args.reference_soc0, capacity_ah)
    return data


def _print_notes(notes: CsvNotes, reference_soc0: float | None, capacity_ah: float | None) -> None:
    """What reading the CSV files found, on stderr: counted references (a note), clipped gaps (a warning)."""
    if notes.counted:
        print(
            f"dosoc: note: no soc_true in {counted(notes.counted, 'file')}: reference SOC counted from "
            f"{reference_soc0:g} (or the record's soc0) against {capacity_ah:g} Ah (times a soh column)",
            file=sys.stderr,
        )
    if notes.loaded_starts:
        print(
            f"dosoc: warning: {counted(notes.loaded_starts, 'record')} start under load, where "
            f"--reference-soc0 {reference_soc0:g} counts them from: a record that does not start at that SOC "
            "(one cut from a longer run) shifts every reference SOC of it, and the OCV fitted to them; give "
            "such records a soc0 or soc_true column, or leave them out",
            file=sys.stderr,
        )
    if notes.gaps_clipped:
        total, files = sum(notes.gaps_clipped.values()), counted(list(notes.gaps_clipped), "file")
        print(
            f"dosoc: warning: {total} gap(s) longer than {MAX_DT_S:.0f} s in {files} were clipped to "
            f"{MAX_DT_S:.0f} s, so the charge beyond that in each is not counted (a file logged more slowly "
            f"than every {MAX_DT_S:.0f} s: log or resample it faster)",
            file=sys.stderr,
        )
