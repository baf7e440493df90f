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


def measure(pipelines: dict[str, Pipeline], records: list[Record], repeats: int) -> tuple[dict, dict]:
    """Per pipeline, ``repeats`` us-per-sample figures and the mean per-scenario RMSE (%), with what
    was run.

    Each pipeline first runs once on one record (warm-up); then every repeat runs all pipelines in
    turn, so a change of the machine's load between repeats touches every pipeline alike and
    their medians stay comparable on a shared machine.
    """
    batch = SequenceBatch.from_records(records)
    for pipeline in pipelines.values():
        us_per_sample(pipeline, SequenceBatch.from_records(records[:1]))
    times: dict[str, list[float]] = {name: [] for name in pipelines}
    last: dict[str, np.ndarray] = {}
    for _ in range(repeats):
        for name, pipeline in pipelines.items():
            us, last[name] = us_per_sample(pipeline, batch)
            times[name].append(us)
    rmse_pct = {name: 100.0 * float(metrics.per_sequence(batch, soc).mean()) for name, soc in last.items()}
    return {"us_per_sample": times, "rmse_pct": rmse_pct}, {
        "scenarios": len(records),
        "samples": int(batch.length.sum()),
        "order": "interleaved: each repeat runs every pipeline in turn",
    }
