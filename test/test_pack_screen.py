"""A pack's usual sample is accepted by array tests: the same verdicts and counts as each cell's screen.

:meth:`EkfStream._screen` accepts a sample of every cell at once when all are present, finite,
within the limits and after each cell's last time; anything else goes to the cells' screens
one by one. Checked against the screens alone on a pack stream with every kind of rejection.
"""

from __future__ import annotations

import math

import numpy as np

from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.data.synthetic import estimator_profile
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.stream import EkfStream

N_CELLS = 4


def pack_stream() -> EkfStream:
    profile = estimator_profile()
    limits = ScreenLimits(2.5, 4.3, 10.0, -30.0, 70.0)
    return EkfStream(Pipeline(profile, FilterConfig()), N_CELLS, limits, 600.0)


def samples() -> list[tuple]:
    """(stamp, I, V, T, present): usual samples, then one of each rejection, a repeat, a gap."""
    rng = np.random.default_rng(4)
    out = []
    for k in range(60):
        stamp = (1000 + k) * 10**9 + (900 * 10**9 if k >= 50 else 0)
        v = 3.7 + 0.05 * rng.standard_normal(N_CELLS)
        t = 25.0 + rng.standard_normal(N_CELLS)
        i = np.full(N_CELLS, 2.0 if k % 7 else -1.0)
        present = None
        if k == 10:
            v[1] = 5.0
        if k == 12:
            t[3] = math.nan
        if k == 14:
            i[:] = 11.0
        if k == 16:
            t[0] = 80.0
        if k == 18:
            present = np.array([True, False, True, True])
        if k == 20:
            stamp = out[-1][0]  # the same stamp again: time not increasing
        out.append((stamp, i, v, t, present))
    return out


def test_a_pack_sample_accepted_at_once_equals_each_cell_screened():
    fast, slow = pack_stream(), pack_stream()
    slow._admit_all = lambda *args: False
    verdicts = []
    admit_all = fast._admit_all
    fast._admit_all = lambda *args: verdicts.append(admit_all(*args)) or verdicts[-1]
    for stamp, i, v, t, present in samples():
        a = fast.step(stamp, i, v, t, None, present)
        b = slow.step(stamp, i, v, t, None, present)
        assert a.reasons == b.reasons and np.array_equal(a.accepted, b.accepted), stamp
        assert np.array_equal(a.ekf.soc, b.ekf.soc), stamp
    for x, y in zip(fast.screens, slow.screens, strict=True):
        assert (x.last_time_s, x.accepted, x.rejected) == (y.last_time_s, y.accepted, y.rejected)
    assert sum(s.n_rejected for s in fast.screens) >= 6 and 40 < sum(verdicts) < len(verdicts)
