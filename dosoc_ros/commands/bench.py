"""``dosoc bench``: speed and scale (EKF, residual, offline pipeline, train qr, ROS) as JSON and Markdown."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from dosoc_ros.commands.arg_types import positive_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="measure speed and scale against the targets and the paper")
    p.add_argument("-o", "--out-dir", default="results/bench", help="folder for bench.json and bench.md")
    p.add_argument(
        "--quick", action="store_true", help="sizes cut to seconds (CI: every figure, not its value)"
    )
    p.add_argument(
        "--repeats", type=positive_int, default=None, help="repeats per figure (default 5; quick 3)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dosoc_ros.evaluation.bench.report import complete, write_report
    from dosoc_ros.evaluation.bench.suite import BenchSettings, run_bench
    from dosoc_ros.provenance import provenance

    if args.quick:
        settings = BenchSettings.quick_run(args.repeats or 3)
    else:
        settings = BenchSettings.full(args.repeats or 5)
    start = time.perf_counter()

    def say(what: str) -> None:
        if not args.quiet:
            print(f"dosoc bench [{time.perf_counter() - start:6.1f} s]: {what}", file=sys.stderr)

    result = run_bench(settings, say)
    result = complete({"quick": settings.quick, **result, "provenance": provenance(), "seconds": 0.0})
    result["seconds"] = round(time.perf_counter() - start, 1)
    written = write_report(result, Path(args.out_dir))
    status = [t["status"] for t in result["targets"]]
    print(f"dosoc bench: wrote {', '.join(str(p) for p in written)}")
    print(", ".join(f"{status.count(s)} {s}" for s in ("pass", "miss", "missing")) + " (targets)")
    if "error" in result["figures"].get("ros", {}):
        print("dosoc bench: the ROS figures are missing (see the report)", file=sys.stderr)
        return 1
    return 0
