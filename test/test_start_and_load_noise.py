"""Where a start comes from sets its uncertainty, and voltage under load counts for less."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import ekf as ekf_module
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.files import FileFormatError

PROFILE = synthetic.estimator_profile()


def test_a_start_under_load_is_less_certain_than_a_rested_or_known_one():
    config = FilterConfig()
    ekf = BatchEkf.from_config(PROFILE, config)
    ekf.start(np.full(3, 0.5), known=np.array([True, False, False]), rested=np.array([True, True, False]))
    np.testing.assert_allclose(ekf.state.p00, [config.p0_known_soc, config.p0[0], config.p0_unrested_soc])


def test_the_run_loop_tells_a_mid_run_start_from_a_rested_one():
    rec = synthetic.make_scenarios([2])[0]
    loaded = int(np.argmax(np.abs(rec.current_a) > 1.0))
    cut = dataclasses.replace(
        rec,
        **{
            k: getattr(rec, k)[loaded:]
            for k in ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
        },
    )
    batch = SequenceBatch.from_records([rec, cut])
    ekf = BatchEkf.from_config(PROFILE, FilterConfig())
    assert list(estimator.rested_at_start(ekf, batch.current_a[:, 0])) == [True, False]
    first = next(estimator.iterate(ekf, batch))
    assert first.soc_std[1] > first.soc_std[0]  # the guess under load starts wider, even after one update


def test_load_noise_widens_the_innovation_variance_with_the_current():
    plain = BatchEkf.from_config(PROFILE, FilterConfig())
    loaded = BatchEkf.from_config(PROFILE, FilterConfig(load_noise_rel=0.5))
    outs = []
    for ekf in (plain, loaded):
        ekf.start(np.full(2, 0.6))
        outs.append(
            ekf.step(np.array([0.0, 4.0]), np.array([3.8, 3.6]), np.full(2, 25.0), np.ones(2), np.ones(2))
        )
    assert outs[1].innovation_var_v2[0] == pytest.approx(outs[0].innovation_var_v2[0])
    params = PROFILE.effective(25.0, 1.0)
    extra = (0.5 * (float(params.r0_ohm) + float(params.r1_ohm)) * 4.0) ** 2
    assert outs[1].innovation_var_v2[1] == pytest.approx(outs[0].innovation_var_v2[1] + extra, rel=1e-6)
    one = BatchEkf.from_config(PROFILE, FilterConfig(load_noise_rel=0.5))
    one.start(np.array([0.6]))
    single = one.step(np.array([4.0]), np.array([3.6]), np.array([25.0]), np.ones(1), np.ones(1))
    assert single.innovation_var_v2[0] == pytest.approx(outs[1].innovation_var_v2[1], rel=1e-12)


def test_q_r_files_carry_the_new_fields_and_old_ones_load_with_defaults(tmp_path):
    config = FilterConfig(p0_unrested_soc=0.09, load_noise_rel=1.5)
    again = FilterConfig.load(config.save(tmp_path / "qr.yaml"))
    assert again.p0_unrested_soc == 0.09 and again.load_noise_rel == 1.5
    (tmp_path / "old.yaml").write_text("theta: [-11.5, -16.1, -7.6]\n")
    old = FilterConfig.load(tmp_path / "old.yaml")
    assert old.load_noise_rel == 0.0 and old.p0_unrested_soc == FilterConfig().p0_unrested_soc
    (tmp_path / "bad.yaml").write_text("theta: [-11.5, -16.1, -7.6]\nload_noise_rel: -1\n")
    with pytest.raises(FileFormatError, match="load_noise_rel"):
        FilterConfig.load(tmp_path / "bad.yaml")


def test_a_full_cell_reads_one_by_default_and_the_paper_bounds_remain_available():
    current = np.r_[np.zeros(30), np.full(60, 1.0)]
    truth = synthetic.simulate(PROFILE, current[None, :], np.ones(1), np.ones(1), np.full(1, 25.0))
    rec = Record(
        name="full",
        time_s=np.arange(len(current), dtype=float),
        current_a=current,
        voltage_v=truth["voltage_v"][0],
        temperature_c=truth["temperature_c"][0],
        soh=1.0,
        soc_true=truth["soc"][0],
        soc0=1.0,
    )
    batch = SequenceBatch.from_records([rec])
    soc = estimator.run(BatchEkf.from_config(PROFILE, FilterConfig()), batch).soc[0]
    assert soc[:30].min() > 0.999 and soc.max() <= 1.0
    paper = FilterConfig(soc_bounds=(0.01, 0.99))
    assert estimator.run(BatchEkf.from_config(PROFILE, paper), batch).soc[0].max() <= 0.99


@pytest.mark.parametrize("tau_s", [29.0, 600.0])  # the synthetic profile's; a NASA-like one
def test_a_start_under_load_puts_back_the_polarization_built_since_full(tau_s):
    """A sample under load, its voltage the model's after a constant current since the cell was
    full (since empty on charge), gives back its SOC; a rested one its OCV's; the EKF and Coulomb
    counting from the EKF's start guess alike. With a long time constant the steady state ``I R1``
    reads such a cell fuller than it is, and the EKF starts at the polarization of its guess."""
    profile = PROFILE.replace(c1_farad=tau_s / PROFILE.r1_ohm)
    soc = np.array([0.3, 0.9, 0.8, 0.55])
    current = np.array([2.0, 1.5, -1.0, 0.0])  # discharge, discharge, charge, rest
    temperature, soh = np.full(4, 15.0), np.full(4, 0.95)
    params = profile.effective(temperature, soh)
    under_load_s = (
        np.where(current > 0, 1.0 - soc, soc) * params.q_eff_ah * 3600.0 / np.maximum(np.abs(current), 1e-12)
    )
    vrc = current * params.r1_ohm * (1.0 - np.exp(-under_load_s / (params.r1_ohm * params.c1_farad)))
    ocv = profile.ocv_surface.value(soc, temperature)
    voltage = (
        ocv - vrc - current * params.r0_ohm + profile.temp_coeff_v_per_c * (temperature - profile.t_ref_c)
    )
    guess = estimator.soc_from_voltage(profile, voltage, current, temperature, soh)
    np.testing.assert_allclose(guess, soc, atol=1e-8)
    unpolarized = profile.soc_at_voltage(voltage, current, temperature, soh)
    assert np.all(unpolarized[:2] < soc[:2] - 0.005) and unpolarized[2] > soc[2] + 0.005  # reads off without
    steady = profile.soc_at_voltage(voltage, current, temperature, soh, current * params.r1_ohm)
    assert (steady[1] > soc[1] + 0.005) == (tau_s > 100.0)  # 0.1 of a charge at 1.5 A: 475 s under load
    config = FilterConfig()
    for name in ("do_ekf", "coulomb"):
        est = make_estimator(name, profile, config)
        np.testing.assert_allclose(est.initial_soc(voltage, current, temperature, soh), soc, atol=1e-8)
    ekf = make_estimator("do_ekf", profile, config)
    vrc0 = estimator.start_polarization_v(ekf, voltage, current, temperature, soh, np.ones(4, dtype=bool))
    np.testing.assert_allclose(vrc0, vrc, atol=1e-9)


def test_a_rested_voltage_beyond_an_end_of_the_curve_starts_as_a_given_soc(tmp_path):
    """A full cell at rest reads at or above the OCV curve's top (a CC-CV charge relaxing): its
    start is taken as known, in the offline loop, ``dosoc estimate`` and the stream alike; under
    load, or within the curve, it stays a guess."""
    from test_estimate_cli import read_csv, write_csv

    from dosoc_ros.cli import main
    from dosoc_ros.paths import params_dir

    ekf = BatchEkf.from_config(PROFILE, FilterConfig())
    top, bottom = PROFILE.ocv.v_max, PROFILE.ocv.v_min
    volts = np.array([top + 0.02, top + 0.02, bottom - 0.05, 0.5 * (top + bottom)])
    guess = ekf.initial_soc(volts, np.array([0.0, 3.0, 0.0, 0.0]), np.full(4, 25.0), np.ones(4))
    rested = np.array([True, False, True, True])
    assert list(estimator.at_curve_end(ekf, guess, rested)) == [True, False, True, False]

    rec = synthetic.make_scenarios([2])[0]
    n = 600
    cols = {
        "time_s": rec.time_s[:n] - rec.time_s[0],
        "current_a": np.r_[0.0, rec.current_a[1:n]],
        "voltage_v": np.r_[top + 0.01, rec.voltage_v[1:n]],
        "temperature_c": rec.temperature_c[:n],
    }
    cell = str(params_dir() / "synthetic" / "cell.yaml")
    for name, extra in (("given", {"soc0": np.ones(n)}), ("read", {})):
        write_csv(tmp_path / f"{name}.csv", {**cols, **extra})
        assert (
            main(
                [
                    "estimate",
                    str(tmp_path / f"{name}.csv"),
                    "-o",
                    str(tmp_path / f"{name}.out"),
                    "--cell",
                    cell,
                ]
            )
            == 0
        )
    given, read = (read_csv(tmp_path / f"{k}.out") for k in ("given", "read"))
    np.testing.assert_array_equal(read["soc"], given["soc"])
    np.testing.assert_array_equal(read["soc_std"], given["soc_std"])


def test_the_stream_starts_a_rested_full_cell_as_known_and_a_loaded_one_as_a_guess():
    """``ekf_node``'s stream takes the same rule: a rested first sample above the curve's top
    starts with ``p0_known_soc``; the same voltage under a discharge current does not."""
    from dosoc_ros.data.screening import ScreenLimits
    from dosoc_ros.estimation.pipeline import Pipeline
    from dosoc_ros.estimation.stream import EkfStream

    config = FilterConfig()
    top = PROFILE.ocv.v_max
    limits = ScreenLimits.around_ocv(PROFILE.ocv.v_min, top, 1.6, 10.0)
    middle = float(PROFILE.ocv.value(0.5))
    p00 = {}
    for case, current_a, voltage_v in (
        ("full", 0.0, top + 0.02),
        ("loaded", 3.0, top + 0.02),
        ("mid", 0.0, middle),
    ):
        stream = EkfStream(Pipeline(PROFILE, config), 1, limits, 600.0)
        stream.step(0, np.array([current_a]), np.array([voltage_v]), np.array([25.0]))
        p00[case] = stream.ekf_state.p00[0]
    assert p00["full"] < 20 * config.p0_known_soc
    assert p00["loaded"] > 10 * p00["full"] and p00["mid"] > 10 * p00["full"]


def _steady_state_samples():
    """Samples of cells at known SOCs whose voltage is the model's in steady state (V_rc = I R1)."""
    soc = np.array([0.3, 0.55, 0.8, 0.55])
    current = np.array([2.0, 1.5, -1.0, 0.0])  # discharge, discharge, charge, rest
    temperature, soh = np.full(4, 15.0), np.ones(4)
    params = PROFILE.effective(temperature, soh)
    voltage = (
        PROFILE.ocv_surface.value(soc, temperature)
        - current * (params.r0_ohm + params.r1_ohm)
        + PROFILE.temp_coeff_v_per_c * (temperature - PROFILE.t_ref_c)
    )
    return soc, current, voltage, temperature, soh, params


