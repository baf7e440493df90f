"""Compare the residual networks on every benchmark: the paper's BiLSTM, it in int8, and the streaming GRU.

    python scripts/compare_residual_arch.py -o results/residual_arch          # full benchmarks
    python scripts/compare_residual_arch.py --quick -o /tmp/arch              # a minute, for a check

See :mod:`dosoc_ros.evaluation.residual_arch`. The Panasonic folder ships a GRU as residual.pt and
the BiLSTM beside it (params/panasonic_18650pf/residual_bilstm.pt: the GRU's command of
README's "Shipped parameters" without --arch gru). The synthetic and NASA GRU files are made by::

    dosoc train residual --arch gru --dataset synthetic --cell params/synthetic/cell.yaml \\
        --qr params/synthetic/qr.yaml -o params/synthetic/residual_gru.pt
    dosoc train residual --arch gru --batch-size 16 --dataset nasa --test-cell CELL \\
        --cell params/nasa/folds/CELL/cell.yaml --qr params/nasa/folds/CELL/qr.yaml \\
        --features current_a soh soh_delta time_norm dv_dt_v_per_s di_dt_a_per_s discharged_ah soc_do \\
        -o params/nasa/folds/CELL/residual_gru.pt
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dosoc_ros.evaluation.residual_arch import compare  # noqa: E402
from dosoc_ros.paths import params_dir  # noqa: E402


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("-o", "--out-dir", default="results/residual_arch")
    p.add_argument("--params", default=None, help="parameter tree (default: the package's params/)")
    which = ("synthetic", "nasa", "panasonic")
    p.add_argument("--benchmarks", nargs="+", choices=which, default=list(which))
    p.add_argument(
        "--quick", action="store_true", help="the benchmarks' quick settings (figures not meaningful)"
    )
    args = p.parse_args(argv)
    start = time.perf_counter()

    def log(line: str) -> None:
        print(f"[{time.perf_counter() - start:6.0f} s] {line}", file=sys.stderr)

    command = "python scripts/compare_residual_arch.py " + shlex.join(argv)
    params = Path(args.params) if args.params else params_dir()
    written = compare(params, Path(args.out_dir), tuple(args.benchmarks), args.quick, command.strip(), log)
    print(
        f"compare_residual_arch: wrote {', '.join(map(str, written))} ({time.perf_counter() - start:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
