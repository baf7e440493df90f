"""Cell profiles that carry temperature: tables of R0, R1, C1, capacity and OCV over a grid."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.paths import params_dir
from dosoc_ros.scalars import SCALARS

GRID = (-20.0, 0.0, 25.0)
TEMPERATURE_COEFFICIENTS = ("k_r0_low_t", "k_r0_high_t", "k_r1_low_t", "k_r1_high_t", "k_q_low_t")


def table_profile(**changes) -> CellProfile:
    base = synthetic.estimator_profile()
    ocv = np.asarray(base.ocv_v)
    fields = dict(
        table_temperature_c=GRID,
        r0_ohm_at_t=(0.08, 0.04, 0.02),
        r1_ohm_at_t=(0.05, 0.02, 0.012),
        c1_farad_at_t=(1500.0, 2000.0, 2500.0),
        capacity_ah_at_t=(1.6, 1.85, 2.0),
        ocv_v_at_t=(tuple(ocv - 0.03), tuple(ocv - 0.01), tuple(ocv)),
        temp_coeff_v_per_c=0.0,
        **dict.fromkeys(TEMPERATURE_COEFFICIENTS, 0.0),
    )
    fields.update(changes)
    return base.replace(**fields)


def test_an_old_profile_still_loads_and_writes_no_table_fields():
    profile = CellProfile.load(params_dir() / "nasa" / "cell.yaml")
    assert not profile.has_temperature_tables
    assert not {"table_temperature_c", "ocv_v_at_t", "r0_ohm_at_t"} & set(profile.to_dict())


def test_a_profile_with_temperature_tables_round_trips_through_yaml(tmp_path):
    profile = table_profile()
    path = profile.save(tmp_path / "cell.yaml")
    again = CellProfile.load(path)
    for key, value in profile.to_dict().items():
        if isinstance(value, str):
            assert again.to_dict()[key] == value
        else:
            np.testing.assert_allclose(
                np.asarray(again.to_dict()[key]), np.asarray(value), rtol=1e-9, err_msg=key
            )
    assert again.ocv_v_at_t[0][0] == pytest.approx(profile.ocv_v[0] - 0.03)


def test_tables_interpolate_in_temperature_hold_beyond_the_grid_and_keep_aging():
    profile = table_profile()
    at = profile.effective(np.array([-30.0, -20.0, -10.0, 25.0, 40.0]), np.ones(5))
    np.testing.assert_allclose(at.r0_ohm, [0.08, 0.08, 0.06, 0.02, 0.02])
    np.testing.assert_allclose(at.q_eff_ah, [1.6, 1.6, 1.725, 2.0, 2.0])
    aged = profile.effective(np.array([25.0]), np.array([0.9]))
    assert float(aged.q_eff_ah[0]) == pytest.approx(2.0 * (1.0 - profile.k_q_age * 0.1))
    one = profile.effective(-10.0, 1.0, SCALARS)
    assert one.r0_ohm == pytest.approx(0.06) and one.c1_farad == pytest.approx(1750.0)


def test_ocv_surface_interpolates_and_inverts_on_floats_numpy_and_torch():
    profile = table_profile()
    surface = profile.ocv_surface
    soc = np.array([0.1, 0.5, 0.9, 0.5])
    temp = np.array([-20.0, -10.0, 25.0, 40.0])
    value, slope = surface.value_and_slope(soc, temp)
    plain = np.interp(soc, profile.ocv_soc, profile.ocv_v)
    np.testing.assert_allclose(value, plain + np.array([-0.03, -0.02, 0.0, 0.0]), atol=1e-12)
    np.testing.assert_allclose(surface.inverse(value, temp), soc, atol=1e-9)
    for k in range(4):
        v, s = surface.value_and_slope(float(soc[k]), float(temp[k]), SCALARS)
        assert v == pytest.approx(value[k], abs=1e-12) and s == pytest.approx(slope[k], abs=1e-9)
    vt, _ = surface.value_and_slope(torch.tensor(soc), temp, torch)
    np.testing.assert_allclose(vt.numpy(), value, atol=1e-12)


def test_one_cell_and_batch_filters_agree_with_tables():
    profile = table_profile()
    rec = synthetic.make_scenarios([3])[0]
    two = SequenceBatch.from_records([rec, rec])
    ekf = BatchEkf(profile, NoiseModel.paper_default())
    batch_soc = run_ekf(ekf, two).soc[0]
    one_soc = run_ekf(ekf, SequenceBatch.from_records([rec])).soc[0]  # the Python-float kernel
    np.testing.assert_allclose(one_soc, batch_soc, rtol=0.0, atol=1e-10)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"table_temperature_c": (0.0,)}, "two or more increasing"),
        ({"table_temperature_c": (0.0, 0.0, 1.0)}, "two or more increasing"),
        ({"r0_ohm_at_t": (0.1, 0.2)}, "needs 3 finite values"),
        ({"c1_farad_at_t": (0.0, 1.0, 2.0)}, "must be positive"),
        ({"k_r0_low_t": 0.01}, "r0_ohm_at_t and k_r0_low_t"),
        ({"ocv_v_at_t": ((3.0, 3.5),) * 3}, "rows of"),
    ],
)
def test_inconsistent_tables_are_refused_naming_the_field(changes, message):
    with pytest.raises(ProfileError, match=message):
        table_profile(**changes)


def test_a_grid_without_tables_is_refused():
    with pytest.raises(ProfileError, match="no table uses it"):
        synthetic.estimator_profile().replace(table_temperature_c=GRID)


def test_estimate_says_where_the_data_lie_beyond_the_temperature_tables(tmp_path, capsys):
    import csv

    from dosoc_ros.cli import main

    cell = table_profile().save(tmp_path / "cell.yaml")
    rec = synthetic.make_scenarios([1])[0]
    hot = rec.temperature_c + 30.0  # beyond the 25 degC end of the grid
    src = tmp_path / "in.csv"
    with open(src, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["time_s", "current_a", "voltage_v", "temperature_c"])
        writer.writerows(zip(rec.time_s, rec.current_a, rec.voltage_v, hot, strict=True))
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", str(cell)]) == 0
    err = capsys.readouterr().err
    assert "beyond the temperatures the profile was fitted on (-20 to 25 degC)" in err and "nearest" in err
    # a profile fitted on samples up to 60 degC (its 25 degC group spanning them) says nothing
    fitted_hot = table_profile().replace(fit_temperature_c=(-22.0, 60.0)).save(tmp_path / "hot.yaml")
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", str(fitted_hot)]) == 0
    assert "beyond" not in capsys.readouterr().err
    assert CellProfile.load(fitted_hot).fit_temperature_c == (-22.0, 60.0)  # round trip
    # a profile without tables: its Arrhenius law, or its resistances held, is said
    plain = synthetic.estimator_profile()
    law = plain.replace(**dict.fromkeys(("k_r0_low_t", "k_r0_high_t", "k_r1_low_t", "k_r1_high_t"), 0.0))
    law = law.replace(resistance_activation_k=3000.0, fit_temperature_c=(20.0, 30.0))
    for profile, says in ((law, "Arrhenius law (B 3000 K)"), (plain, None)):
        path = profile.save(tmp_path / "plain.yaml")
        assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", str(path)]) == 0
        err = capsys.readouterr().err
        if says is None:  # no fit temperatures known (a hand-written profile): nothing to say
            assert "beyond" not in err
        else:
            assert "fitted on (20 to 30 degC)" in err and says in err
    held = plain.replace(fit_temperature_c=(20.0, 30.0)).save(tmp_path / "held.yaml")
    assert main(["estimate", str(src), "-o", str(tmp_path / "out.csv"), "--cell", str(held)]) == 0
    assert "held as fitted" in capsys.readouterr().err
