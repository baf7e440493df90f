"""A current sensor that reads a few percent high, against the band the shipped filter publishes.

    .venv/bin/python scripts/current_gain_error.py      # about 10 s

The Panasonic 25 degC US06 drive from its known full start, its current read 3 % high (a BMS's
shunt or Hall sensor off by its gain), through ``dosoc estimate`` with the shipped
``params/panasonic_18650pf`` files, and again with the Q/R file's
``soc_std_calibration.capacity_error_rel`` set to the sensor's gain error: the band is calibrated
on lab records whose charge counting is exact, so it carries no counting error of its own. Prints
the SOC RMSE, the 2-sigma coverage and the median ``soc_std`` per setting.
"""

from __future__ import annotations

import contextlib
import csv
import io
import tempfile
from pathlib import Path

import numpy as np
import yaml

from dosoc_ros.cli import main as dosoc
from dosoc_ros.paths import params_dir

GAIN = 1.03
CAPACITY_ERRORS_REL = (0.0, 0.01, 0.03)


def quiet(args: list[str]) -> None:
    """Run a ``dosoc`` command with its output swallowed."""
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        dosoc(args)


def main() -> None:
    folder = params_dir() / "panasonic_18650pf"
    qr = yaml.safe_load((folder / "qr.yaml").read_text())
    print("| capacity_error_rel | RMSE (%) | 2-sigma coverage (%) | median soc_std (%) |")
    print("| --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        drive, read_high = Path(tmp) / "us06.csv", Path(tmp) / "us06_gain.csv"
        quiet(["data", "panasonic", "--files", "pan18650pf_25C_US06", "--start", "full", "-o", str(drive)])
        with open(drive) as fh:
            rows = list(csv.DictReader(fh))
        truth = np.array([float(r["soc_true"]) for r in rows])
        for row in rows:
            row["current_a"] = repr(GAIN * float(row["current_a"]))
        with open(read_high, "w", newline="") as fh:
            writer = csv.DictWriter(fh, list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        for rel in CAPACITY_ERRORS_REL:
            qr["soc_std_calibration"]["capacity_error_rel"] = rel
            qr_path, out = Path(tmp) / f"qr_{rel}.yaml", Path(tmp) / "out.csv"
            qr_path.write_text(yaml.safe_dump(qr))
            cell = str(folder / "cell.yaml")
            quiet(["estimate", str(read_high), "-o", str(out), "--cell", cell, "--qr", str(qr_path)])
            with open(out) as fh:
                estimates = list(csv.DictReader(fh))
            error = np.array([float(e["soc_ekf"]) for e in estimates]) - truth
            std = np.array([float(e["soc_std"]) for e in estimates])
            coverage = 100.0 * np.mean(np.abs(error) <= 2.0 * std)
            rmse = 100.0 * np.sqrt(np.mean(error**2))
            print(f"| {rel:g} | {rmse:.2f} | {coverage:.1f} | {100.0 * np.median(std):.2f} |")


if __name__ == "__main__":
    main()
