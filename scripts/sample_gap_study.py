"""A logger that stops under load: what a gap in the samples costs the shipped filter.

    .venv/bin/python scripts/sample_gap_study.py      # about 20 s on 2 cores

On each held-out Panasonic test drive (full start, ``soc0`` given) 600 s of samples are taken
out at 40 % of the file (under load in every drive), as a logger or a CAN link that drops out
would. The filters integrate 60 s of a gap (Appendix B.6); the rest of the charge is not counted.
Printed per drive: the DO-EKF's RMSE after the gap and its error at the end, with the SOC
variance widened by what the gap may have moved (the loop's rule, ``widen_for_gaps``) and
without (the gap only clipped), and the share of samples after the gap whose error lies within
two published standard deviations.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data import panasonic
from dosoc_ros.data.records import MAX_DT_S, Record, SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.pipeline import load_pipeline
from dosoc_ros.paths import params_dir

HOLE_S = 600.0
AT_FRACTION = 0.4


def with_hole(record: Record) -> Record:
    """``record`` without the samples of ``HOLE_S`` from ``AT_FRACTION`` of its rows."""
    t0 = record.time_s[int(AT_FRACTION * len(record))]
    keep = (record.time_s < t0) | (record.time_s >= t0 + HOLE_S)
    channels = {k: getattr(record, k)[keep] for k in ("time_s", "current_a", "voltage_v", "temperature_c")}
    return Record(
        name=record.name, soh=record.soh, soc0=record.soc0, soc_true=record.soc_true[keep], **channels
    )


def run(pipeline, batch: SequenceBatch, widen: bool):
    """The filter over ``batch`` by the offline loop, its gaps widened or only clipped."""
    ekf = pipeline.make_estimator()
    estimator.start_records(ekf, batch)
    samples = (batch.current_a, batch.voltage_v, batch.temperature_c, batch.dt_s)
    uncounted = batch.uncounted_ah if widen else None
    return estimator.stack(list(estimator.steps(ekf, samples, batch.mask, batch.soh, None, uncounted)))


def main() -> int:
    folder = params_dir() / "panasonic_18650pf"
    pipeline = load_pipeline(str(folder / "cell.yaml"), str(folder / "qr.yaml"), None, "do_ekf")
    records = [with_hole(panasonic.load_file(f)) for f in panasonic.evaluation_files()]
    print(f"{HOLE_S:.0f} s taken out at {100 * AT_FRACTION:.0f} % of each test drive; DO-EKF, {folder.name}")
    print(f"{'drive':<28} {'after gap RMSE %':>22} {'end error %':>18} {'within 2 std %':>18}")
    pair = f"{'clipped':>8} {'widened':>9}"
    print(f"{'':<28} {'clipped':>10} {'widened':>11} {pair} {pair}")
    totals = []
    for record in records:
        batch = SequenceBatch.from_records([record]).forecast(pipeline.profile)
        k = int(np.flatnonzero(np.diff(record.time_s) > MAX_DT_S)[0]) + 1
        row = []
        for widen in (False, True):
            out = run(pipeline, batch, widen)
            err = out.soc[0, k:] - record.soc_true[k:]
            within = np.abs(err) <= 2.0 * out.soc_std[0, k:]
            row.append((100 * np.sqrt(np.mean(err**2)), 100 * err[-1], 100 * within.mean()))
        (r0, e0, c0), (r1, e1, c1) = row
        totals.append((r0, r1))
        print(f"{record.name:<28} {r0:>10.2f} {r1:>11.2f} {e0:>+8.2f} {e1:>+9.2f} {c0:>8.1f} {c1:>9.1f}")
    mean = np.mean(totals, axis=0)
    print(f"{'mean':<28} {mean[0]:>10.2f} {mean[1]:>11.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
