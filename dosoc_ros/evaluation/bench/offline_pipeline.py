"""Whole offline DO-EKFRes cost: microseconds per sample of :meth:`Pipeline.run`.

EKF, features and the windowed residual correction of every sample of the synthetic
final-validation scenarios, the same call ``dosoc estimate`` and ``dosoc benchmark`` make.
The paper reports 93.5 us per sample for DO-EKFRes.
"""

from __future__ import annotations

import time

from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.pipeline import Pipeline


def us_per_sample(pipeline: Pipeline, batch: SequenceBatch) -> float:
    """One timed ``Pipeline.run`` over ``batch``, per real sample (us)."""
    start = time.perf_counter()
    pipeline.run(batch)
    return 1e6 * (time.perf_counter() - start) / int(batch.length.sum())


def measure(pipeline: Pipeline, records: list[Record], repeats: int) -> tuple[list[float], dict]:
    """``repeats`` us-per-sample figures (after one warm-up run on one record) and what was run."""
    batch = SequenceBatch.from_records(records)
    us_per_sample(pipeline, SequenceBatch.from_records(records[:1]))
    values = [us_per_sample(pipeline, batch) for _ in range(repeats)]
    return values, {"scenarios": len(records), "samples": int(batch.length.sum())}
