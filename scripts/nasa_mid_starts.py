"""NASA cycles started mid-discharge with no SOC hint, through ``dosoc estimate`` as a user runs it.

    .venv/bin/python scripts/nasa_mid_starts.py            # examples/nasa_B0005_cycles.csv, about 20 s

Every cycle of the example file is cut at a fraction of its rows (a log started minutes into a
constant-current discharge), its ``soc0`` dropped, and estimated with the LOBO fold fitted without
B0005 (``params/nasa/folds/B0005``): once with the file's ``soh`` column (the start alone), once
without it (the causal SOH then comes from the cut cycles before, none of which ran from full).
Prints the mean, median and largest per-cycle RMSE of the DO-EKF SOC against ``soc_true``, and
the mean of Coulomb counting from the same start (``--estimator coulomb``).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import tempfile
from pathlib import Path

import numpy as np

from dosoc_ros.cli import main as dosoc
from dosoc_ros.paths import params_dir

#: The example file, beside this script's folder.
EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "nasa_B0005_cycles.csv"

FRACTIONS = (0.1, 0.2, 0.4, 0.7)


def cut_file(rows: list[dict], fraction: float, drop: tuple[str, ...], path: Path) -> list[dict]:
    """Write every cycle of ``rows`` from ``fraction`` of its rows on, without the ``drop`` columns."""
    cycles: dict[str, list[dict]] = {}
    for row in rows:
        cycles.setdefault(row["cycle"], []).append(row)
    kept = [row for cycle in cycles.values() for row in cycle[int(fraction * len(cycle)) :]]
    names = [n for n in rows[0] if n not in drop]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, names, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept)
    return kept


def per_cycle_rmse(kept: list[dict], output: Path) -> np.ndarray:
    """Per-cycle RMSE (%) of the output's ``soc_ekf`` against the kept rows' ``soc_true``."""
    with open(output) as fh:
        estimate = np.array([float(r["soc_ekf"]) for r in csv.DictReader(fh)])
    truth = np.array([float(r["soc_true"]) for r in kept])
    cycle = np.array([int(r["cycle"]) for r in kept])
    error = 100.0 * (estimate - truth)
    return np.array([np.sqrt(np.mean(error[cycle == c] ** 2)) for c in np.unique(cycle)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", default=str(EXAMPLE))
    args = parser.parse_args()
    fold = params_dir() / "nasa" / "folds" / "B0005"
    with open(args.input) as fh:
        rows = list(csv.DictReader(fh))
    print("| cut at | soh column | mean RMSE (%) | median (%) | largest (%) | Coulomb, same start (%) |")
    print("| --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for fraction in FRACTIONS:
            for drop, soh in ((("soc0",), "kept"), (("soc0", "soh"), "dropped")):
                src, out = Path(tmp) / "cut.csv", Path(tmp) / "out.csv"
                kept = cut_file(rows, fraction, drop, src)
                args = ["estimate", str(src), "-o", str(out), "--cell", str(fold / "cell.yaml")]
                rmse = {}
                for name in ("do_ekf", "coulomb"):
                    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
                        dosoc([*args, "--qr", str(fold / "qr.yaml"), "--estimator", name])
                    rmse[name] = per_cycle_rmse(kept, out)
                ekf = rmse["do_ekf"]
                print(
                    f"| {100 * fraction:.0f} % | {soh} | {ekf.mean():.2f} | {np.median(ekf):.2f} | "
                    f"{ekf.max():.2f} | {rmse['coulomb'].mean():.2f} |"
                )


if __name__ == "__main__":
    main()
