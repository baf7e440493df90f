"""One door for the Panasonic set: `dosoc estimate` on `dosoc data panasonic`'s export gives the
benchmark's per-record RMSE (full and mid-run starts)."""

from __future__ import annotations

import numpy as np
import pytest
from export_rmse import per_cycle_rmse

from dosoc_ros.cli import main
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.filter_files import load_filter_files
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.paths import params_dir

NAMES = ["pan18650pf_m10C_US06", "pan18650pf_25C_HWFET_a"]
FOLDER = params_dir() / "panasonic_18650pf"


@pytest.mark.parametrize("start", panasonic.STARTS)
def test_estimate_on_the_export_equals_the_benchmark(tmp_path, start):
    export, out = tmp_path / "pan.csv", tmp_path / "soc.csv"
    assert main(["data", "panasonic", "--files", *NAMES, "--start", start, "-o", str(export)]) == 0
    cell, qr = FOLDER / "cell.yaml", FOLDER / "qr.yaml"
    assert main(["estimate", str(export), "-o", str(out), "--cell", str(cell), "--qr", str(qr)]) == 0
    cli = per_cycle_rmse(export, out)
    batch = SequenceBatch.from_records([panasonic.load_file(n, start) for n in NAMES])
    method = bm.pipeline_method(bm.DO_EKF, load_filter_files(str(cell), str(qr)), "shipped", 3)
    benchmark = metrics.per_sequence(batch, bm.evaluate([method], batch).soc[bm.DO_EKF])
    np.testing.assert_allclose(cli, benchmark, rtol=1e-6, atol=1e-7)
