"""The residual correction held where the filter already knows its SOC (``min_filter_soc_std``).

A model file says below which filter SOC standard deviation its correction is held at zero; the
offline pipeline, the online estimator (one cell and many) and the residual node's window all
hold it alike, from the filter's own ``sqrt(P_SOC)`` (``EkfOutput.filter_soc_std``), not from
the calibrated ``soc_std`` it publishes.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline, held_where_known
from dosoc_ros.estimation.residual import fit_scaling, load_residual, model_metadata, save_residual, to_bytes
from dosoc_ros.estimation.residual_streaming import StreamingResidualModel, streaming_net
from dosoc_ros.estimation.std_calibration import StdCalibration
from dosoc_ros.files import FileFormatError

WINDOW = 30
STEPS = 400


@pytest.fixture(scope="module")
def batch():
    return SequenceBatch.from_records(synthetic.make_scenarios([3, 4]))


@pytest.fixture(scope="module")
def net(batch):
    features = Pipeline(synthetic.estimator_profile(), FilterConfig()).run(batch).features
    torch.manual_seed(0)
    return streaming_net("gru", *fit_scaling(features), WINDOW, 0.03, 16, 1, (16,)).eval()


def model(net, floor: float) -> StreamingResidualModel:
    return StreamingResidualModel(net, model_metadata(net, min_filter_soc_std=floor))


@pytest.fixture(scope="module")
def unheld(batch, net):
    return Pipeline(synthetic.estimator_profile(), FilterConfig(), model(net, 0.0)).run(batch)


@pytest.fixture(scope="module")
def floor(unheld):
    """A floor that holds about half of the corrected samples of the first ``STEPS``."""
    return float(np.median(unheld.ekf.filter_soc_std[:, WINDOW:STEPS]))


def test_the_floor_is_stored_in_the_model_file_and_checked_on_load(tmp_path, net):
    assert (
        load_residual(save_residual(tmp_path / "a.pt", net, min_filter_soc_std=0.002)).min_filter_soc_std
        == 0.002
    )
    assert load_residual(save_residual(tmp_path / "b.pt", net)).min_filter_soc_std == 0.0
    older = {k: v for k, v in model_metadata(net).items() if k != "min_filter_soc_std"}
    (tmp_path / "older.pt").write_bytes(to_bytes(net, metadata=older))
    assert load_residual(tmp_path / "older.pt").min_filter_soc_std == 0.0  # files before it never held
    for bad in (-0.001, 1.5, "0.1"):
        (tmp_path / "bad.pt").write_bytes(to_bytes(net, metadata={**older, "min_filter_soc_std": bad}))
        with pytest.raises(FileFormatError, match=r"bad\.pt: min_filter_soc_std must be in \[0, 1\)"):
            load_residual(tmp_path / "bad.pt")


def test_offline_the_correction_is_zero_exactly_where_the_filter_std_is_below_the_floor(
    batch, net, unheld, floor
):
    held = Pipeline(synthetic.estimator_profile(), FilterConfig(), model(net, floor)).run(batch)
    below = unheld.ekf.filter_soc_std < floor
    np.testing.assert_array_equal(held.ekf.soc, unheld.ekf.soc)
    np.testing.assert_array_equal(held.correction, np.where(below, 0.0, unheld.correction))
    corrected = unheld.correction != 0.0
    assert np.any(below & corrected) and np.any(~below & corrected)
    lo, hi = FilterConfig().soc_bounds
    np.testing.assert_array_equal(held.soc, np.clip(held.ekf.soc + held.correction, lo, hi))


@pytest.mark.parametrize("n_cells", [1, 2])
def test_online_holds_what_offline_holds(batch, net, unheld, floor, n_cells):
    pipeline = Pipeline(synthetic.estimator_profile(), FilterConfig(), model(net, floor))
    rows = slice(0, n_cells)
    offline = np.where(unheld.ekf.filter_soc_std < floor, 0.0, unheld.correction)[rows, :STEPS]
    online = pipeline.online(n_cells)
    ekf = pipeline.make_estimator()
    first = (
        batch.voltage_v[rows, 0],
        batch.current_a[rows, 0],
        batch.temperature_c[rows, 0],
        batch.soh[rows],
    )
    online.start_record(np.ones(n_cells, dtype=bool), ekf.initial_soc(*first))
    steps = [
        online.step(
            batch.current_a[rows, k],
            batch.voltage_v[rows, k],
            batch.temperature_c[rows, k],
            batch.dt_s[rows, k],
            batch.soh[rows],
        ).correction
        for k in range(STEPS)
    ]
    got = np.stack(steps, axis=1)
    np.testing.assert_array_equal(got == 0.0, offline == 0.0)
    np.testing.assert_allclose(got, offline, rtol=1e-5, atol=1e-7)


def test_the_filter_std_is_the_raw_one_when_the_published_one_is_calibrated(batch):
    calibrated = FilterConfig(std_calibration=StdCalibration(white_scale=4.0))
    out = Pipeline(synthetic.estimator_profile(), calibrated).run(batch)
    raw = Pipeline(synthetic.estimator_profile(), FilterConfig()).run(batch)
    np.testing.assert_allclose(out.ekf.filter_soc_std, raw.ekf.soc_std, rtol=1e-12)
    mask = batch.mask
    assert np.all(out.ekf.soc_std[mask] > out.ekf.filter_soc_std[mask])


def test_an_estimator_without_a_filter_std_is_not_held():
    correction = np.array([0.01, 0.02, -0.01])
    got = held_where_known(
        correction.copy(), SimpleNamespace(filter_soc_std=np.array([np.nan, 1e-4, 0.1])), 1e-3
    )
    np.testing.assert_array_equal(got, [0.01, 0.0, -0.01])
    unread = SimpleNamespace()  # with no hold, an output without filter_soc_std is not read
    np.testing.assert_array_equal(held_where_known(correction.copy(), unread, 0.0), correction)
