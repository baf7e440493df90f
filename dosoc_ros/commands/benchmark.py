"""``dosoc benchmark synthetic|nasa|panasonic``: the tables and figures, regenerated from the shipped params.

synthetic and nasa reproduce the paper's tables; panasonic scores the estimators on the Panasonic
18650PF test drives at five temperatures, from a full and a mid start, beside published results.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dosoc_ros.paths import params_dir


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("benchmark", help="regenerate the paper's tables and figures (Markdown, JSON, PNG)")
    p.add_argument(
        "which",
        choices=("synthetic", "nasa", "panasonic"),
        help="synthetic Monte Carlo, NASA PCoE LOBO, or Panasonic 18650PF at five temperatures",
    )
    p.add_argument("-o", "--out-dir", required=True, help="folder for benchmark.md, benchmark.json and PNGs")
    p.add_argument("--quick", action="store_true", help="small, briefly trained version (seconds; for tests)")
    p.add_argument("--params", default=None, help="params folder to read (default: the shipped params/)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dosoc_ros.evaluation import figures, report  # matplotlib only when a benchmark runs
    from dosoc_ros.evaluation.benchmark_nasa import NasaSettings, run_nasa
    from dosoc_ros.evaluation.benchmark_panasonic import PanasonicSettings, run_panasonic
    from dosoc_ros.evaluation.benchmark_synthetic import SyntheticSettings, run_synthetic

    params = Path(args.params) if args.params else params_dir()
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if args.which == "synthetic":
        settings = SyntheticSettings.quick_run() if args.quick else SyntheticSettings.full()
        result = run_synthetic(params, settings, quiet=args.quiet)
        pngs = figures.synthetic_figures(result, out_dir)
    elif args.which == "nasa":
        settings = NasaSettings.quick_run() if args.quick else NasaSettings.full()
        result = run_nasa(params, settings, quiet=args.quiet)
        pngs = figures.nasa_figures(result, out_dir)
    else:
        settings = PanasonicSettings.quick_run() if args.quick else PanasonicSettings.full()
        result = run_panasonic(params, settings, quiet=args.quiet)
        pngs = figures.panasonic_figures(result, out_dir)
    written = report.write_report(result, out_dir, pngs)
    status = [t["status"] for t in result.report["targets"]]
    print(f"dosoc benchmark {args.which}: wrote {', '.join(str(p) for p in written)} and {len(pngs)} figures")
    print(", ".join(f"{status.count(s)} {s}" for s in ("pass", "fail", "missing")) + " (targets)")
    return 0
