"""The resistances' Arrhenius law (``resistance_activation_k``): what it does to R0 and R1, how a
profile holding it loads and is refused, and that every path (arrays, floats, the one-cell
filter's parameters) reads it alike."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from test_profile import MINIMAL

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.scalars import SCALARS


def law_profile(b: float = 3000.0) -> CellProfile:
    return CellProfile(**{**MINIMAL, "resistance_activation_k": b})


def test_r0_and_r1_follow_the_law_and_nothing_else_does():
    profile = law_profile()
    temps = np.array([-20.0, 0.0, 25.0, 45.0])
    eff = profile.effective(temps, np.ones(4))
    want = np.exp(3000.0 * (1.0 / (temps + 273.15) - 1.0 / 298.15))
    np.testing.assert_allclose(eff.r0_ohm, 0.02 * want, rtol=1e-14)
    np.testing.assert_allclose(eff.r1_ohm, 0.01 * want, rtol=1e-14)
    assert eff.r0_ohm[2] == 0.02 and eff.r0_ohm[1] / eff.r0_ohm[2] == pytest.approx(2.512, abs=0.001)
    np.testing.assert_array_equal(eff.c1_farad, 3000.0)
    np.testing.assert_array_equal(eff.q_eff_ah, 2.5)


def test_without_the_law_the_parameters_are_as_before_to_the_bit():
    plain, zero = CellProfile(**MINIMAL), law_profile(0.0)
    temps = np.linspace(-30.0, 60.0, 31)
    for name in ("r0_ohm", "r1_ohm", "c1_farad", "q_eff_ah"):
        np.testing.assert_array_equal(
            getattr(zero.effective(temps, 0.9), name), getattr(plain.effective(temps, 0.9), name)
        )


def test_floats_and_the_one_cell_path_read_the_law_as_arrays_do():
    """The exponential is libm's on floats and numpy's on arrays: equal to an ulp, not to the bit."""
    profile = law_profile(2500.0).replace(k_r0_age=0.5)
    one = ecm.OneCell(profile, 0.9)
    for t in (-40.0, -10.0, 0.0, 24.9, 25.0, 37.5, 60.0):
        want = profile.effective(np.array([t]), np.array([0.9]))
        for got in (one.at(t), profile.effective(t, 0.9, SCALARS)):
            assert got.r0_ohm == pytest.approx(float(want.r0_ohm[0]), rel=4e-16)
            assert got.r1_ohm == pytest.approx(float(want.r1_ohm[0]), rel=4e-16)
    assert one.at(25.0).r0_ohm == 0.02 * 1.05  # the aging factor alone at the reference
    assert math.isnan(one.at(math.nan).r0_ohm)


def test_the_law_round_trips_and_an_old_profile_loads_without_it(tmp_path):
    path = law_profile(2750.0).save(tmp_path / "cell.yaml")
    assert CellProfile.load(path).resistance_activation_k == 2750.0
    old = tmp_path / "old.yaml"
    old.write_text(yaml.safe_dump(MINIMAL))
    assert CellProfile.load(old).resistance_activation_k == 0.0
    assert "resistance_activation_k" not in CellProfile.load(old).save(tmp_path / "again.yaml").read_text()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"resistance_activation_k": -100.0}, "E_a / R in kelvin, 0 to 10000"),
        ({"resistance_activation_k": 2.0e4}, "0 to 83 kJ/mol"),
        ({"resistance_activation_k": 3000.0, "k_r0_low_t": 0.03}, "k_r0_low_t both set"),
        (
            {
                "resistance_activation_k": 3000.0,
                "table_temperature_c": [0.0, 25.0],
                "r1_ohm_at_t": [0.02, 0.01],
            },
            "r1_ohm_at_t both set",
        ),
    ],
)
def test_a_law_no_cell_has_or_two_laws_for_one_resistance_are_refused(tmp_path, change, message):
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump({**MINIMAL, **change}))
    with pytest.raises(ProfileError, match=message):
        CellProfile.load(path)


def test_a_law_with_a_capacity_table_is_one_law_per_parameter():
    profile = law_profile().replace(table_temperature_c=(0.0, 25.0), capacity_ah_at_t=(2.2, 2.5))
    eff = profile.effective(np.array([0.0]), np.array([1.0]))
    assert eff.q_eff_ah[0] == pytest.approx(2.2) and eff.r0_ohm[0] == pytest.approx(0.02 * 2.5116, rel=1e-4)


def test_profile_check_says_how_the_profile_carries_temperature(tmp_path, capsys):
    from dosoc_ros.cli import main

    path = law_profile().replace(fit_temperature_c=(20.0, 30.0)).save(tmp_path / "cell.yaml")
    assert main(["profile", "check", str(path)]) == 0
    assert (
        capsys.readouterr()
        .out.rstrip()
        .endswith("resistances Arrhenius with B 3000 K, fitted at 20 to 30 degC")
    )


def test_the_fits_factor_is_the_models_law_and_one_where_a_temperature_is_missing():
    from dosoc_ros.training.identify import arrhenius_factor

    temps = np.array([[-10.0, 0.0, np.nan], [25.0, 40.0, np.inf]])
    factor = arrhenius_factor(temps, 25.0, 3000.0)
    profile = law_profile()
    np.testing.assert_allclose(factor[:, :2], profile.effective(temps[:, :2], 1.0).r0_ohm / 0.02, rtol=1e-14)
    assert factor[0, 2] == 1.0 and factor[1, 2] == pytest.approx(np.exp(-3000.0 / 298.15))
    np.testing.assert_array_equal(arrhenius_factor(temps, 25.0, 0.0), np.ones_like(temps))
