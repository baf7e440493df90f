"""A profile fitted at one temperature, read at others: what the resistances' Arrhenius law buys.

    .venv/bin/python scripts/one_temperature_study.py      # about 9 minutes on 2 cores

A user with tests at 25 degC only runs ``dosoc identify`` and ``dosoc train qr`` on them and
then meets a cold cell. On the shared Panasonic 18650PF set: the fit files (Cycle 1-4, NN for
validation) at 25 degC only, fitted three ways: with the resistances held constant at every
temperature (``--activation-k 0 --extrapolation-k 0``), held within the fit's temperatures and
continued by the law beyond them (``--activation-k 0``, what ``dosoc identify`` writes for a
profile without a law of its own), and with the law ``dosoc identify`` assumes over all
temperatures where one temperature cannot measure it (3000 K); each gets its own Q/R (the
shipped Panasonic recipe's options). All are scored on the held-out test drives (US06, HWFET)
at all five temperatures, from the file's start with soc0 = 1 (FULL) and from 20 % of the rows
with no SOC hint (MID), through the DO-EKF.
Printed: mean SOC RMSE (%) per temperature. Last, the B that ``dosoc identify`` fits on the fit
files of all five temperatures in one profile (no tables).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.training.identify import identify_profile

DOSOC = [sys.executable, "-m", "dosoc_ros.cli"]
QR_OPTIONS = [
    "--soc-bounds",
    "0",
    "1",
    "--init",
    "grid",
    "--epochs",
    "30",
    "--mid-starts",
    "1",
    "--load-noise",
    "1.0",
]
QR_OPTIONS += ["--innovation-noise-gain", "auto", "--p0-known-soc", "1e-8", "--resolution-gate-v", "0.002"]


def dosoc(*args: str) -> None:
    subprocess.run([*DOSOC, *args], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def fit_at_25c(folder: Path, name: str, *law: str) -> tuple[CellProfile, FilterConfig]:
    """``dosoc identify`` (with the ``law`` options) and ``dosoc train qr`` on the 25 degC fit files."""
    train = [folder / f"Cycle_{k}.csv.gz" for k in range(1, 5)]
    val = folder / "NN.csv.gz"
    cell, qr = folder / f"cell_{name}.yaml", folder / f"qr_{name}.yaml"
    files = ["--train", *map(str, train), "--val", str(val)]
    dosoc("identify", *files, "--capacity-ah", "2.9", *law, "-o", str(cell))
    dosoc("train", "qr", *files, "--cell", str(cell), *QR_OPTIONS, "-o", str(qr))
    return CellProfile.load(cell), FilterConfig.load(qr)


def rmse_row(label: str, profile: CellProfile, config: FilterConfig, records, temps) -> str:
    cells = []
    for start in ("full", "mid"):
        runs = records if start == "full" else [panasonic.mid_start(r) for r in records]
        batch = SequenceBatch.from_records(runs)
        soc = np.clip(estimator.run(BatchEkf.from_config(profile, config), batch.forecast(profile)).soc, 0, 1)
        rmse = 100 * metrics.per_sequence(batch, soc, "rmse")
        cells += [f"{rmse[temps == t].mean():.2f}" for t in panasonic.TEMPERATURES_C] + [f"{rmse.mean():.2f}"]
    return f"| {label} | " + " | ".join(cells) + " |"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for profile in ("Cycle_1", "Cycle_2", "Cycle_3", "Cycle_4", "NN"):
            dosoc(
                "data",
                "panasonic",
                "--files",
                f"pan18650pf_25C_{profile}",
                "-o",
                str(folder / f"{profile}.csv.gz"),
            )
        laws = {
            "held constant": ("--activation-k", "0", "--extrapolation-k", "0"),
            "held within the fit, Arrhenius 3000 K beyond": ("--activation-k", "0"),
            "Arrhenius 3000 K": ("--activation-k", "auto"),
        }
        fits = {label: fit_at_25c(folder, str(k), *law) for k, (label, law) in enumerate(laws.items())}
    records = [panasonic.load_file(f) for f in panasonic.evaluation_files()]
    temps = np.array([r.meta["ambient_c"] for r in records])
    columns = [f"{t:g} degC" for t in panasonic.TEMPERATURES_C] + ["mean"]
    heads = " | ".join(f"{start} {c}" for start in ("FULL", "MID") for c in columns)
    print(f"| resistances of the 25 degC fit | {heads} |")
    print("| --- " * (1 + 2 * (len(panasonic.TEMPERATURES_C) + 1)) + "|")
    for label, (profile, config) in fits.items():
        print(rmse_row(label, profile, config, records, temps))
    fit = [r for r in panasonic.fit_records() if r.meta["profile"] != "NN"]
    result = identify_profile(fit, panasonic.NOMINAL_CAPACITY_AH)
    held = identify_profile(fit, panasonic.NOMINAL_CAPACITY_AH, activation_k=0.0)
    print(
        "\nOne profile on the fit files of all five temperatures: "
        f"B {result.profile.resistance_activation_k:.0f} K "
        f"({result.activation_source}), fit RMSE {1000 * result.rmse_v:.1f} mV "
        f"(resistances held constant: {1000 * held.rmse_v:.1f} mV)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