def test_a_start_guessed_under_load_starts_with_the_polarization_it_assumed():
    """The filter starts where the guess read the voltage: V_rc = I R1 under load, so its first
    innovation is nil instead of I R1 (which moved a NASA cell's SOC from 58 % to empty)."""
    soc, current, voltage, temperature, _, params = _steady_state_samples()
    records = [
        Record(f"r{i}", np.arange(3.0), np.full(3, current[i]), np.full(3, voltage[i]),
               np.full(3, temperature[i]), soc_true=np.full(3, soc[i]), soh=1.0)
        for i in range(4)
    ]  # fmt: skip
    batch = SequenceBatch.from_records(records)
    ekf = BatchEkf.from_config(PROFILE, FilterConfig())
    first = next(estimator.iterate(ekf, batch))
    expected = np.where(np.abs(current) > 0.1, current * params.r1_ohm, 0.0)
    np.testing.assert_allclose(first.vrc_v, expected, atol=1e-9)
    np.testing.assert_allclose(first.innovation_v, 0.0, atol=1e-9)
    np.testing.assert_allclose(first.soc, soc, atol=1e-9)
    given = SequenceBatch.from_records([dataclasses.replace(records[0], soc0=0.3)])
    estimator.start_records(ekf, given)  # a given SOC says nothing of the polarization
    assert ekf.state.vrc_v[0] == 0.0


