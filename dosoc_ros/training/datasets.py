"""Training data for the offline tools: the synthetic split, a NASA LOBO fold, or CSV files.

CSV files (or folders of ``*.csv`` and ``*.csv.gz``) follow the ``dosoc estimate`` schema plus
a ``soc_true`` column; each file (or each ``cycle`` of it) is one record. A file without
``soc_true`` (a lab's test file) gets one counted from a known start SOC when the caller gives it
(``reference_soc0``, e.g. 1 for tests that start from a full charge;
:func:`~dosoc_ros.data.reference_soc.counted_reference`), and is refused by name otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.csv_table import REQUIRED_COLUMNS, read_table, split_records
from dosoc_ros.data.records import Record
from dosoc_ros.data.reference_soc import counted_reference
from dosoc_ros.files import FileFormatError


@dataclass(frozen=True)
class TrainingData:
    """Fitting and validation records, and a description for provenance."""

    train: list[Record]
    val: list[Record]
    description: dict


#: What a folder given as training or validation data contributes: plain and gzip-compressed CSV.
CSV_PATTERNS = ("*.csv", "*.csv.gz")


def csv_paths(items: list[str]) -> list[Path]:
    """Expand files and folders into CSV paths; an empty folder or missing path is an error."""
    paths: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for pattern in CSV_PATTERNS for p in path.glob(pattern))
            if not found:
                raise FileFormatError(f"folder {path}: no *.csv files (nor *.csv.gz)")
            paths += found
        elif path.is_file():
            paths.append(path)
        else:
            raise FileFormatError(f"{path}: no such file or folder")
    return paths


def records_from_csv(
    items: list[str],
    capacity_ah: float,
    reference_soc0: float | None = None,
    counted: list[str] | None = None,
) -> list[Record]:
    """Records with ``soc_true`` from CSV files: the file's column, or counted from
    ``reference_soc0`` (a record's own ``soc0`` first) against the capacity (times the file's
    ``soh`` where it has one) where the file has none; the files counted so are appended to
    ``counted``."""
    records: list[Record] = []
    for path in csv_paths(items):
        table = read_table(path, required=REQUIRED_COLUMNS)
        recs = split_records(table, capacity_ah).records
        if not recs:
            raise FileFormatError(f"input {path}: no usable rows")
        if not table.has("soc_true"):
            if reference_soc0 is None:
                raise FileFormatError(
                    f"input {path}: no soc_true column (the reference SOC training fits to); add one, or "
                    "give --reference-soc0 1 if each record starts from a full charge, to count it from there"
                )
            given_soh = table.has("soh")
            recs = [
                counted_reference(r, reference_soc0, capacity_ah * (r.soh if given_soh else 1.0))
                for r in recs
            ]
            if counted is not None:
                counted.append(str(path))
        records += recs
    return records


def load_training_data(
    dataset: str | None,
    test_cell: str | None = None,
    train_files: list[str] | None = None,
    val_files: list[str] | None = None,
    capacity_ah: float | None = None,
    val_required: bool = True,
    reference_soc0: float | None = None,
) -> TrainingData:
    """Resolve the ``--dataset`` / ``--train`` / ``--val`` options of the training commands.

    With ``val_required=False`` CSV training files may come without validation files (``val``
    is then empty): ``dosoc identify`` scores on them when given but does not select with them.
    ``reference_soc0`` counts the reference SOC of CSV files without one (:func:`records_from_csv`).
    """
    if dataset == "synthetic":
        split = synthetic.make_split()
        return TrainingData(
            split.train, split.internal_val, {"dataset": "synthetic", "seed": synthetic.DEFAULT_SEED}
        )
    if dataset == "nasa":
        if test_cell is None:
            fit = [r for c in nasa.CELLS for r in nasa.chronological_split(nasa.load_cell(c))[0]]
            val = [r for c in nasa.CELLS for r in nasa.chronological_split(nasa.load_cell(c))[1]]
            return TrainingData(fit, val, {"dataset": "nasa", "cells": list(nasa.CELLS)})
        fold = nasa.lobo_fold(test_cell)
        return TrainingData(
            fold.fit, fold.val, {"dataset": "nasa", "test_cell": test_cell, "cells": list(fold.train_cells)}
        )
    if dataset is not None:
        raise FileFormatError(f"unknown dataset {dataset!r}; use synthetic or nasa")
    if not train_files or (val_required and not val_files):
        raise FileFormatError("give --dataset, or both --train and --val CSV files")
    if capacity_ah is None:
        raise FileFormatError("CSV training data needs a cell profile (--cell) for its capacity")
    val_files = val_files or []
    counted: list[str] = []
    train = records_from_csv(train_files, capacity_ah, reference_soc0, counted)
    val = records_from_csv(val_files, capacity_ah, reference_soc0, counted) if val_files else []
    description = {
        "dataset": "csv",
        "train": [str(p) for p in csv_paths(train_files)],
        "val": [str(p) for p in csv_paths(val_files)],
    }
    if counted:
        description["reference_soc"] = {
            "counted_from": reference_soc0,
            "capacity_ah": capacity_ah,
            "files": counted,
        }
    return TrainingData(train, val, description)
