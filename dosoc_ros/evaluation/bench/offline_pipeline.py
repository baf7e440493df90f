"""Whole offline DO-EKFRes cost: microseconds per sample of :meth:`Pipeline.run`.

EKF, features and the windowed residual correction of every sample of the synthetic
final-validation scenarios, the same call ``dosoc estimate`` and ``dosoc benchmark`` make.
The paper reports 93.5 us per sample for DO-EKFRes.
"""

from __future__ import annotations

from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.evaluation.timing import timed


def us_per_sample(pipeline: Pipeline, batch: SequenceBatch) -> float:
    """One timed ``Pipeline.run`` over ``batch``, per real sample (us)."""
    return 1e6 * timed(lambda: pipeline.run(batch))[1] / int(batch.length.sum())


def measure(pipeline: Pipeline, records: list[Record], repeats: int) -> tuple[list[float], dict]:
    """``repeats`` us-per-sample figures (after one warm-up run on one record) and what was run."""
    batch = SequenceBatch.from_records(records)
    us_per_sample(pipeline, SequenceBatch.from_records(records[:1]))
    values = [us_per_sample(pipeline, batch) for _ in range(repeats)]
    return values, {"scenarios": len(records), "samples": int(batch.length.sum())}
