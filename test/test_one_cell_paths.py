"""The one-cell shortcuts of the live path give exactly what the general path gives, bit for bit.

A single cell is the estimator node's commonest load, and there every numpy call on a
one-element array costs more dispatch than arithmetic; so the stream's usual sample
(:meth:`EkfStream._continue_one`), the features (:meth:`FeatureState._step_one`) and the
feature ring take Python floats and plain indexing. Each is checked here against the array
path on streams with what makes the cases differ: gaps that are clipped or start a record,
rejected and missing samples, restarts, inactive samples and record resets.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.estimation.ekf import EkfOutput
from dosoc_ros.estimation.estimator import OUTPUT_FIELDS
from dosoc_ros.estimation.features import FeatureState
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import FeatureWindow, Pipeline
from dosoc_ros.estimation.residual import load_residual
from dosoc_ros.estimation.stream import EkfStream
from dosoc_ros.paths import params_dir


def nasa_stream() -> EkfStream:
    profile = CellProfile.load("params/nasa/cell.yaml")
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, 1.6, 10.0)
    return EkfStream(Pipeline(profile, FilterConfig.load("params/nasa/qr.yaml")), 1, limits, 600.0)


def awkward_samples() -> list[tuple[int, float, float, float, bool]]:
    """NASA B0005 samples as (stamp, I, V, T, full), with clipped and record-starting gaps, a
    repeated stamp, out-of-range and non-finite values."""
    rec = nasa.load_cell("B0005")[0]
    stamps = np.round(rec.time_s * 1e9).astype(np.int64)
    stamps[60:] += 90 * 10**9  # a 90 s hole: clipped to MAX_DT_S, same record
    stamps[140:] += 1200 * 10**9  # beyond reinit_gap_s: a new record
    out = []
    for k in range(len(stamps)):
        v, i = float(rec.voltage_v[k]), float(rec.current_a[k])
        v = 9.0 if k % 37 == 5 else v
        i = math.nan if k % 53 == 7 else i
        out.append((int(stamps[k]), i, v, float(rec.temperature_c[k]), k == 0))
        if k == 80:
            out.append(out[-1])  # the same stamp again: time not increasing
    return out


def assert_same_step(a, b) -> None:
    for name in ("accepted", "new_record", "record_index", "dt_s", "gap_clipped", "soh"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), name
    assert a.reasons == b.reasons
    for name in EkfOutput.__dataclass_fields__:
        assert np.array_equal(getattr(a.ekf, name), getattr(b.ekf, name), equal_nan=True), name


def test_the_usual_one_cell_sample_equals_the_general_path():
    fast, general = nasa_stream(), nasa_stream()
    general._continues_one = lambda *args: False
    for k, (stamp, i, v, t, full) in enumerate(awkward_samples()):
        if k == 100:
            fast.restart(np.array([True]))
            general.restart(np.array([True]))
        args = (stamp, np.array([i]), np.array([v]), np.array([t]), np.array([full]))
        assert_same_step(fast.step(*args), general.step(*args))
        for name in ("soc_std", "record_discharged_ah", "last_stamp_ns", "soh", "pending_restart"):
            x, y = getattr(fast, name), getattr(general, name)
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), name
    assert fast.gaps_clipped == general.gaps_clipped >= 1
    assert fast.state_dict() == general.state_dict()
    assert int(fast.record_index[0]) == 2  # the first record, the gap's and the restart's


def test_the_shortcut_takes_the_usual_samples_only():
    stream = nasa_stream()
    taken = []
    original = stream._continue_one

    def spy(*args):
        taken.append(args[0])
        return original(*args)

    stream._continue_one = spy
    samples = awkward_samples()
    for stamp, i, v, t, full in samples:
        stream.step(stamp, np.array([i]), np.array([v]), np.array([t]), np.array([full]))
    stamps = [s[0] for s in samples]
    gap_start = next(b for a, b in itertools.pairwise(stamps) if b - a > 600 * 10**9)
    assert stamps[0] not in taken and gap_start not in taken  # record starts go the long way
    assert stamps[1] in taken and stamps[61] in taken  # a clipped gap continues the record
    assert 150 < len(taken) < len(samples)


def feature_inputs(rng: np.random.Generator, k: int) -> tuple:
    v = 3.7 + 0.1 * rng.standard_normal()
    i = float(rng.choice([0.0, 2.0, 2.0 + 1e-6, -1.5]))  # held current: di/dt below the threshold
    dt = float(rng.choice([0.0, 1.0, 10.0, 60.0]))
    return (
        v,
        i,
        25.0 + rng.standard_normal(),
        dt,
        0.9 + 0.01 * (k % 3),
        rng.standard_normal(len(OUTPUT_FIELDS)),
    )


def test_one_sequence_features_equal_the_array_path():
    rng = np.random.default_rng(7)
    one, two = FeatureState.zeros(1), FeatureState.zeros(2)
    for k in range(300):
        v, i, t, dt, soh, ekf_values = feature_inputs(rng, k)
        active = np.array([k % 11 != 4, k % 5 != 0])
        pair = [np.array([x, x + 0.01]) for x in (v, i, t, dt, soh)]
        ekf = EkfOutput(*(np.array([e, -e]) for e in ekf_values))
        ekf_one = EkfOutput(*(np.array([e]) for e in ekf_values))
        both = two.step(*pair[:4], pair[4], ekf, active)
        alone = one.step(*(np.array([x]) for x in (v, i, t, dt)), np.array([soh]), ekf_one, active[:1])
        assert alone.shape == (1, 14) and alone.dtype == both.dtype
        assert np.array_equal(alone[0], both[0]), k
        for name, value in one.__dict__.items():
            other = getattr(two, name)
            assert value.dtype == other.dtype and value[0] == other[0], (k, name)
        if k == 150:
            one.reset(np.array([True]))
            two.reset(np.array([True, False]))


def test_one_cell_ring_equals_the_first_of_two():
    class Echo:
        window = 4

        def correct(self, windows):
            return windows[:, :, 0] @ np.array([1000.0, 100.0, 10.0, 1.0])

    one, two = FeatureWindow(Echo(), 1), FeatureWindow(Echo(), 2)
    ekf2 = EkfOutput(*(np.zeros(2) for _ in EkfOutput.__dataclass_fields__))
    ekf1 = EkfOutput(*(np.zeros(1) for _ in EkfOutput.__dataclass_fields__))
    for k in range(12):
        active = np.array([k % 4 != 2, True])
        v = np.array([float(k + 1), 0.5])
        c2, f2 = two.step(np.zeros(2), v, np.zeros(2), np.ones(2), np.ones(2), ekf2, active)
        c1, f1 = one.step(np.zeros(1), v[:1], np.zeros(1), np.ones(1), np.ones(1), ekf1, active[:1])
        assert c1[0] == c2[0] and f1[0] == f2[0]
        assert np.array_equal(one.window[0], two.window[0])
        assert one.head[0] == two.head[0] and one.filled[0] == two.filled[0]


@pytest.mark.parametrize("model_file", ["residual_gru.pt", "residual.pt"])
def test_the_one_cell_window_equals_the_general_path(model_file):
    """The shipped streaming GRU and windowed BiLSTM: corrections, fill and network state of the
    one-cell shortcut equal the general path's, through inactive samples, a record reset and a
    non-finite sample (whose state restarts from zeros)."""
    model = load_residual(params_dir() / "synthetic" / model_file)
    fast, general = FeatureWindow(model, 1), FeatureWindow(model, 1)
    general.one_cell_shortcut = False
    rng = np.random.default_rng(2)
    corrected = 0
    for k in range(model.window + 60):
        v, i, t, dt, soh, ekf_values = feature_inputs(rng, k)
        v = math.nan if k == model.window + 20 else 3.2 + 0.5 * abs(v) % 1.0
        ekf = EkfOutput(*(np.array([0.5 + 0.1 * e]) for e in ekf_values))
        args = (np.array([i]), np.array([v]), np.array([t]), np.array([dt]), np.array([soh]), ekf)
        active = np.array([k % 17 != 3])
        if k == model.window + 40:
            fast.reset(np.array([True]))
            general.reset(np.array([True]))
        (c1, f1), (c2, f2) = fast.step(*args, active), general.step(*args, active)
        assert np.array_equal(c1, c2, equal_nan=True) and np.array_equal(f1, f2), k
        corrected += int(c1[0] != 0.0)
        if fast.streaming:
            assert np.array_equal(fast.state, general.state), k
    assert fast.filled[0] == general.filled[0] > 0 and corrected > 10
