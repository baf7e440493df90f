"""``dosoc profile``: write the built-in synthetic cell profiles, or check any profile file."""

from __future__ import annotations

import argparse
from pathlib import Path

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("profile", help="write the synthetic cell profiles or validate a profile file")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    w = actions.add_parser("synthetic", help="write cell.yaml (estimator) and cell_reference.yaml (truth)")
    w.add_argument("-o", "--out-dir", default="params/synthetic")
    w.set_defaults(func=write_synthetic)
    c = actions.add_parser("check", help="load a profile and print its effective parameters")
    c.add_argument("path")
    c.set_defaults(func=check)


def write_synthetic(args: argparse.Namespace) -> int:
    out = Path(args.out_dir)
    header = "Written by: dosoc profile synthetic -o {out}\n{what}"
    synthetic.estimator_profile().save(
        out / "cell.yaml",
        header=header.format(out=out, what="Estimator cell: the paper's deliberate mismatch."),
    )
    synthetic.reference_profile().save(
        out / "cell_reference.yaml", header=header.format(out=out, what="Reference (true) cell, Appendix A.")
    )
    print(f"dosoc profile: wrote {out / 'cell.yaml'} and {out / 'cell_reference.yaml'}")
    return 0


def check(args: argparse.Namespace) -> int:
    profile = CellProfile.load(args.path)
    print(
        f"{args.path}: {profile.name}, {profile.capacity_ah} Ah, R0 {profile.r0_ohm} ohm, "
        f"R1 {profile.r1_ohm} ohm, C1 {profile.c1_farad} F, OCV {profile.ocv.v_min}-{profile.ocv.v_max} V"
        + (
            f", hysteresis {1000 * profile.hysteresis_v:g} mV at rate {profile.hysteresis_rate:g}"
            if profile.has_hysteresis
            else ""
        )
        + temperature_summary(profile)
    )
    return 0


def temperature_summary(profile: CellProfile) -> str:
    """How the profile carries temperature, and where it was fitted, as a tail of the check line."""
    parts = []
    if profile.has_temperature_tables:
        parts.append(f"tables at {', '.join(f'{t:g}' for t in profile.table_temperature_c)} degC")
    if profile.has_temperature_law:
        parts.append(f"resistances Arrhenius with B {profile.resistance_activation_k:g} K")
    if profile.fit_temperature_c:
        low, high = profile.fit_temperature_c
        parts.append(f"fitted at {low:g} to {high:g} degC")
    if profile.extrapolates_resistances:
        parts.append(f"resistances Arrhenius with B {profile.extrapolation_activation_k:g} K beyond")
    return "".join(f", {p}" for p in parts)
