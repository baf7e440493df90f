"""Online capacity on synthetic partial cycling of faded cells: SOH found and SOC error with and without it.

    .venv/bin/python scripts/partial_cycles.py [--records 8]

Each record (dosoc_ros/data/partial_cycles.py) is a faded cell whose record says SOH 1; the
shipped synthetic profile and Q/R run it as `dosoc estimate` does, once with the record's SOH
and once with the online capacity (`dosoc estimate --online-capacity`).
"""

from __future__ import annotations

import argparse

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import partial_cycles
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.capacity import RestCapacityEstimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.paths import params_dir


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=8)
    args = parser.parse_args()
    records = partial_cycles.make_records(args.records)
    profile = CellProfile.load(params_dir() / "synthetic" / "cell.yaml")
    config = FilterConfig.load(params_dir() / "synthetic" / "qr.yaml")
    batch = SequenceBatch.from_records(records)
    rmse, tracker = {}, None
    for name in ("do_ekf", "coulomb"):
        for online in (False, True):
            run_tracker = RestCapacityEstimator(profile, batch.soh) if online else None
            out = estimator.run(make_estimator(name, profile, config), batch, capacity=run_tracker)
            rmse[name, online] = 100 * metrics.per_sequence(batch, out.soc)
            tracker = run_tracker or tracker
    print("| Record | Hours | True SOH | Online SOH (± std) | Readings | DO-EKF RMSE (%) | online |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for i, rec in enumerate(records):
        print(
            f"| {rec.name} | {rec.time_s[-1] / 3600:.1f} | {rec.meta['true_soh']:.3f} | "
            f"{tracker.soh[i]:.3f} ± {tracker.soh_std[i]:.3f} | {tracker.readings[i]} | "
            f"{rmse['do_ekf', False][i]:.3f} | {rmse['do_ekf', True][i]:.3f} |"
        )
    error = np.abs(tracker.soh - np.array([r.meta["true_soh"] for r in records]))
    print(f"\nSOH error: mean {100 * error.mean():.2f} points, largest {100 * error.max():.2f}")
    for name in ("do_ekf", "coulomb"):
        print(
            f"{name}: mean RMSE {rmse[name, False].mean():.3f} % with the record's SOH, "
            f"{rmse[name, True].mean():.3f} % with the online capacity"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
