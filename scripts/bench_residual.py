"""Print how long one residual correction takes: one window (a node, one cell) and 1024 windows.

Usage: ``.venv/bin/python scripts/bench_residual.py [MODEL.pt] [--repeats N]``. Figures are
printed, never asserted: timings on a shared machine vary. The windows are real DO-EKF
feature windows of a synthetic scenario.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.pipeline import load_pipeline
from dosoc_ros.estimation.residual import load_residual
from dosoc_ros.paths import params_dir


def median_ms(call, windows: np.ndarray, repeats: int) -> float:
    call(windows)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call(windows)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("model", nargs="?", default=str(params_dir() / "synthetic" / "residual.pt"))
    p.add_argument("--repeats", type=int, default=50)
    args = p.parse_args()
    folder = params_dir() / "synthetic"
    pipeline = load_pipeline(str(folder / "cell.yaml"), str(folder / "qr.yaml"))
    features = pipeline.run(SequenceBatch.from_records(synthetic.make_scenarios(range(2)))).features
    for threads in (1, 2):
        model = load_residual(args.model, threads=threads)
        w = model.window
        ends = np.resize(np.arange(w - 1, features.shape[1]), 1024)
        windows = np.stack([features[i % 2, e - w + 1 : e + 1] for i, e in enumerate(ends)])
        one = median_ms(model.correct, windows[:1], args.repeats)
        many = median_ms(model.correct, windows, max(3, args.repeats // 10))
        print(
            f"threads {threads}: one window {one:.3f} ms; 1024 windows {many:.1f} ms "
            f"({1e3 * many / 1024:.1f} us per window)"
        )


if __name__ == "__main__":
    main()
