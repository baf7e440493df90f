"""The options that say what a measurement CSV's columns do not (shared by ``dosoc estimate`` and
the training commands): the sign of its current, and the temperature where it has none."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from dosoc_ros.commands.arg_types import finite_float
from dosoc_ros.data.csv_table import ReadOptions


def add_read_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--current-positive",
        choices=("discharge", "charge"),
        default="discharge",
        help="which way the files' current counts positive (default discharge, the core's convention; "
        "charge: as Arbin, Neware, BioLogic and BatteryState log it, negated on reading)",
    )
    p.add_argument(
        "--temperature-c",
        type=finite_float,
        help="the cell temperature, degC, where a file gives none: no temperature column, or empty "
        "fields before the first measured one (after it the last measured holds, as ekf_node's "
        "assumed_temperature_c); without it a file with no temperature column is refused and the "
        "rows before its first temperature are skipped",
    )


def read_options(args: argparse.Namespace) -> ReadOptions:
    """The :class:`~dosoc_ros.data.csv_table.ReadOptions` of :func:`add_read_arguments`; what reading
    a file tells (a cycler's steps joined, its current signed by its state) goes to stderr as the
    command's notes and warnings do."""
    sign = -1.0 if args.current_positive == "charge" else 1.0
    return ReadOptions(
        sign, args.temperature_c, tell=_on_stderr(f"dosoc {getattr(args, 'command', '')}".strip())
    )


def _on_stderr(prefix: str) -> Callable[[str, str], None]:
    """``tell(kind, text)`` printing ``<prefix>: <kind>: <text>`` on stderr."""

    def tell(kind: str, text: str) -> None:
        print(f"{prefix}: {kind}: {text}", file=sys.stderr)

    return tell
