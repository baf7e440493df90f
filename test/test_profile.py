"""Cell profiles: loading, validation with named fields, OCV interpolation."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from dosoc_ros.cell.ocv import OcvTable
from dosoc_ros.cell.profile import CellProfile, ProfileError
from dosoc_ros.data import synthetic
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import params_dir

PARAMS = params_dir()

MINIMAL = {
    "capacity_ah": 2.5,
    "r0_ohm": 0.02,
    "r1_ohm": 0.01,
    "c1_farad": 3000.0,
    "temp_coeff_v_per_c": 0.0,
    "t_ref_c": 25.0,
    "ocv_soc": [0.0, 0.5, 1.0],
    "ocv_v": [3.0, 3.7, 4.2],
}


def write(tmp_path, data, name="cell.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_minimal_profile_has_no_aging_except_capacity(tmp_path):
    profile = CellProfile.load(write(tmp_path, MINIMAL))
    eff = profile.effective(np.array([0.0, 25.0, 45.0]), np.array([1.0, 0.9, 0.8]))
    np.testing.assert_allclose(eff.r0_ohm, 0.02)
    np.testing.assert_allclose(eff.r1_ohm, 0.01)
    np.testing.assert_allclose(eff.c1_farad, 3000.0)
    np.testing.assert_allclose(eff.q_eff_ah, [2.5, 2.25, 2.0])


def test_json_profile_loads(tmp_path):
    import json

    path = tmp_path / "cell.json"
    path.write_text(json.dumps(MINIMAL))
    assert CellProfile.load(path).capacity_ah == 2.5


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"ocv_v": [3.0, 3.9, 3.8]}, "ocv"),
        ({"ocv_soc": [0.0, 0.6, 0.5]}, "ocv_soc"),
        ({"r0_ohm": -0.01}, "r0_ohm"),
        ({"r1_ohm": 0.0}, "r1_ohm"),
        ({"capacity_ah": -1.0}, "capacity_ah"),
        ({"c1_farad": "big"}, "c1_farad"),
        ({"ocv_v": [3.0, 3.5]}, "ocv"),
        ({"k_r0_low_t": -0.1}, "k_r0_low_t"),
        ({"capacity": 2.0}, "unknown"),
    ],
)
def test_bad_profile_is_refused_with_field_named(tmp_path, change, field):
    with pytest.raises(ProfileError, match=field):
        CellProfile.load(write(tmp_path, {**MINIMAL, **change}))


def test_missing_field_is_named(tmp_path):
    data = dict(MINIMAL)
    del data["c1_farad"]
    with pytest.raises(ProfileError, match="c1_farad"):
        CellProfile.load(write(tmp_path, data))


def test_unreadable_or_non_mapping_file(tmp_path):
    with pytest.raises(FileFormatError, match="cannot read"):
        CellProfile.load(tmp_path / "absent.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(FileFormatError, match="mapping"):
        CellProfile.load(tmp_path / "list.yaml")
    (tmp_path / "bad.yaml").write_text("capacity_ah: [1,\n")
    with pytest.raises(FileFormatError, match="not valid YAML"):
        CellProfile.load(tmp_path / "bad.yaml")


def test_ocv_value_slope_inverse():
    table = OcvTable(np.array([0.0, 0.5, 1.0]), np.array([3.0, 3.5, 4.5]))
    np.testing.assert_allclose(table.value([0.25, 0.75]), [3.25, 4.0])
    np.testing.assert_allclose(table.slope([0.25, 0.75, 1.0]), [1.0, 2.0, 2.0])
    np.testing.assert_allclose(table.inverse(table.value([0.1, 0.6, 0.9])), [0.1, 0.6, 0.9])
    value, slope = table.value_and_slope(np.array([0.25, 0.75]))
    np.testing.assert_allclose(value, [3.25, 4.0])
    np.testing.assert_allclose(slope, [1.0, 2.0])
    assert table.inverse(5.0) == 1.0 and table.inverse(2.0) == 0.0


def test_save_load_round_trip(tmp_path):
    profile = synthetic.reference_profile()
    again = CellProfile.load(profile.save(tmp_path / "ref.yaml"))
    assert again == profile


def test_shipped_synthetic_profiles_match_the_generator():
    assert CellProfile.load(PARAMS / "synthetic" / "cell.yaml") == synthetic.estimator_profile()
    assert CellProfile.load(PARAMS / "synthetic" / "cell_reference.yaml") == synthetic.reference_profile()


def test_estimator_mismatch_is_the_papers():
    ref, est = synthetic.reference_profile(), synthetic.estimator_profile()
    assert est.r0_ohm == pytest.approx(0.88 * ref.r0_ohm)
    assert est.r1_ohm == pytest.approx(1.18 * ref.r1_ohm)
    assert est.c1_farad == pytest.approx(0.82 * ref.c1_farad)
    assert est.temp_coeff_v_per_c == pytest.approx(0.65 * ref.temp_coeff_v_per_c)
    soc = np.array(ref.ocv_soc)
    bias = 0.008 * np.sin(np.pi * soc) - 0.006 * (soc - 0.5)
    np.testing.assert_allclose(np.array(est.ocv_v) - np.array(ref.ocv_v), bias, atol=2e-6)


def test_temperature_and_aging_move_parameters_the_right_way():
    ref = synthetic.reference_profile()
    cold, warm, hot = ref.effective(np.array([0.0, 25.0, 45.0]), np.ones(3)).r0_ohm
    assert cold > warm > hot
    new, old = ref.effective(np.array([25.0, 25.0]), np.array([1.0, 0.8])).q_eff_ah
    assert old == pytest.approx(new * (1 - 1.15 * 0.2))


def test_a_qr_file_given_as_a_profile_is_named_as_one(capsys):
    from dosoc_ros.cli import main
    from dosoc_ros.paths import params_dir

    assert main(["profile", "check", str(params_dir() / "nasa" / "qr.yaml")]) == 2
    err = capsys.readouterr().err
    assert (
        "a Q/R file (theta, p0, ...), not a cell profile; it goes where a Q/R file is asked for" in err
        and "unknown" not in err
    )
