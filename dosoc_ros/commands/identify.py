"""``dosoc identify``: fit a cell profile (OCV, R0, R1, C1, k_T, SOH forecast) from training data only."""

from __future__ import annotations

import argparse

from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.provenance import provenance
from dosoc_ros.training.identify import identify_profile


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("identify", help="identify a cell profile from training data")
    add_data_arguments(p, cell_required=False)
    p.add_argument("--capacity-ah", type=float, default=2.0, help="nominal capacity of the cell (Ah)")
    p.add_argument("--t-ref-c", type=float, default=25.0, help="reference temperature of the profile")
    p.add_argument("--name", default="identified")
    p.add_argument("-o", "--output", required=True, help="cell profile YAML to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    data = training_data(args, capacity_ah=args.capacity_ah)
    result = identify_profile(data.train, args.capacity_ah, t_ref_c=args.t_ref_c, name=args.name)
    prov = provenance()
    kt_note = "fitted" if result.fitted_temp_coeff else "not identifiable (fixed to 0)"
    header = "\n".join(
        [
            f"Written by: {prov['command']}",
            f"Revision: {prov['git_revision']}  ({prov['created_utc']})",
            f"Fitted on: {data.description}",
            f"Voltage fit RMSE: {1000 * result.rmse_v:.1f} mV, RC time constant {result.tau_s:.1f} s, "
            f"temperature coefficient {kt_note}",
            result.forecast_note(),
        ]
    )
    result.profile.save(args.output, header=header)
    print(
        f"dosoc identify: {args.output} "
        f"(fit RMSE {1000 * result.rmse_v:.1f} mV over {len(data.train)} records; {result.forecast_note()})"
    )
    return 0
