"""The ROS-free parts of pack mode: pack files, stamp joining, the FULL start, the simulated spread."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from dosoc_ros.cell.pack import load_pack_file
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cell.stacked_profile import StackedProfile, profile_groups
from dosoc_ros.data import nasa
from dosoc_ros.data.cell_sync import StampSync
from dosoc_ros.data.charge_status import full_rest_mask, full_start_mask
from dosoc_ros.data.screening import ScreenLimits
from dosoc_ros.data.simulation import CellSpread, NasaSource, SensorErrors, SyntheticSource
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import FeatureWindow, Pipeline
from dosoc_ros.estimation.stream import MISSING, EkfStream
from dosoc_ros.files import FileFormatError

CELL = "params/synthetic/cell.yaml"


def write(tmp_path, data, name: str = "pack.yaml") -> str:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return str(path)


def test_pack_file_gives_each_cell_its_profile_soh_and_soc0(tmp_path):
    path = write(
        tmp_path,
        {
            "cell_file": CELL,
            "cells": [
                {"id": "a", "soh": 0.9, "soc0": 0.7},
                {"id": "b", "profile": {"capacity_ah": 2.2}},
                {"id": "c", "cell_file": "params/synthetic/cell_reference.yaml"},
                {},
            ],
        },
    )
    pack = load_pack_file(path)
    base = CellProfile.load(CELL)
    assert [c.cell_id for c in pack.cells] == ["a", "b", "c", "cell3"]
    assert pack.cells[0].profile == base == pack.cells[3].profile
    assert pack.cells[1].profile.capacity_ah == 2.2 and pack.cells[1].profile.r0_ohm == base.r0_ohm
    np.testing.assert_array_equal(pack.fixed_soh(), [0.9, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(pack.known_soc0(), [0.7, np.nan, np.nan, np.nan])
    groups = profile_groups([c.profile for c in pack.cells])  # by OCV table: the reference cell's differs
    assert [list(idx) for _, idx in groups] == [[0, 1, 3], [2]]
    assert isinstance(groups[0][0], StackedProfile) and isinstance(groups[1][0], CellProfile)
    np.testing.assert_array_equal(groups[0][0].capacity_ah, [base.capacity_ah, 2.2, base.capacity_ah])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ("cells: [", r"not valid YAML"),
        ({"cells": []}, r"field cells must be a non-empty list"),
        ({"cells": [{"soh": 0.9}], "n_cell": 3}, r"unknown field\(s\) \['n_cell'\]"),
        ({"cells": [{}, {"sho": 0.9}]}, r"cells\[1\]: unknown field\(s\) \['sho'\]"),
        ({"cells": [{}, {"soh": 0.0}]}, r"field cells\[1\]\.soh must be a number in \(0, 2\], got 0\.0"),
        ({"cells": [{"soc0": 1.5}]}, r"field cells\[0\]\.soc0 must be a number in \[0, 1\], got 1\.5"),
        ({"cells": [{"soc0": True}]}, r"field cells\[0\]\.soc0 must be a number"),
        ({"cells": [{"profile": {"r0_ohm": -1.0}}]}, r"field cells\[0\]\.profile: .*r0_ohm"),
        ({"cells": [{"profile": {"capacity": 2.0}}]}, r"field cells\[0\]\.profile: .*unknown field"),
        ({"cells": [{"cell_file": "no/such.yaml"}]}, r"field cells\[0\]\.cell_file 'no/such.yaml'"),
        ({"cells": [{"id": "x"}, {"id": "x"}]}, r"field cells\[\]\.id repeats \['x'\]"),
        ({"cells": ["cell"]}, r"field cells\[0\] must be a mapping"),
    ],
)
def test_bad_pack_files_are_refused_naming_file_and_field(tmp_path, data, message):
    path = write(tmp_path, {"cell_file": CELL, **data} if isinstance(data, dict) else data)
    with pytest.raises(FileFormatError, match=rf"pack file {tmp_path}/pack\.yaml.*{message}"):
        load_pack_file(path)


def test_stamp_sync_releases_complete_stamps_in_order_and_bounds_a_silent_cell():
    sync = StampSync(n_cells=3, queue_size=2)
    assert sync.add(0, 10, 1.0, 4.0, 25.0) == []
    assert sync.add(1, 10, 1.0, 4.1, 25.0) == []
    assert sync.add(0, 20, 1.0, 4.0, 25.0, full=True) == []
    (first,) = sync.add(2, 10, 1.0, 4.2, 26.0)
    assert first.stamp_ns == 10 and first.present.all()
    np.testing.assert_array_equal(first.voltage_v, [4.0, 4.1, 4.2])
    assert sync.add(2, 10, 1.0, 4.2, 26.0) is None  # late: stamp 10 is already filtered
    # Cell 2 falls silent: stamps wait until more than queue_size are pending, then go without it.
    assert sync.add(1, 20, 1.0, 4.1, 25.0) == []
    for cell in (0, 1):
        assert sync.add(cell, 30, 1.0, 4.0, 25.0) == []
    released = sync.add(0, 40, 1.0, 4.0, 25.0)
    assert [s.stamp_ns for s in released] == [20]
    assert list(released[0].present) == [True, True, False] and list(released[0].full) == [True, False, False]
    assert sync.incomplete == 1 and sorted(sync.pending) == [30, 40]


def test_full_rest_mask_marks_the_rest_before_the_load_of_a_full_start():
    current = np.array([0.005, -0.001, 2.0, 2.0, 0.0])
    np.testing.assert_array_equal(full_rest_mask(current, 1.0), [True, True, False, False, False])
    assert not full_rest_mask(current, None).any() and not full_rest_mask(current, 0.9).any()
    samples = NasaSource("B0005", 1, 2, 3600.0).samples
    starts = [s for s in samples if s.full]
    assert len(starts) >= 2 and all(abs(s.current_a) <= 0.02 for s in starts)
    assert samples[0].full and {s.record_index for s in starts} == {0, 1}


def test_full_start_mask_marks_the_first_sample_of_a_full_start_loaded_at_once():
    rested = np.array([0.005, -0.001, 2.0, 2.0, 0.0])
    np.testing.assert_array_equal(full_start_mask(rested, 1.0), full_rest_mask(rested, 1.0))
    loaded = np.array([0.07, 9.0, 2.0])
    np.testing.assert_array_equal(full_start_mask(loaded, 1.0), [True, False, False])
    assert not full_start_mask(loaded, None).any() and not full_start_mask(loaded, 0.9).any()
    assert full_start_mask(np.zeros(0), 1.0).shape == (0,)


def nasa_stream(n_cells: int = 1, pack=None) -> EkfStream:
    profile = CellProfile.load("params/nasa/cell.yaml")
    pipeline = Pipeline(profile, FilterConfig.load("params/nasa/qr.yaml"))
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, 1.6, 10.0)
    return EkfStream(pipeline, n_cells, limits, 600.0, pack=pack)


def test_a_full_first_sample_starts_the_record_known_full():
    rec = nasa.load_cell("B0005")[0]
    v, i, t = rec.voltage_v[:1], rec.current_a[:1], rec.temperature_c[:1]
    guessed, known = nasa_stream(), nasa_stream()
    a = guessed.step(0, i, v, t)
    b = known.step(0, i, v, t, full=np.array([True]))
    upper = known.soc_bounds[1]
    assert b.ekf.soc[0] == pytest.approx(upper, abs=2e-3) and b.ekf.soc_std[0] < 2e-3
    assert a.ekf.soc_std[0] > 5 * b.ekf.soc_std[0]


def test_mixed_profiles_filter_like_single_cells_and_missing_cells_stay_untouched(tmp_path):
    path = write(
        tmp_path, {"cell_file": "params/nasa/cell.yaml", "cells": [{}, {"profile": {"r0_ohm": 0.2}}]}
    )
    pack = nasa_stream(2, load_pack_file(path))
    cells = ({}, {"profile": {"r0_ohm": 0.2}})
    files = [write(tmp_path, {"cells": [c]}, f"one{i}.yaml") for i, c in enumerate(cells)]
    singles = [nasa_stream(1, load_pack_file(f, "params/nasa/cell.yaml")) for f in files]
    rec = nasa.load_cell("B0005")[0]
    for k in range(20):
        stamp = round(rec.time_s[k] * 1e9)
        present = np.array([True, k != 7])
        v = np.full(2, rec.voltage_v[k])
        step = pack.step(
            stamp, np.full(2, rec.current_a[k]), v, np.full(2, rec.temperature_c[k]), None, present
        )
        for cell, single in enumerate(singles):
            if present[cell]:
                one = single.step(stamp, rec.current_a[k : k + 1], v[:1], rec.temperature_c[k : k + 1])
                assert step.ekf.soc[cell] == one.ekf.soc[0]
        if k == 7:
            assert step.reasons == [None, MISSING] and step.ekf.soc[1] == pack.ekf_state.soc[1]
    assert len(pack.groups) == 1  # one OCV table: one vectorised filter with per-cell parameters
    restored = nasa_stream(2, load_pack_file(path))
    restored.load_state_dict(pack.state_dict())
    np.testing.assert_array_equal(restored.ekf_state.soc, pack.ekf_state.soc)
    np.testing.assert_array_equal(restored.ekf_state.p01, pack.ekf_state.p01)


def test_simulated_pack_has_a_seeded_spread_and_one_current():
    profile = CellProfile.load("params/synthetic/cell_reference.yaml")

    def source(seed):
        return SyntheticSource(
            profile, soc0=0.6, soh=0.9, ambient_c=25.0, sample_period_s=1.0, seed=seed,
            errors=SensorErrors(), current_source="drive_cycle", n_cells=8,
            spread=CellSpread(capacity_rel=0.03, resistance_rel=0.05, soc0_abs=0.02),
        )  # fmt: skip

    a, b, c = source(3), source(3), source(4)
    capacity = [p.capacity_ah for p in a.cell_profiles]
    assert len(set(capacity)) == 8 and capacity == [p.capacity_ah for p in b.cell_profiles]
    assert capacity != [p.capacity_ah for p in c.cell_profiles]
    assert np.std(a.cell_soc0) > 0.005
    samples = [a.take() for _ in range(50)]
    again = [b.take() for _ in range(50)]
    assert all(np.array_equal(s.voltage_v, t.voltage_v) for s, t in zip(samples, again, strict=True))
    assert isinstance(samples[10].current_a, float) and samples[10].voltage_v.shape == (8,)
    assert np.ptp(samples[-1].soc_true) > 0.005  # the cells drift apart under the same current


def test_feature_window_ring_keeps_the_last_samples_in_order():
    class Echo:
        window = 3

        def correct(self, windows):
            return windows[:, :, 0] @ np.array([100.0, 10.0, 1.0])

    win = FeatureWindow(Echo(), n_cells=2)
    ekf = type("E", (), {"soc": np.zeros(2), "voltage_pred_v": np.zeros(2), "innovation_v": np.zeros(2)})
    out = []
    for k in range(5):
        active = np.array([True, k != 1])
        v = np.full(2, float(k + 1))
        correction, _ = win.step(np.zeros(2), v, np.zeros(2), np.ones(2), np.ones(2), ekf, active)
        out.append(correction.copy())
    # cell 0 saw 1..5, cell 1 skipped 2: windows (3,4,5) and (3,4,5) after 1,3,4,5.
    np.testing.assert_array_equal(out[-1], [345.0, 345.0])
    np.testing.assert_array_equal(out[2], [123.0, 0.0])
    np.testing.assert_array_equal(win.window[:, :, 0], [[3, 4, 5], [3, 4, 5]])


def test_a_record_that_begins_at_another_temperature_takes_the_prior_and_the_state_keeps_it():
    """The previous record's lowest temperature travels in the state file, so a node restarted
    between two tests at different temperatures still refuses the warm one's charge as an SOH."""
    profile = CellProfile.load("params/nasa/cell.yaml").replace(soh_prior=0.93)
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, 1.6, 10.0)
    config = FilterConfig.load("params/nasa/qr.yaml")
    stream = EkfStream(Pipeline(profile, config), 1, limits, 600.0)
    first, second = nasa.load_cell("B0005")[88:90]
    offset_s = first.time_s[-1] + 3600.0
    for record, start_s, shift_c in ((first, 0.0, 0.0), (second, offset_s, -15.0)):
        if record is second:
            restored = EkfStream(Pipeline(profile, config), 1, limits, 600.0)
            restored.load_state_dict(yaml.safe_load(yaml.safe_dump(stream.state_dict())))
            assert restored.record_low_temperature_c[0] == np.min(first.temperature_c)
            stream = restored
        for k in range(len(record)):
            step = stream.step(
                round((start_s + record.time_s[k]) * 1e9),
                record.current_a[k : k + 1],
                record.voltage_v[k : k + 1],
                record.temperature_c[k : k + 1] + shift_c,
            )
    rest_s = np.array([offset_s + second.time_s[0] - first.time_s[-1]])
    prior = profile.forecast_soh(np.ones(1), rest_s, np.zeros(1, dtype=bool))  # the prior over the rest
    assert step.record_index[0] == 1 and stream.soh_refused == 1
    assert step.soh[0] == pytest.approx(prior[0], rel=1e-12) and abs(prior[0] - 0.93) < 0.01


