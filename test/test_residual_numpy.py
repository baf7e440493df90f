"""The numpy step of a streaming network gives the scripted step's numbers to float32 rounding."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest
import torch
from torch import nn

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import residual_streaming
from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.residual import load_residual, model_metadata, save_residual
from dosoc_ros.estimation.residual_numpy import NUMPY_PRODUCT_MAX_CELLS, numpy_step
from dosoc_ros.estimation.residual_streaming import CELLS, StreamingResidualModel, streaming_net
from dosoc_ros.paths import params_dir

#: Cell counts of the comparisons: numpy's products, torch's products, and the largest numpy step.
CELL_COUNTS = (1, NUMPY_PRODUCT_MAX_CELLS + 1, residual_streaming.NUMPY_MAX_CELLS)
#: How far the numpy step's output and state may lie from the scripted step's (float32 rounding).
OUTPUT_ATOL, STATE_ATOL = 1e-7, 2e-6


def scripted_step(model: StreamingResidualModel, features: np.ndarray, state: np.ndarray):
    """The scripted module's own step, as ``raw_step`` called it before the numpy step."""
    with torch.inference_mode():
        out, new_state = model.module.step(
            torch.from_numpy(features.astype(np.float32)), torch.from_numpy(state)
        )
    return out.numpy().astype(np.float64), new_state.numpy()


def assert_same(got: tuple[np.ndarray, ...], expected: tuple[np.ndarray, ...]) -> None:
    """The same output and state, bit for bit, and of the same dtypes."""
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype


def plausible_features(model: StreamingResidualModel, n: int, rng: np.random.Generator) -> np.ndarray:
    """Features ``(n, 14)`` spread like the training data the scaling was fitted on."""
    mean, scale = model.module.feature_mean.numpy(), model.module.feature_scale.numpy()
    return mean + 1.5 * rng.standard_normal((n, N_FEATURES)) / scale


@contextmanager
def counted_numpy_steps(model: StreamingResidualModel) -> Iterator[list[int]]:
    """The cell counts of the steps ``model`` runs in numpy, while in the ``with`` block."""
    fast, calls = model.fast_step, []

    def counted(features32: np.ndarray, state32: np.ndarray):
        calls.append(len(features32))
        return fast(features32, state32)

    model.fast_step = counted
    try:
        yield calls
    finally:
        model.fast_step = fast


def assert_steps_agree(model: StreamingResidualModel, n: int, steps: int = 40, seed: int = 0) -> None:
    """``steps`` steps of ``n`` cells in numpy and scripted, each carrying its own state, agree to
    float32 rounding."""
    rng = np.random.default_rng(seed)
    ours = theirs = model.initial_state(n)
    with counted_numpy_steps(model) as calls:
        for _ in range(steps):
            features = plausible_features(model, n, rng)
            out, ours = model.raw_step(features, ours)
            expected, theirs = scripted_step(model, features, theirs)
            np.testing.assert_allclose(out, expected, rtol=0.0, atol=OUTPUT_ATOL)
            np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=STATE_ATOL)
            assert out.dtype == np.float64 and ours.dtype == np.float32
    assert calls == [n] * steps
    assert np.ptp(out) > 0.0 or n == 1


def small_net(cell: str, used: tuple[str, ...] = (), seed: int = 0):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean, std = rng.standard_normal(N_FEATURES), 0.5 + rng.random(N_FEATURES)
    return streaming_net(cell, mean, std, 10, 0.04, 12, 2, (24, 8), used).eval()


@pytest.fixture(scope="module")
def shipped() -> StreamingResidualModel:
    """The shipped Panasonic 18650PF GRU (trained), loaded as the nodes load it."""
    model = load_residual(params_dir() / "panasonic_18650pf" / "residual.pt")
    assert isinstance(model, StreamingResidualModel) and model.arch == "gru"
    return model


@pytest.mark.parametrize("n", CELL_COUNTS)
def test_the_shipped_gru_steps_alike_in_numpy_and_torchscript(shipped, n):
    assert shipped.fast_step is not None
    assert_steps_agree(shipped, n)


@pytest.mark.parametrize("cell", CELLS)
@pytest.mark.parametrize("used", [(), tuple(FEATURE_NAMES[::3])])
def test_a_fresh_network_steps_alike_scripted_or_not(tmp_path, cell, used):
    net = small_net(cell, used)
    for model in (
        StreamingResidualModel(net, model_metadata(net)),
        load_residual(save_residual(tmp_path / f"{cell}.pt", net)),
    ):
        assert model.fast_step is not None and model.fast_step.cell == cell
        for n in CELL_COUNTS:
            assert_steps_agree(model, n, steps=15)


def test_more_cells_than_the_numpy_limit_take_the_scripted_step(shipped):
    n = residual_streaming.NUMPY_MAX_CELLS + 1
    rng = np.random.default_rng(1)
    features, state = plausible_features(shipped, n, rng), shipped.initial_state(n)
    with counted_numpy_steps(shipped) as calls:
        assert_same(shipped.raw_step(features, state), scripted_step(shipped, features, state))
    assert calls == []


