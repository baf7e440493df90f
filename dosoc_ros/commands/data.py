"""``dosoc data``: export the built-in data sets as CSV in the ``dosoc estimate`` schema."""

from __future__ import annotations

import argparse

import numpy as np

from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.csv_table import write_estimates
from dosoc_ros.data.records import Record
from dosoc_ros.files import FileFormatError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("data", help="export NASA cycles or synthetic scenarios as CSV (with soc_true)")
    which = p.add_subparsers(dest="source", required=True, metavar="SOURCE")
    n = which.add_parser("nasa", help="NASA PCoE discharge cycles of one cell")
    n.add_argument("--cell", required=True, choices=nasa.CELLS)
    n.add_argument("--cycles", default="all", help="range such as 1-10, or all")
    n.add_argument("-o", "--output", required=True)
    n.set_defaults(func=export_nasa)
    s = which.add_parser("synthetic", help="synthetic scenarios by index")
    s.add_argument("--scenarios", default="0-9", help="range such as 0-9")
    s.add_argument("-o", "--output", required=True)
    s.set_defaults(func=export_synthetic)


def parse_range(text: str, last: int, first: int = 1) -> range:
    """``"3-7"`` -> range(3, 8); ``"all"`` -> the full range."""
    if text == "all":
        return range(first, last + 1)
    try:
        lo, _, hi = text.partition("-")
        out = range(int(lo), int(hi or lo) + 1)
    except ValueError:
        raise FileFormatError(f"range {text!r}: expected N, N-M or all") from None
    if not out or out.start < first or out.stop - 1 > last:
        raise FileFormatError(f"range {text!r}: must lie within {first}-{last}")
    return out


def write_records(path: str, records: list[Record], cycle_ids: list[int]) -> None:
    columns = {
        "cycle": np.concatenate([np.full(len(r), c) for r, c in zip(records, cycle_ids, strict=True)]),
        **{k: np.concatenate([getattr(r, k) for r in records]) for k in ("time_s", "current_a", "voltage_v")},
        "temperature_c": np.concatenate([r.temperature_c for r in records]),
        "soh": np.concatenate([np.full(len(r), r.soh) for r in records]),
        "soc0": np.concatenate([_first_only(r.soc0, len(r)) for r in records]),
        "soc_true": np.concatenate([r.soc_true for r in records]),
    }
    write_estimates(path, columns)


def _first_only(value: float | None, n: int) -> np.ndarray:
    """A column holding ``value`` on a record's first row only (empty elsewhere)."""
    out = np.full(n, np.nan)
    out[0] = np.nan if value is None else value
    return out


def export_nasa(args: argparse.Namespace) -> int:
    cycles = nasa.load_cell(args.cell)
    wanted = parse_range(args.cycles, len(cycles))
    records = [cycles[i - 1] for i in wanted]
    write_records(args.output, records, list(wanted))
    print(f"dosoc data: {len(records)} cycle(s) of {args.cell} -> {args.output}")
    return 0


def export_synthetic(args: argparse.Namespace) -> int:
    wanted = parse_range(args.scenarios, synthetic.N_SCENARIOS - 1, first=0)
    records = synthetic.make_scenarios(wanted)
    write_records(args.output, records, list(wanted))
    print(f"dosoc data: {len(records)} synthetic scenario(s) -> {args.output}")
    return 0
