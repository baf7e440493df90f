"""Resistances beyond the fitted temperatures (``extrapolation_activation_k``): continued by the
Arrhenius law from the nearer end of ``fit_temperature_c``, unchanged within it, alike on every
path, refused where it has no range or clashes with a law over all temperatures, and written by
``dosoc identify`` for profiles that have no law of their own."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from test_identify_cli import identify, records
from test_profile import MINIMAL
from tiny_cells import write_cycles

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.scalars import SCALARS
from dosoc_ros.training.fit_quality import voltage_fit_table
from dosoc_ros.training.identify import extrapolated

FIT_RANGE = (10.0, 30.0)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Two cycles at 25 degC ambient to fit on, one at 0 degC to score."""
    root = tmp_path_factory.mktemp("cell")
    return {
        "hot": write_cycles(root / "hot.csv", 25.0, cycles=2, seed=1),
        "valcold": write_cycles(root / "valcold.csv", 0.0, seed=4),
    }


def held_profile(b: float = 3000.0, **changes) -> CellProfile:
    return CellProfile(
        **{**MINIMAL, "fit_temperature_c": FIT_RANGE, "extrapolation_activation_k": b, **changes}
    )


def test_beyond_the_fitted_range_r0_and_r1_follow_the_law_from_its_nearer_end():
    temps = np.array([-20.0, 0.0, 10.0, 20.0, 30.0, 45.0])
    eff = held_profile().effective(temps, np.ones(6))
    end = np.clip(temps, *FIT_RANGE) + 273.15
    law = np.exp(3000.0 * (1.0 / (temps + 273.15) - 1.0 / end))
    np.testing.assert_allclose(eff.r0_ohm, 0.02 * law, rtol=1e-14)
    np.testing.assert_allclose(eff.r1_ohm, 0.01 * law, rtol=1e-14)
    np.testing.assert_array_equal(eff.r0_ohm[2:5], 0.02)
    assert eff.r0_ohm[1] / 0.02 == pytest.approx(1.474, abs=0.001) and eff.r0_ohm[5] < 0.02
    np.testing.assert_array_equal(eff.c1_farad, 3000.0)
    np.testing.assert_array_equal(eff.q_eff_ah, 2.5)


def test_tables_are_continued_from_their_fitted_range_and_held_between_it_and_the_last_row():
    tabled = held_profile(table_temperature_c=(15.0, 25.0), r0_ohm_at_t=(0.03, 0.02))
    eff = tabled.effective(np.array([5.0, 12.0, 15.0, 20.0]), np.ones(4))
    cold = np.exp(3000.0 * (1.0 / 278.15 - 1.0 / 283.15))
    np.testing.assert_allclose(eff.r0_ohm, [0.03 * cold, 0.03, 0.03, 0.025], rtol=1e-14)


def test_floats_and_the_one_cell_path_read_it_as_arrays_do():
    profile = held_profile(2500.0, k_r1_age=0.4, table_temperature_c=(15.0, 25.0), r0_ohm_at_t=(0.03, 0.02))
    one = ecm.OneCell(profile, 0.9)
    for t in (-40.0, 0.0, 9.99, 10.0, 17.5, 30.0, 55.0):
        want = profile.effective(np.array([t]), np.array([0.9]))
        for got in (one.at(t), profile.effective(t, 0.9, SCALARS)):
            assert got.r0_ohm == pytest.approx(float(want.r0_ohm[0]), rel=4e-16)
            assert got.r1_ohm == pytest.approx(float(want.r1_ohm[0]), rel=4e-16)


def test_it_round_trips_and_a_profile_without_it_saves_as_before(tmp_path):
    path = held_profile(2750.0).save(tmp_path / "cell.yaml")
    assert CellProfile.load(path).extrapolation_activation_k == 2750.0
    plain = CellProfile(**MINIMAL).save(tmp_path / "plain.yaml")
    assert "extrapolation_activation_k" not in plain.read_text()
    assert "follow the Arrhenius law (B 2750 K) from the nearer end of its fitted 10 to 30" in (
        CellProfile.load(path).extrapolation()
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"extrapolation_activation_k": -1.0}, "E_a / R in kelvin, 0 to 10000"),
        ({"extrapolation_activation_k": 3000.0}, "no fit_temperature_c"),
        (
            {
                "extrapolation_activation_k": 3000.0,
                "fit_temperature_c": [0, 20],
                "resistance_activation_k": 2000.0,
            },
            "resistance_activation_k both set",
        ),
        (
            {"extrapolation_activation_k": 3000.0, "fit_temperature_c": [0, 20], "k_r1_low_t": 0.01},
            "k_r1_low_t both set",
        ),
    ],
)
def test_a_law_beyond_without_a_range_or_beside_another_law_is_refused(tmp_path, change, message):
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump({**MINIMAL, **change}))
    with pytest.raises(ProfileError, match=message):
        CellProfile.load(path)


def test_identify_continues_held_resistances_beyond_the_records_and_that_carries_over(
    files, tmp_path, capsys
):
    """Fitted at 25 degC with the resistances held, the tiny cell (whose resistances rise 3 % per
    degC below 25) is read at 0 degC with the law beyond the fit: the validation file at 0 degC
    fits far better than with the 25 degC values held."""
    out = identify(files, ["hot"], [], tmp_path, "--activation-k", "0")
    assert "Arrhenius with B 3000 K beyond" in capsys.readouterr().out
    continued = CellProfile.load(out)
    assert continued.extrapolation_activation_k == 3000.0 and continued.resistance_activation_k == 0.0
    held = CellProfile.load(
        identify(files, ["hot"], [], tmp_path, "--activation-k", "0", "--extrapolation-k", "0")
    )
    assert not held.extrapolates_resistances
    cold = records(files["valcold"])
    fit = {p: voltage_fit_table(p, cold, []).total.train_rmse_v for p in (continued, held)}
    assert fit[continued] < 0.6 * fit[held]
    law = CellProfile.load(identify(files, ["hot"], [], tmp_path))
    assert law.has_temperature_law and extrapolated(law, 3000.0) is law


def test_profile_check_says_the_law_beyond(tmp_path, capsys):
    from dosoc_ros.cli import main

    assert main(["profile", "check", str(held_profile().save(tmp_path / "cell.yaml"))]) == 0
    assert (
        capsys.readouterr()
        .out.rstrip()
        .endswith("fitted at 10 to 30 degC, resistances Arrhenius with B 3000 K beyond")
    )


@pytest.mark.parametrize("temperature_c", [-273.15, -273.0, -300.0, 1e30, -1e30])
def test_a_temperature_no_cell_has_gives_finite_parameters_on_every_path(temperature_c):
    """A rejected sample's temperature still passes through the filter's step (its output is
    dropped): 0 K or 1e30 must not overflow or divide by zero there, on floats or arrays."""
    for profile in (held_profile(), CellProfile(**{**MINIMAL, "resistance_activation_k": 3000.0})):
        one = ecm.OneCell(profile, 1.0).at(temperature_c)
        arrays = profile.effective(np.array([temperature_c]), np.ones(1))
        assert np.isfinite([one.r0_ohm, one.r1_ohm, arrays.r0_ohm[0], arrays.r1_ohm[0]]).all()
        assert one.r0_ohm == pytest.approx(float(arrays.r0_ohm[0]), rel=1e-12)
