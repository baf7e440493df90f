"""Records that start mid-run: what a BMS meets after a reset, for ``dosoc train qr --mid-starts``.

The training records of a data set usually start at rest, often full (NASA: right after a
CC-CV charge, with ``soc0 = 1``), so the filter begins from a known or well-read SOC and a
Q/R fitted on them never has to recover from a wrong start. A copy of a record cut at a
random sample, without its SOC hint, makes the filter take its first SOC from the OCV lookup
of a sample under load, as after a controller reset. The copy keeps the record's SOH, rest
and SOH measurement flag (the cell has not changed), and its reference SOC from the cut on.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import Record

#: The cut is drawn uniformly in this fraction of a record's samples.
CUT_RANGE = (0.1, 0.9)
#: Records shorter than this many samples give no mid-run copies.
MIN_SAMPLES = 20


def cut_record(record: Record, start: int, tag: str) -> Record:
    """``record`` from sample ``start`` on, with no known initial SOC."""
    return record.from_sample(start, f"{record.name}_{tag}", {**record.meta, "mid_start_sample": int(start)})


def mid_start_records(records: list[Record], copies: int, seed: int) -> list[Record]:
    """``copies`` mid-run copies of each record long enough, cut at seeded random samples."""
    rng = np.random.default_rng(seed)
    out = []
    for record in records:
        n = len(record)
        if n < MIN_SAMPLES:
            continue
        low, high = (int(f * n) for f in CUT_RANGE)
        for j, start in enumerate(rng.integers(low, high, size=copies)):
            out.append(cut_record(record, int(start), f"mid{j}"))
    return out
