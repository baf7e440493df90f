"""The memory benchmark of ``dosoc estimate`` (issue 10, item 10) runs and reports its figure."""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.evaluation.bench import estimate_memory as bench


def test_the_file_has_the_shape_asked_for(tmp_path):
    shape = bench.FileShape(n_rows=2500, long_rows=1000, short_rows=600)
    assert shape.record_lengths() == [1000, 600, 600, 300]
    path = bench.write_file(tmp_path / "f.csv", shape)
    table = read_table(path)
    records = split_records(table, 2.0).records
    assert [len(r) for r in records] == shape.record_lengths()
    assert all(np.all(np.diff(r.time_s) > 0) for r in records)


def test_a_small_run_reports_the_peak_rss_of_dosoc_estimate_not_of_its_caller(tmp_path):
    ballast = np.ones(60_000_000)  # 480 MB in this process: not the child's
    ballast[::512] = 2.0
    result = bench.measure(bench.FileShape(n_rows=3000, long_rows=2000, short_rows=500), workdir=tmp_path)
    assert result["rows"] == 3000 and result["records"] == 3
    assert 30.0 < result["peak_rss_mb"] < bench.TARGET_PEAK_RSS_MB and result["meets_target"]
    assert ballast.sum() > 0
