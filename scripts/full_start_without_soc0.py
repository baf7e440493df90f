"""Full starts with no SOC given: the shipped filters from the OCV of a rested first sample.

    .venv/bin/python scripts/full_start_without_soc0.py      # about a minute on 2 cores

A user's file rarely carries a ``soc0`` column. On the held-out Panasonic test drives (each
from its file's start, after a CC-CV charge and a rest) and on NASA B0005's cycles with the
B0005 fold's parameters, the records are run as ``dosoc estimate`` runs them with their
``soc0`` dropped, and with it kept. Printed: mean RMSE (%) per estimator.
"""

from __future__ import annotations

import dataclasses

from dosoc_ros.commands.estimate_model import load_model
from dosoc_ros.data import nasa, panasonic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.pipeline import load_pipeline
from dosoc_ros.paths import params_dir


def mean_rmse(folder, records: list[Record], residual: bool) -> float:
    pipeline = load_pipeline(str(folder / "cell.yaml"), str(folder / "qr.yaml"), None, "do_ekf")
    if residual:
        pipeline.residual = load_model(str(folder / "residual.pt"))
    batch = SequenceBatch.from_records(records)
    return float(100 * metrics.per_sequence(batch, pipeline.run(batch).soc).mean())


def main() -> int:
    sets = {
        "Panasonic test drives, params/panasonic_18650pf": (
            params_dir() / "panasonic_18650pf",
            [panasonic.load_file(f) for f in panasonic.evaluation_files()],
        ),
        "NASA B0005 cycles, params/nasa/folds/B0005": (
            params_dir() / "nasa" / "folds" / "B0005",
            nasa.load_cell("B0005"),
        ),
    }
    print("| records | estimator | soc0 given | no soc0 |")
    print("| --- | --- | --- | --- |")
    for label, (folder, records) in sets.items():
        bare = [dataclasses.replace(r, soc0=None) for r in records]
        for name, residual in (("DO-EKF", False), ("DO-EKFRes", True)):
            given, none = (mean_rmse(folder, recs, residual) for recs in (records, bare))
            print(f"| {label} | {name} | {given:.3f} | {none:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
