"""Online capacity on synthetic partial cycling: the capacity found and the SOC error with and without it.

    .venv/bin/python scripts/partial_cycles.py --set dev        # seed 2026, the development runs
    .venv/bin/python scripts/partial_cycles.py --set held_out   # seed 7331, never used to choose a setting
    .venv/bin/python scripts/partial_cycles.py --set cells      # independent faded cells, one record each

A run (dosoc_ros/data/partial_cycles.py, ``make_run``) is one cell over 20 records of partial
swings between rests, never a full discharge, whose capacity fades 20 % of the nominal from
the first record to the last; every record says SOH 1. The shipped synthetic profile (with its
deliberate OCV and RC mismatch) and Q/R run each record as `dosoc estimate` does: with the
record's SOH, with the online capacity carried from record to record (as the state file carries
it; `dosoc estimate --online-capacity`), and with the true SOH (an oracle: what a perfect capacity
would give). Writes ``<out>/<set>.md`` and ``<set>.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import partial_cycles
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.capacity import RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.paths import params_dir

#: (estimator, SOH source) pairs measured; "record" is the record's SOH (1), "true" the oracle.
CONFIGS = (("do_ekf", "record"), ("do_ekf", "online"), ("do_ekf", "true"), ("coulomb", "online"))
#: A capacity estimate counts from the end of this record on ("after ten records").
AFTER_RECORDS = 10


def _runs(args) -> list[list]:
    if args.set == "cells":
        return [[r] for r in partial_cycles.make_records(args.cells)]
    seed = partial_cycles.DEFAULT_SEED if args.set == "dev" else partial_cycles.HELD_OUT_SEED
    return partial_cycles.make_runs(args.runs, args.records, seed)


def measure(runs: list[list], profile: CellProfile, config: FilterConfig) -> dict:
    """Per record and run: SOC RMSE of every configuration and the online capacity's error."""
    n_records = len(runs[0])
    rmse = {f"{name}/{soh}": np.zeros((len(runs), n_records)) for name, soh in CONFIGS}
    capacity_error = np.zeros((len(runs), n_records))
    soh_found = np.zeros((len(runs), n_records))
    trackers = {}
    for j in range(n_records):
        batch = SequenceBatch.from_records([run[j] for run in runs])
        true_soh = np.array([run[j].meta["true_soh"] for run in runs])
        for name, soh in CONFIGS:
            tracker = None
            if soh == "online":
                tracker = trackers.setdefault(name, RestCapacityEstimator(profile, batch.soh))
            run_batch = dataclasses.replace(batch, soh=true_soh) if soh == "true" else batch
            out = estimator.run(make_estimator(name, profile, config), run_batch, capacity=tracker)
            rmse[f"{name}/{soh}"][:, j] = 100 * metrics.per_sequence(run_batch, out.soc)
        tracker = trackers["do_ekf"]
        truth = np.array([run[j].meta["true_capacity_ratio"] for run in runs])
        capacity_error[:, j] = 100 * (tracker.ratio / truth - 1.0)
        soh_found[:, j] = tracker.soh
        print(f"record {j + 1}/{n_records}: capacity error {np.round(capacity_error[:, j], 2)} %", flush=True)
    return {"rmse": rmse, "capacity_error": capacity_error, "soh": soh_found, "tracker": trackers["do_ekf"]}


def summary(runs: list[list], m: dict) -> dict:
    n_records = len(runs[0])
    later = slice(AFTER_RECORDS - 1, None) if n_records >= AFTER_RECORDS else slice(None)
    err = m["capacity_error"]
    out = {
        "capacity_error_after_ten_max_pct": float(np.abs(err[:, later]).max()),
        "capacity_error_after_ten_mean_pct": float(np.abs(err[:, later]).mean()),
        "capacity_error_final_pct": [float(x) for x in err[:, -1]],
        "fade_per_efc_found": [float(x) for x in m["tracker"].fade_per_efc],
    }
    for key, values in m["rmse"].items():
        out[f"soc_rmse_mean_pct/{key}"] = float(values.mean())
        out[f"soc_rmse_after_ten_mean_pct/{key}"] = float(values[:, later].mean())
    # "never worse than counting": the DO-EKF against Coulomb counting with the same online capacity
    margin = m["rmse"]["coulomb/online"] - m["rmse"]["do_ekf/online"]
    out["records_do_ekf_worse_than_coulomb"] = int(np.count_nonzero(margin < 0.0))
    out["records"] = int(margin.size)
    out["smallest_margin_vs_coulomb_pp"] = float(margin.min())
    return out


