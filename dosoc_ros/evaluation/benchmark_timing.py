"""Online cost of each method (Table 6): wall time per sample, median over repeats.

Two figures per method, because the paper's "per sample" mixes them:

- streaming: one record, one sample at a time, through the code path a node runs
  (each estimator's ``step``; for DO-EKFRes the online pipeline with its feature window and
  residual correction): the latency a BMS
  sees per measurement. Reported also per scenario (times the record's length).
- batched: every evaluation record at once, vectorised over records: the cost of the
  offline tools, divided by the number of real samples.

Both are printed figures, never asserted: timings on a shared 2-core machine vary.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.evaluation.benchmark import Method
from dosoc_ros.evaluation.timing import seconds_per_call


def batched_us_per_sample(method: Method, batch: SequenceBatch, repeats: int) -> float:
    """Median over ``repeats`` of the whole-batch wall time, per real sample, in microseconds."""
    samples = int(batch.length.sum())
    times = seconds_per_call(lambda: method.run(batch), repeats, warmup=0)
    return 1e6 * float(np.median(times)) / samples


def streaming_us_per_sample(
    method: Method, batch: SequenceBatch, n_records: int, repeats: int, max_samples: int | None
) -> float | None:
    """Median over records and repeats of the one-sample-at-a-time wall time per sample (us)."""
    if method.stream is None:
        return None
    per_sample = []
    for row in range(min(n_records, batch.n_sequences)):
        one = _truncated(batch.take(np.array([row])), max_samples)
        method.stream(_truncated(one, 10))  # warm-up: first calls pay for imports and caches
        times = seconds_per_call(lambda one=one: method.stream(one), repeats, warmup=0)
        per_sample.extend(t / one.n_steps for t in times)
    return 1e6 * float(np.median(per_sample))


def _truncated(one: SequenceBatch, max_samples: int | None) -> SequenceBatch:
    """The first ``max_samples`` real samples of a one-record batch."""
    n = int(one.length[0]) if max_samples is None else min(int(one.length[0]), max_samples)
    return SequenceBatch(
        names=one.names,
        time_s=one.time_s[:, :n],
        current_a=one.current_a[:, :n],
        voltage_v=one.voltage_v[:, :n],
        temperature_c=one.temperature_c[:, :n],
        soh=one.soh,
        length=np.array([n]),
        soc_true=None if one.soc_true is None else one.soc_true[:, :n],
        soc0=one.soc0,
    )


def timing_table(
    methods: list[Method],
    batch: SequenceBatch,
    repeats: int,
    stream_records: int,
    stream_samples: int | None,
) -> dict[str, dict]:
    """Table 6 rows: streaming ms per scenario and us per sample, batched us per sample, parameters."""
    samples_per_record = float(np.mean(batch.length))
    rows = {}
    for method in methods:
        if not method.available:
            rows[method.name] = {"available": False, "trainable_parameters": None}
            continue
        stream_us = streaming_us_per_sample(method, batch, stream_records, repeats, stream_samples)
        rows[method.name] = {
            "available": True,
            "streaming_us_per_sample": stream_us,
            "streaming_ms_per_scenario": None if stream_us is None else stream_us * samples_per_record / 1e3,
            "batched_us_per_sample": batched_us_per_sample(method, batch, repeats),
            "trainable_parameters": method.trainable_parameters,
            "offline_seconds": method.offline_seconds,
        }
    return rows
