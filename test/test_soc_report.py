"""A recorded run's report without ROS: stamps every estimator has, cycles split at long gaps, RMSE."""

from __future__ import annotations

import numpy as np
import pytest

from dosoc_ros.estimation.soc_report import make_report, plot_report
from dosoc_ros.files import FileFormatError

S = 10**9


def test_report_matches_by_stamp_and_splits_cycles_at_long_gaps(tmp_path):
    stamps = [0, 10 * S, 20 * S, 5000 * S, 5010 * S]
    truth = dict(zip(stamps, [1.0, 0.9, 0.8, 1.0, 0.9], strict=True))
    good = {s: v + 0.01 for s, v in truth.items()}
    gappy = {s: v - 0.02 for s, v in truth.items() if s != 10 * S}  # one estimate missing
    report = make_report(truth, {"good": good, "gappy": gappy})
    assert report.stamps_ns.tolist() == [0, 20 * S, 5000 * S, 5010 * S]
    assert [c.tolist() for c in report.cycles] == [[0, 1], [2, 3]]
    assert report.rmse("good") == pytest.approx(0.01)
    assert report.mean_cycle_rmse("gappy") == pytest.approx(0.02)
    assert "gappy" in report.table()
    assert plot_report(report, tmp_path / "soc.png", "t").read_bytes()[:4] == b"\x89PNG"


def test_a_run_without_common_samples_is_refused():
    with pytest.raises(FileFormatError, match="no sample"):
        make_report({0: 1.0}, {"late": {S: 0.9}})
    assert np.isfinite(make_report({0: 1.0}, {"x": {0: 0.5}}).rmse("x"))
