"""Whole offline DO-EKFRes cost: microseconds per sample of :meth:`Pipeline.run`, and its accuracy.

EKF, features and the residual correction of every sample of the synthetic final-validation
scenarios, the same call ``dosoc estimate`` and ``dosoc benchmark`` make: the paper's BiLSTM
(every window of the run in chunks, on every core unless told otherwise) or a streaming network
(whole records). The paper reports 93.5 us per sample for DO-EKFRes. The same runs give the
mean per-scenario SOC RMSE, the synthetic benchmark's Table 1 figure when all 30 scenarios
are run, so a faster network's accuracy is measured beside its speed.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.evaluation.timing import timed


def us_per_sample(pipeline: Pipeline, batch: SequenceBatch) -> tuple[float, np.ndarray]:
    """One timed ``Pipeline.run`` over ``batch``: us per real sample, and the final SOC."""
    out, seconds = timed(lambda: pipeline.run(batch))
    return 1e6 * seconds / int(batch.length.sum()), out.soc


def measure(pipeline: Pipeline, records: list[Record], repeats: int) -> tuple[list[float], dict]:
    """``repeats`` us-per-sample figures (after one warm-up run on one record) and what was run,
    with the mean per-scenario RMSE (%) of the estimate."""
    batch = SequenceBatch.from_records(records)
    us_per_sample(pipeline, SequenceBatch.from_records(records[:1]))
    runs = [us_per_sample(pipeline, batch) for _ in range(repeats)]
    rmse_pct = 100.0 * float(metrics.per_sequence(batch, runs[-1][1]).mean())
    return [us for us, _ in runs], {
        "scenarios": len(records),
        "samples": int(batch.length.sum()),
        "rmse_pct": rmse_pct,
    }