def test_non_finite_features_take_the_scripted_step_and_fall_back(shipped):
    rng = np.random.default_rng(2)
    features = plausible_features(shipped, 3, rng)
    features[1, 4] = np.nan
    features[2, 0] = np.inf
    state = shipped.step(features[:1], shipped.initial_state(1))[1].repeat(3, axis=0)
    with counted_numpy_steps(shipped) as calls:
        raw, new_state = shipped.raw_step(features, state)
    assert calls == []
    expected_raw, expected_state = scripted_step(shipped, features, state)
    np.testing.assert_array_equal(raw, expected_raw)
    np.testing.assert_array_equal(new_state, expected_state)
    before = shipped.fallbacks
    correction, _ = shipped.step(features, state)
    refused = ~np.isfinite(expected_raw)
    assert refused[1] and not refused[0] and shipped.last_fallback.tolist() == refused.tolist()
    np.testing.assert_array_equal(correction, np.where(refused, 0.0, expected_raw))
    assert shipped.fallbacks == before + refused.sum()


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_non_finite_state_takes_the_scripted_step(shipped, value):
    rng = np.random.default_rng(5)
    features = plausible_features(shipped, 2, rng)
    state = shipped.step(features, shipped.initial_state(2))[1]
    state[1, 7] = value
    with counted_numpy_steps(shipped) as calls:
        assert_same(shipped.raw_step(features, state), scripted_step(shipped, features, state))
    assert calls == []


def test_weights_that_give_a_non_finite_state_send_the_next_step_to_the_scripted_one():
    net = small_net("gru")
    with torch.no_grad():
        net.rnn.bias_hh_l0[0] = np.nan
    model = corrector(net)
    features = plausible_features(model, 2, np.random.default_rng(7))
    with counted_numpy_steps(model) as calls:
        _, state = model.raw_step(features, model.initial_state(2))
        assert calls == [2] and not np.isfinite(state).all()
        assert_same(model.raw_step(features, state), scripted_step(model, features, state))
    assert calls == [2]


def test_only_a_step_that_calls_torch_sets_its_threads(shipped, monkeypatch):
    calls = []
    monkeypatch.setattr(shipped, "set_threads", lambda: calls.append(True))
    rng = np.random.default_rng(8)
    for n, sets in ((1, 0), (NUMPY_PRODUCT_MAX_CELLS, 0), (NUMPY_PRODUCT_MAX_CELLS + 1, 1)):
        shipped.raw_step(plausible_features(shipped, n, rng), shipped.initial_state(n))
        assert len(calls) == sets
        calls.clear()
    features = plausible_features(shipped, 1, rng)
    features[0, 0] = np.nan
    shipped.raw_step(features, shipped.initial_state(1))
    assert len(calls) == 1


def test_a_float64_state_or_a_wrong_shape_is_refused_as_before(shipped):
    features = np.zeros((2, N_FEATURES))
    with pytest.raises(RuntimeError):
        shipped.raw_step(features, shipped.initial_state(2).astype(np.float64))
    with pytest.raises(ValueError, match="expects features"):
        shipped.raw_step(features, shipped.initial_state(3))


def test_the_numpy_step_reads_the_weights_live():
    net = small_net("gru")
    model = StreamingResidualModel(net, model_metadata(net))
    features = plausible_features(model, 2, np.random.default_rng(3))
    assert np.all(model.raw_step(features, model.initial_state(2))[0] != 0.0)
    net.silence()
    assert np.all(model.raw_step(features, model.initial_state(2))[0] == 0.0)


def test_a_layout_the_numpy_step_does_not_know_keeps_the_scripted_step():
    net = small_net("gru")
    net.head[1] = nn.Tanh()
    assert numpy_step(net) is None
    model = StreamingResidualModel(net, model_metadata(net))
    assert model.fast_step is None
    features = plausible_features(model, 2, np.random.default_rng(4))
    state = model.initial_state(2)
    assert_same(model.raw_step(features, state), scripted_step(model, features, state))


def test_the_online_corrections_and_their_warm_up_are_the_scripted_steps(monkeypatch):
    net = small_net("gru")
    records = synthetic.make_scenarios([3, 4])
    batch = SequenceBatch.from_records(records)

    def online_corrections() -> np.ndarray:
        pipeline = Pipeline(synthetic.estimator_profile(), FilterConfig(), corrector(net))
        online, ekf = pipeline.online(2), pipeline.make_estimator()
        first = (batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh)
        online.start_record(np.array([True, True]), ekf.initial_soc(*first))
        columns = (batch.current_a, batch.voltage_v, batch.temperature_c, batch.dt_s)
        steps = [online.step(*(c[:, k] for c in columns), batch.soh).correction for k in range(60)]
        return np.stack(steps, axis=1)

    in_numpy = online_corrections()
    monkeypatch.setattr(residual_streaming, "NUMPY_MAX_CELLS", 0)
    scripted = online_corrections()
    np.testing.assert_allclose(in_numpy, scripted, rtol=0.0, atol=OUTPUT_ATOL)
    assert not in_numpy[:, : net.window - 1].any() and np.all(in_numpy[:, net.window - 1 :] != 0.0)


def corrector(net) -> StreamingResidualModel:
    return StreamingResidualModel(net, model_metadata(net))
