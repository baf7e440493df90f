"""``dosoc estimate``: run the DO-EKF(Res) pipeline, or another registered estimator, over a CSV.

Every input row gets an output row. Rows the screen rejects (non-finite values, time not
increasing within a record) leave the filter untouched: their output repeats the last
estimate of the record and has an empty ``innovation_v``; rows before the first accepted
sample of a record are empty. Initial SOC: the record's ``soc0`` column if present,
otherwise the OCV of its first accepted sample.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.csv_table import OUTPUT_COLUMNS, RecordSet, read_table, split_records, write_estimates
from dosoc_ros.data.records import MAX_DT_S, SequenceBatch
from dosoc_ros.estimation.capacity import CapacitySettings
from dosoc_ros.estimation.pipeline import Pipeline, PipelineOutput, load_pipeline
from dosoc_ros.estimation.registry import DEFAULT_ESTIMATOR, DESCRIPTIONS, ESTIMATORS
from dosoc_ros.files import FileFormatError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate SOC for a measurement CSV",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "input", help="CSV with time_s, current_a (positive on discharge), voltage_v, temperature_c"
    )
    p.add_argument(
        "--online-capacity",
        action="store_true",
        help="follow each record's capacity from partial swings between rests (10 min at C/20 or less); "
        "the SOH then comes from it",
    )
    p.add_argument("-o", "--output", required=True, help="output CSV (written atomically)")
    p.add_argument("--cell", required=True, help="cell profile YAML")
    p.add_argument("--qr", help="optimised Q/R YAML (default: the paper's theta0)")
    p.add_argument("--residual", help="TorchScript residual model (default: the estimator's SOC only)")
    p.add_argument(
        "--estimator",
        choices=tuple(ESTIMATORS),
        default=DEFAULT_ESTIMATOR,
        help="; ".join(f"{name}: {text}" for name, text in DESCRIPTIONS.items())
        + f" (default {DEFAULT_ESTIMATOR})",
    )
    p.set_defaults(func=run)


def estimate_table(pipeline: Pipeline, input_path: str) -> tuple[dict[str, np.ndarray], RecordSet]:
    """Output columns for every row of a measurement CSV, and the records it was cut into."""
    table = read_table(input_path)
    recs = split_records(table, pipeline.profile.capacity_ah)
    if not recs.records:
        raise FileFormatError(f"input {input_path}: no usable rows ({recs.screen.summary()} rejected)")
    batch = SequenceBatch.from_records(recs.records)
    out = pipeline.run(batch)
    return _per_row(table.columns["time_s"], recs, out, table.columns.get("cycle")), recs


def _per_row(
    time_s: np.ndarray, recs: RecordSet, out: PipelineOutput, cycle: np.ndarray | None
) -> dict[str, np.ndarray]:
    """Spread per-sample results over all table rows (held through rejected rows)."""
    n = len(time_s)
    values = {name: np.full(n, np.nan) for name in OUTPUT_COLUMNS[1:]}
    source = {"soc_ekf": out.ekf.soc, "soc": out.soc, "soc_std": out.ekf.soc_std}
    cycle = np.zeros(n) if cycle is None else cycle
    for seq, rows in enumerate(recs.rows):
        in_record = np.flatnonzero(cycle == cycle[rows[0]])
        # For each row of the record, the last accepted sample at or before it.
        pos = np.searchsorted(rows, in_record, side="right") - 1
        covered = pos >= 0
        for name, arr in source.items():
            values[name][in_record[covered]] = arr[seq, pos[covered]]
        values["innovation_v"][rows] = out.ekf.innovation_v[seq, : len(rows)]
    return {"time_s": time_s, **values}


#: How far (degC) a measured temperature may lie beyond a profile's table before it is said.
TABLE_MARGIN_C = 2.0


def temperature_coverage_note(profile: CellProfile, recs: RecordSet) -> str | None:
    """What was assumed where the data lie beyond the profile's temperature tables, or None."""
    if not profile.has_temperature_tables or not recs.records:
        return None
    temps = np.concatenate([r.temperature_c for r in recs.records])
    low, high = profile.table_temperature_c[0], profile.table_temperature_c[-1]
    outside = (temps < low - TABLE_MARGIN_C) | (temps > high + TABLE_MARGIN_C)
    if not outside.any():
        return None
    return (
        f"{100 * outside.mean():.1f} % of the samples ({temps.min():.1f} to {temps.max():.1f} degC) "
        f"lie beyond the profile's temperature tables ({low:g} to {high:g} degC); there the parameters "
        "of the nearest table temperature were used"
    )


def run(args: argparse.Namespace) -> int:
    pipeline = load_pipeline(args.cell, args.qr, args.residual, args.estimator)
    pipeline.capacity = CapacitySettings() if args.online_capacity else None
    columns, recs = estimate_table(pipeline, args.input)
    if recs.screen.n_rejected:
        print(
            f"dosoc estimate: warning: skipped {recs.screen.n_rejected} row(s): {recs.screen.summary()}",
            file=sys.stderr,
        )
    if recs.gaps_clipped:
        print(
            f"dosoc estimate: warning: {recs.gaps_clipped} gap(s) longer than {MAX_DT_S:.0f} s "
            f"were clipped to {MAX_DT_S:.0f} s",
            file=sys.stderr,
        )
    if note := temperature_coverage_note(pipeline.profile, recs):
        print(f"dosoc estimate: warning: {note}", file=sys.stderr)
    if fallbacks := getattr(pipeline.residual, "fallbacks", 0):
        print(
            f"dosoc estimate: warning: the residual model gave {fallbacks} non-finite or out-of-bound "
            "correction(s); those samples carry the estimator's SOC",
            file=sys.stderr,
        )
    write_estimates(args.output, columns)
    n_records = len(recs.records)
    print(f"dosoc estimate: {len(columns['time_s'])} rows, {n_records} record(s) -> {args.output}")
    return 0
