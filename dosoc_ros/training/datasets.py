"""Training data for the offline tools: the synthetic split, a NASA LOBO fold, or CSV files.

CSV files (or folders of ``*.csv`` and ``*.csv.gz``) follow the ``dosoc estimate`` schema plus
a ``soc_true`` column; each file (or each ``cycle`` of it) is one record. A file without
``soc_true`` (a lab's test file) gets one counted from a known start SOC when the caller gives it
(``reference_soc0``, e.g. 1 for tests that start from a full charge;
:func:`~dosoc_ros.data.reference_soc.counted_reference`), and is refused by name otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dosoc_ros.cell.soh import SocReader
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.csv_header import NO_TEMPERATURE_HINT
from dosoc_ros.data.csv_table import (
    AS_WRITTEN,
    REQUIRED_COLUMNS,
    ReadOptions,
    read_table,
    split_records,
)
from dosoc_ros.data.records import Record
from dosoc_ros.data.reference_soc import counted_reference
from dosoc_ros.estimation.estimator import is_rested
from dosoc_ros.files import FileFormatError
from dosoc_ros.training.record_checks import check_record


@dataclass
class CsvNotes:
    """What reading CSV training files found that a user should hear of: the files whose reference
    SOC was counted, and the gaps longer than ``MAX_DT_S`` clipped in each file (their charge
    beyond it is not counted)."""

    counted: list[str] = field(default_factory=list)
    gaps_clipped: dict[str, int] = field(default_factory=dict)
    #: Records counted from the reference SOC whose first sample is under load: no full start.
    loaded_starts: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class TrainingData:
    """Fitting and validation records, a description for provenance, and what reading CSV files found."""

    train: list[Record]
    val: list[Record]
    description: dict
    notes: CsvNotes = field(default_factory=CsvNotes)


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
    notes: CsvNotes | None = None,
    capacity_known: bool = True,
    options: ReadOptions = AS_WRITTEN,
    read_soc: SocReader | None = None,
) -> list[Record]:
    """Records with ``soc_true`` from CSV files: the file's column, checked against the other
    columns (:func:`~dosoc_ros.training.record_checks.check_record`; against ``capacity_ah``
    only when ``capacity_known``), or counted from ``reference_soc0`` (a record's own ``soc0``
    first) against the capacity (times the file's ``soh`` where it has one) where the file has
    none; what ``notes`` should say of the files is added to it. ``read_soc`` (a profile's OCV
    reading) tells which records ran from full to empty, as ``dosoc estimate`` reads them
    (:func:`~dosoc_ros.data.csv_table.split_records`)."""
    notes = CsvNotes() if notes is None else notes
    records: list[Record] = []
    for path in csv_paths(items):
        table = read_table(path, required=REQUIRED_COLUMNS, options=options)
        if not np.isfinite(table.columns["temperature_c"]).any():
            raise FileFormatError(f"input {path}: temperature_c is empty in every row; {NO_TEMPERATURE_HINT}")
        split = split_records(table, capacity_ah, read_soc=read_soc)
        recs = split.records
        if split.gaps_clipped:
            notes.gaps_clipped[str(path)] = split.gaps_clipped
        if not recs:
            raise FileFormatError(f"input {path}: no usable rows ({split.screen.summary()})")
        if table.has("soc_true"):
            for record in recs:
                check_record(record, capacity_ah if capacity_known else None, str(path))
        else:
            if reference_soc0 is None:
                raise FileFormatError(
                    f"input {path}: no soc_true column (the reference SOC training fits to); add one, or "
                    "give --reference-soc0 1 if each record starts from a full charge, to count it from there"
                )
            given_soh = table.has("soh")
            notes.loaded_starts += [
                r.name
                for r in recs
                if r.soc0 is None and not is_rested(np.asarray(r.current_a[:1]), capacity_ah).all()
            ]
            recs = [
                counted_reference(r, reference_soc0, capacity_ah * (r.soh if given_soh else 1.0))
                for r in recs
            ]
            notes.counted.append(str(path))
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
    capacity_known: bool = True,
    options: ReadOptions = AS_WRITTEN,
    read_soc: SocReader | None = None,
) -> TrainingData:
    """Resolve the ``--dataset`` / ``--train`` / ``--val`` options of the training commands.

    With ``val_required=False`` CSV training files may come without validation files (``val``
    is then empty): ``dosoc identify`` scores on them when given but does not select with them.
    ``reference_soc0`` counts the reference SOC of CSV files without one, and ``capacity_known=False``
    (the capacity is yet to be measured from them) skips the check of their charge per SOC
    against it (:func:`records_from_csv`).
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
    notes = CsvNotes()
    read = (reference_soc0, notes, capacity_known, options, read_soc)
    train = records_from_csv(train_files, capacity_ah, *read)
    val = records_from_csv(val_files, capacity_ah, *read) if val_files else []
    description = {
        "dataset": "csv",
        "train": [str(p) for p in csv_paths(train_files)],
        "val": [str(p) for p in csv_paths(val_files)],
    }
    if notes.counted:
        description["reference_soc"] = {
            "counted_from": reference_soc0,
            "capacity_ah": capacity_ah,
            "files": notes.counted,
        }
    return TrainingData(train, val, description, notes)