def markdown(args, runs: list[list], m: dict, s: dict, seconds: float) -> str:
    command = f".venv/bin/python scripts/partial_cycles.py --set {args.set}" + (
        f" --runs {args.runs} --records {args.records}" if args.set != "cells" else f" --cells {args.cells}"
    )
    lines = [
        f"# Online capacity on synthetic partial cycling: `{args.set}`",
        "",
        f"Written by `{command}` ({seconds:.0f} s).",
        "",
    ]
    if args.set == "cells":
        lines += [
            "Independent faded cells (true SOH 0.75-0.95), one record each, every record saying SOH 1.",
            "",
        ]
    else:
        seed = partial_cycles.DEFAULT_SEED if args.set == "dev" else partial_cycles.HELD_OUT_SEED
        lines += [
            f"{len(runs)} cells (seed {seed}), each {len(runs[0])} records of partial swings whose capacity "
            f"fades {100 * partial_cycles.RUN_FADE:.0f} % of the nominal over the run; every record says "
            "SOH 1 and the online capacity is carried from record to record.",
            "",
        ]
    when = "at the end of the record" if len(runs[0]) < AFTER_RECORDS else f"after {AFTER_RECORDS} records"
    lines += [
        "| Figure | Value |",
        "| --- | --- |",
        f"| Capacity error {when}, largest (%) | {s['capacity_error_after_ten_max_pct']:.2f} |",
        f"| Capacity error {when}, mean of abs (%) | {s['capacity_error_after_ten_mean_pct']:.2f} |",
    ]
    lines.append(
        f"| Records where the DO-EKF (online SOH) is worse than Coulomb counting (online SOH) | "
        f"{s['records_do_ekf_worse_than_coulomb']} of {s['records']} (smallest margin "
        f"{s['smallest_margin_vs_coulomb_pp']:+.3f} pp) |"
    )
    for name, soh in CONFIGS:
        key = f"{name}/{soh}"
        lines.append(
            f"| SOC RMSE {name}, {soh} SOH: mean over records (%) / after {AFTER_RECORDS} (%) | "
            f"{s[f'soc_rmse_mean_pct/{key}']:.3f} / {s[f'soc_rmse_after_ten_mean_pct/{key}']:.3f} |"
        )
    lines += [
        "",
        "Per record: true SOH, online SOH, capacity error (%), DO-EKF RMSE (%) with the record's / online / "
        "true SOH, and Coulomb counting's RMSE (%) with the online SOH.",
        "",
    ]
    lines += [
        "| Record | True SOH | Online SOH | Capacity error | record | online | true | Coulomb, online |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, run in enumerate(runs):
        for j, rec in enumerate(run):
            lines.append(
                f"| {rec.name} | {rec.meta['true_soh']:.3f} | {m['soh'][i, j]:.3f} | "
                f"{m['capacity_error'][i, j]:+.2f} | "
                + " | ".join(
                    f"{m['rmse'][f'do_ekf/{soh}'][i, j]:.3f}" for soh in ("record", "online", "true")
                )
                + f" | {m['rmse']['coulomb/online'][i, j]:.3f} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=("dev", "held_out", "cells"), default="dev")
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--records", type=int, default=partial_cycles.RUN_RECORDS)
    parser.add_argument("--cells", type=int, default=8)
    parser.add_argument("-o", "--out", type=Path, default=Path("results/partial_cycles"))
    args = parser.parse_args(argv)
    start = time.monotonic()
    runs = _runs(args)
    profile = CellProfile.load(params_dir() / "synthetic" / "cell.yaml")
    config = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")
    m = measure(runs, profile, config)  # cells: one record per run, all in one batch
    s = summary(runs, m)
    args.out.mkdir(parents=True, exist_ok=True)
    text = markdown(args, runs, m, s, time.monotonic() - start)
    (args.out / f"{args.set}.md").write_text(text)
    (args.out / f"{args.set}.json").write_text(json.dumps(s, indent=2) + "\n")
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