def test_a_loaded_guess_ties_its_soc_error_to_its_polarization_error():
    config = FilterConfig()
    ekf = BatchEkf.from_config(PROFILE, config)
    soc0 = np.full(3, 0.5)
    ekf.start(soc0, known=np.array([True, False, False]), rested=np.array([True, True, False]), vrc0_v=0.05)
    s = ekf.state
    slope = PROFILE.ocv.slope(0.5)
    np.testing.assert_allclose(
        s.p01, [0.0, 0.0, ekf_module.POLARIZATION_TIE * slope * config.p0_unrested_soc]
    )
    np.testing.assert_allclose(
        s.p11, [config.p0[1], config.p0[1], config.p0[1] + slope**2 * config.p0_unrested_soc]
    )
    assert np.all(s.p00 * s.p11 - s.p01**2 > 0)  # a covariance


def test_an_soc_held_at_its_bound_takes_the_rc_voltage_with_it():
    """A correction the clipped SOC cannot take is not left to V_rc: with the two correlated, that
    fed the innovation (a NASA cell guessed full under load: innovation 0.01 -> 8e5 V in 8 steps)."""
    ekf = BatchEkf.from_config(PROFILE, FilterConfig())
    ekf.start(np.array([0.999]), rested=False, vrc0_v=0.05)
    v_full = float(PROFILE.ocv_surface.value(np.array([1.0]), np.array([25.0]))[0])
    innovations = [
        ekf.step(np.array([1.0]), np.array([v_full]), np.array([25.0]), np.ones(1), np.ones(1)).innovation_v[
            0
        ]
        for _ in range(30)
    ]
    assert ekf.state.soc[0] <= 1.0 and np.all(np.abs(innovations) < 0.5)
    assert abs(innovations[-1]) < abs(innovations[0]) + 0.01


