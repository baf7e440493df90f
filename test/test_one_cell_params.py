"""The one-cell EKF's ECM parameters on Python floats equal the array path's, bit for bit (but
for an Arrhenius law's exponential, to an ulp).

:class:`~dosoc_ros.cell.ecm.OneCell` works out a cell's aging factors once per SOH and the
temperature part per sample; it must give exactly what :func:`~dosoc_ros.cell.ecm.effective`
gives on numpy arrays: every profile shipped, temperatures below, inside, on and beyond a
table's grid and around the reference, SOH values that hit the clamps of the aging factors.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.paths import params_dir
from dosoc_ros.scalars import SCALARS

FIELDS = ("r0_ohm", "r1_ohm", "c1_farad", "q_eff_ah", "hysteresis_v")
GRID = (-20.0, 0.0, 25.0, 45.0)
SOH_VALUES = (1.0, 0.97, 0.9, 0.8123, 0.5, 0.0, 1.1)


def every_table_profile() -> CellProfile:
    """The synthetic estimator cell with every temperature table, hysteresis's included."""
    base = synthetic.estimator_profile()
    ocv = np.asarray(base.ocv_v)
    return base.replace(
        table_temperature_c=GRID,
        r0_ohm_at_t=(0.08, 0.041, 0.02, 0.017),
        r1_ohm_at_t=(0.05, 0.023, 0.012, 0.0113),
        c1_farad_at_t=(1500.0, 2010.0, 2500.0, 2700.0),
        capacity_ah_at_t=(1.6, 1.85, 2.0, 2.01),
        ocv_v_at_t=tuple(tuple(ocv + dv) for dv in (-0.03, -0.01, 0.0, 0.004)),
        hysteresis_v_at_t=(0.03, 0.021, 0.015, 0.011),
        hysteresis_rate=40.0,
        **dict.fromkeys(("k_r0_low_t", "k_r0_high_t", "k_r1_low_t", "k_r1_high_t", "k_q_low_t"), 0.0),
    )


def profiles() -> dict[str, CellProfile]:
    shipped = {n: CellProfile.load(params_dir() / n / "cell.yaml") for n in ("synthetic", "nasa", "flat_ocv")}
    shipped["panasonic"] = CellProfile.load(params_dir() / "panasonic_18650pf" / "cell.yaml")
    return shipped | {"every_table": every_table_profile()}


def temperatures(profile: CellProfile) -> list[float]:
    """Around the reference, far out, every grid knot and between knots, and NaN."""
    rng = np.random.default_rng(3)
    grid = list(profile.table_temperature_c)
    ref = profile.t_ref_c
    fixed = [ref, ref - 1e-9, ref + 1e-9, -60.0, -40.0, 0.0, 80.0, 300.0, math.nan, *grid]
    between = [a + f * (b - a) for a, b in itertools.pairwise(grid) for f in (0.1, 0.5, 0.77)]
    return fixed + between + [float(t) for t in rng.uniform(-50.0, 70.0, 40)]


def assert_bitwise(
    got: ecm.EffectiveParams, want: ecm.EffectiveParams, where: str, law: bool = False
) -> None:
    """Equal to the bit; R0 and R1 of a profile with an Arrhenius law (over all temperatures or
    beyond its fitted ones) to an ulp or so, since libm's
    and numpy's exponentials may round apart (``test_arrhenius_law.py``)."""
    for name in FIELDS:
        a, b = float(getattr(got, name)), float(np.asarray(getattr(want, name)).reshape(-1)[0])
        if law and name in ("r0_ohm", "r1_ohm") and math.isfinite(b):
            assert a == pytest.approx(b, rel=4e-16), f"{name} at {where}: {a!r} != {b!r}"
            continue
        assert a == b or (math.isnan(a) and math.isnan(b)), f"{name} at {where}: {a!r} != {b!r}"


@pytest.mark.parametrize("name", list(profiles()))
def test_one_cell_parameters_equal_the_array_path_bit_for_bit(name):
    profile = profiles()[name]
    for soh in SOH_VALUES:
        one = ecm.OneCell(profile, soh)
        for t in temperatures(profile):
            want = profile.effective(np.array([t]), np.array([soh]))
            law = profile.has_temperature_law or profile.extrapolates_resistances
            assert_bitwise(one.at(t), want, f"T={t}, SOH={soh}", law)
            assert_bitwise(profile.effective(t, soh, SCALARS), want, f"T={t}, SOH={soh} (effective)", law)


def test_the_float_interpolation_is_numpys_to_the_bit():
    rng = np.random.default_rng(11)
    grid = tuple(np.cumsum(rng.uniform(0.1, 10.0, 7)) - 20.0)
    table = tuple(rng.uniform(-3.0, 3.0, 7))
    for x in [*grid, *rng.uniform(grid[0] - 5.0, grid[-1] + 5.0, 500), -math.inf, math.inf, math.nan]:
        got, want = ecm._interp(float(x), grid, table, SCALARS), float(np.interp(x, grid, table))
        assert got == want or (math.isnan(got) and math.isnan(want)), x


def test_the_one_cell_filter_follows_a_new_soh_and_a_new_profile():
    """The per-SOH parameters are made again when the SOH (a new record) or the profile changes."""
    rec = synthetic.make_scenarios([5])[0]
    first, second = synthetic.estimator_profile(), every_table_profile()
    one, two = (BatchEkf(first, NoiseModel.paper_default()) for _ in range(2))
    one.reset(np.array([0.7]))
    two.reset(np.array([0.7, 0.7]))
    for k in range(300):
        if k == 200:
            one.profile = two.profile = second
        soh = 0.95 if k < 100 else 0.85
        args = [np.array([x]) for x in (rec.current_a[k], rec.voltage_v[k], rec.temperature_c[k], 1.0)]
        a = one.step(*args, np.array([soh]))
        b = two.step(*(np.repeat(x, 2) for x in args), np.full(2, soh))
        np.testing.assert_allclose(a.soc, b.soc[:1], rtol=1e-12, err_msg=f"soc at {k}")
        np.testing.assert_allclose(a.voltage_pred_v, b.voltage_pred_v[:1], rtol=1e-12, err_msg=f"V at {k}")
    assert one._cell_one.soh == 0.85 and one._cell_one.cell is second


@pytest.mark.parametrize("name", list(profiles()))
def test_the_float_ocv_lookup_equals_the_array_path_bit_for_bit(name):
    """OCV and slope on floats (the one-cell EKF's measurement) as numpy gives them: SOC inside,
    on the knots and beyond the table, at every temperature the parameters are checked at."""
    surface = profiles()[name].ocv_surface
    rng = np.random.default_rng(5)
    socs = [-0.2, 0.0, 1.0, 1.3, *surface.soc.tolist(), *rng.uniform(0.0, 1.0, 30).tolist()]
    for soc, t in itertools.product(socs, [tt for tt in temperatures(profiles()[name]) if math.isfinite(tt)]):
        got = surface.value_and_slope(soc, t, SCALARS)
        want = surface.value_and_slope(np.array([soc]), np.array([t]))
        for a, b in zip(got, want, strict=True):
            assert float(a) == float(b[0]), f"SOC {soc}, T {t}: {float(a)!r} != {float(b[0])!r}"