def test_a_record_after_a_long_rest_gets_the_forecast_soh():
    """The stamp gap that starts a record is the rest the profile's SOH forecast uses."""
    base = CellProfile.load("params/nasa/cell.yaml")
    profile = base.replace(soh_fade_per_record=-0.005, soh_recovery_per_log_rest=0.015, soh_prior=0.93)
    limits = ScreenLimits.around_ocv(profile.ocv.v_min, profile.ocv.v_max, 1.6, 10.0)
    stream = EkfStream(Pipeline(profile, FilterConfig.load("params/nasa/qr.yaml")), 1, limits, 600.0)
    rest_s = 3 * 86400.0
    first, second = nasa.load_cell("B0005")[88:90]
    end_ns = 0
    for record, offset_s in ((first, 0.0), (second, first.time_s[-1] + rest_s)):
        for k in range(len(record)):
            end_ns = round((offset_s + record.time_s[k]) * 1e9)
            step = stream.step(
                end_ns,
                record.current_a[k : k + 1],
                record.voltage_v[k : k + 1],
                record.temperature_c[k : k + 1],
            )
        if record is first:
            delivered_ah = float(stream.record_discharged_ah[0])
            assert step.soh[0] == 0.93  # a first record: the prior of new cells
    causal = delivered_ah / profile.capacity_ah
    expected = causal * np.exp(-0.005 + 0.015 * np.log((rest_s + second.time_s[0]) / 14400.0))
    assert step.record_index[0] == 1
    assert step.soh[0] == pytest.approx(expected, rel=1e-9)
    assert step.soh[0] > causal * 1.02
