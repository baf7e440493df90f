"""Streaming residual networks: step by step equals the whole sequence, online equals offline, one file."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.features import N_FEATURES
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import FeatureWindow, Pipeline
from dosoc_ros.estimation.residual import (
    ResidualModel,
    fit_scaling,
    load_residual,
    model_metadata,
    save_residual,
    to_bytes,
)
from dosoc_ros.estimation.residual_streaming import CELLS, StreamingResidualModel, streaming_net
from dosoc_ros.files import FileFormatError


@pytest.fixture(scope="module")
def features():
    """DO-EKF features of three synthetic scenarios (theta0 filter), ``(3, 900, 14)``."""
    batch = SequenceBatch.from_records(synthetic.make_scenarios([0, 1, 2]))
    return Pipeline(synthetic.estimator_profile(), FilterConfig()).run(batch).features


def make_net(features, cell, window=30, seed=0):
    torch.manual_seed(seed)
    return streaming_net(cell, *fit_scaling(features), window, 0.03, 16, 2, (32, 16)).eval()


def corrector(net, tmp_path=None):
    if tmp_path is None:
        return StreamingResidualModel(net, model_metadata(net))
    return load_residual(save_residual(tmp_path / f"{net.arch}.pt", net))


@pytest.mark.parametrize("cell", CELLS)
def test_step_by_step_gives_the_whole_sequence_output(tmp_path, features, cell):
    model = corrector(make_net(features, cell), tmp_path)
    assert isinstance(model, StreamingResidualModel) and model.arch == cell
    whole = model._forward(features.astype(np.float32))
    state = model.initial_state(len(features))
    steps = []
    for k in range(features.shape[1]):
        out, state = model.raw_step(features[:, k], state)
        steps.append(out)
    np.testing.assert_allclose(np.stack(steps, axis=1), whole, rtol=0.0, atol=1e-7)
    assert np.ptp(whole) > 0.0 and np.all(np.abs(whole) <= 0.03)


@pytest.mark.parametrize("cell", CELLS)
def test_the_file_round_trips_and_says_its_architecture(tmp_path, features, cell):
    net = make_net(features, cell)
    loaded = corrector(net, tmp_path)
    assert loaded.metadata["arch"] == cell and loaded.metadata["architecture"]["bidirectional"] is False
    assert loaded.state_size == net.state_size == 2 * 16 * (2 if cell == "lstm" else 1)
    windows = features[:, :40]
    np.testing.assert_array_equal(loaded.correct(windows), corrector(net).correct(windows))
    assert loaded.n_parameters == net.n_trainable()


def test_an_unknown_or_contradicting_architecture_is_refused(tmp_path, features):
    net = make_net(features, "gru")
    (tmp_path / "x.pt").write_bytes(to_bytes(net, metadata={**model_metadata(net), "arch": "transformer"}))
    with pytest.raises(FileFormatError, match=r"x\.pt: architecture 'transformer' is not one"):
        load_residual(tmp_path / "x.pt")
    (tmp_path / "y.pt").write_bytes(to_bytes(net, metadata={**model_metadata(net), "arch": "bilstm"}))
    with pytest.raises(FileFormatError, match=r"y\.pt: metadata says arch='bilstm' but the scripted module"):
        load_residual(tmp_path / "y.pt")


@pytest.mark.parametrize("cell", CELLS)
def test_the_online_window_carries_the_state_and_gives_the_offline_corrections(features, cell):
    records = synthetic.make_scenarios([3, 4])
    batch = SequenceBatch.from_records(records)
    pipeline = Pipeline(synthetic.estimator_profile(), FilterConfig(), corrector(make_net(features, cell)))
    offline = pipeline.run(batch)
    online = pipeline.online(2)
    ekf = pipeline.make_estimator()
    soc0 = ekf.initial_soc(batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh)
    online.start_record(np.array([True, True]), soc0)
    steps = [
        online.step(
            batch.current_a[:, k],
            batch.voltage_v[:, k],
            batch.temperature_c[:, k],
            batch.dt_s[:, k],
            batch.soh,
        ).correction
        for k in range(200)
    ]
    got = np.stack(steps, axis=1)
    np.testing.assert_allclose(got, offline.correction[:, :200], rtol=1e-5, atol=1e-7)
    assert not got[:, :29].any() and np.all(got[:, 29:] != 0.0)


def test_a_reset_cell_starts_from_a_zero_state_and_a_non_finite_state_restarts(features):
    model = corrector(make_net(features, "gru", window=1))
    win = FeatureWindow(model, n_cells=2)
    ones = np.ones(2)
    ekf = _ekf_output(2)
    for _ in range(5):
        win.step(ones, 3.7 * ones, 25 * ones, ones, ones, ekf, np.array([True, True]))
    assert np.all(win.state != 0.0)
    win.reset(np.array([True, False]))
    assert not win.state[0].any() and win.state[1].any()
    bad = _ekf_output(2, soc=np.array([np.nan, 0.5]))
    correction, full = win.step(ones, 3.7 * ones, 25 * ones, ones, ones, bad, np.array([True, True]))
    assert not win.state[0].any() and np.all(np.isfinite(win.state[1]))
    assert correction[0] == 0.0 and model.fallbacks >= 1 and full.all()


def _ekf_output(n, soc=None):
    from dosoc_ros.estimation.estimator import EkfOutput

    fields = {f: np.full(n, 0.01) for f in EkfOutput.__dataclass_fields__}
    fields["soc"] = np.full(n, 0.5) if soc is None else soc
    return EkfOutput(**fields)


def test_the_windowed_model_is_not_streaming(features):
    from dosoc_ros.estimation.residual import ResidualNet

    net = ResidualNet(*fit_scaling(features), 20, 0.03, 8, 1, (8,)).eval()
    win = FeatureWindow(ResidualModel(net, model_metadata(net)), n_cells=1)
    assert not win.streaming and win.state is None
    assert win.window.shape == (1, 20, N_FEATURES)


@pytest.mark.parametrize("cell", CELLS)
def test_a_whole_run_depends_on_the_thread_count_only_by_rounding(features, cell):
    net = make_net(features, cell)
    mask = np.ones(features.shape[:2], dtype=bool)
    mask[2, 500:] = False
    runs = [
        StreamingResidualModel(net, model_metadata(net), run_threads=t).correct_run(features, mask)
        for t in (1, 2, 3)
    ]
    np.testing.assert_allclose(runs[0], runs[1], rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(runs[0], runs[2], rtol=0.0, atol=1e-8)
    assert not runs[0][:, :29].any() and not runs[0][2, 500:].any() and np.all(runs[0][0, 29:] != 0.0)