def test_the_stream_starts_a_loaded_guess_as_the_offline_loop_does():
    """``ekf_node``'s stream: the same first SOC, V_rc and innovation as :func:`estimator.iterate`."""
    from dosoc_ros.data.screening import ScreenLimits
    from dosoc_ros.estimation.pipeline import Pipeline
    from dosoc_ros.estimation.stream import EkfStream

    soc, current, voltage, temperature, _, params = _steady_state_samples()
    limits = ScreenLimits.around_ocv(PROFILE.ocv.v_min, PROFILE.ocv.v_max, 1.6, 10.0)
    stream = EkfStream(Pipeline(PROFILE, FilterConfig()), 1, limits, 600.0)
    stream.step(0, current[:1], voltage[:1], temperature[:1])
    state = stream.ekf_state
    np.testing.assert_allclose(
        [state.soc[0], state.vrc_v[0]], [soc[0], current[0] * params.r1_ohm[0]], atol=1e-9
    )


def _from_row(rec: Record, row: int) -> Record:
    """``rec`` from its sample ``row`` on."""
    arrays = ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    return dataclasses.replace(rec, **{k: getattr(rec, k)[row:] for k in arrays})


def test_nasa_cycles_cut_minutes_into_their_discharge_start_where_the_cell_is(tmp_path, capsys):
    """B0005's first cycles cut at 20 % of their rows, no SOC hint, their SOH given, with the LOBO
    fold fitted without B0005: its RC branch (about 600 s) has built only part of ``I R1`` there,
    and a steady-state guess read the cells 19 % fuller than they were (``dosoc estimate`` 25 %
    RMSE per cycle; with NASA's Q/R the voltage hardly corrects a start)."""
    from test_estimate_cli import read_csv, write_csv

    from dosoc_ros.cli import main
    from dosoc_ros.data import nasa
    from dosoc_ros.paths import params_dir

    fold = params_dir() / "nasa" / "folds" / "B0005"
    cycles = [_from_row(r, len(r) // 5) for r in nasa.load_cell("B0005")[:5]]
    cols = {
        k: np.concatenate([getattr(r, k) for r in cycles])
        for k in ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    }
    cols["cycle"] = np.concatenate([np.full(len(r), i + 1) for i, r in enumerate(cycles)])
    cols["soh"] = np.concatenate([np.full(len(r), r.soh) for r in cycles])
    src = write_csv(tmp_path / "cut.csv", cols)
    args = ["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", str(fold / "cell.yaml")]
    assert main([*args, "--qr", str(fold / "qr.yaml")]) == 0
    capsys.readouterr()
    error = read_csv(tmp_path / "out.csv")["soc_ekf"] - cols["soc_true"]
    rmse = np.array([np.sqrt(np.mean(error[cols["cycle"] == c] ** 2)) for c in range(1, 6)])
    assert rmse.mean() < 0.04 and rmse.max() < 0.1, rmse  # 2.8 % and 9.3 % (the first cycle, SOH 1)
