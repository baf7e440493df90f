"""Write results/flat_ocv: the flat-OCV family with hysteresis (dosoc_ros.evaluation.benchmark_flat_ocv).

.venv/bin/python scripts/flat_ocv.py [-o results/flat_ocv]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dosoc_ros.evaluation.benchmark_flat_ocv import evaluate, markdown
from dosoc_ros.files import atomic_write_bytes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=Path("results/flat_ocv"))
    args = parser.parse_args()
    results = {start: evaluate(start) for start in ("full", "mid")}
    args.output.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.output / "benchmark.json", json.dumps(results, indent=1).encode())
    report = markdown(results)
    atomic_write_bytes(args.output / "benchmark.md", report.encode())
    print(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
