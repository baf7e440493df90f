"""The first-order equivalent circuit, written once for every filter, simulator and baseline.

State ``x = [SOC, V_rc]``, current positive on discharge. Over a step ``dt`` with current
``I`` (the current of the step's end sample, held over the interval)::

    SOC'  = SOC - dt I / (3600 Q_eff)
    V_rc' = a V_rc + (1 - a) R1 I,       a = exp(-dt / (R1 C1))
    V     = OCV(SOC) - V_rc - R0 I + k_T (T - T_ref) + M h

with the optional one-state hysteresis of Plett's enhanced self-correcting model, for cells
whose OCV after charge sits above the OCV after discharge (LFP most of all)::

    h'    = b h - (1 - b) sgn(I),            b = exp(-gamma |I| dt / (3600 Q_eff))

``h`` runs from -1 (after discharge) to +1 (after charge) as charge moves, ``M`` is half the
gap between the two branches (``hysteresis_v``) and ``gamma`` how fast the voltage crosses
between them, per unit of SOC moved (``hysteresis_rate``). ``h`` depends on the current alone,
not on the SOC, so a filter carries it beside its state without changing its Jacobian.

R0, R1, C1 and Q_eff at a temperature and SOH come from :func:`effective`. Every function
is elementwise arithmetic, so it runs unchanged on numpy arrays (batches, packs), on torch
tensors (gradients for the Q/R optimiser) and on Python floats (one cell); only the
exponential needs the namespace ``xp`` (numpy, torch, or :data:`~dosoc_ros.scalars.SCALARS`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dosoc_ros.cell.ocv import clip
from dosoc_ros.scalars import SCALARS
from dosoc_ros.units import S_PER_H

#: Limits of a temperature correction factor (the paper's "predefined physical ranges").
TEMP_FACTOR_RANGE = (0.25, 4.0)
#: 0 degC in kelvin, for the Arrhenius law's absolute temperatures.
ZERO_C_K = 273.15
#: Coldest temperature (kelvin) and largest exponent an Arrhenius factor is worked out at. No cell
#: runs near them, but a sample the screen rejects (0 K from a BMS without a sensor, 1e30) still
#: passes through the filter's step before its output is dropped, and must not overflow there.
LAW_FLOOR_K = 1.0
MAX_LAW_EXPONENT = 50.0
#: The temperature tables of R0, R1, C1 and Q_eff, in the order of :class:`EffectiveParams`.
_TABLE_KEYS = ("r0_ohm_at_t", "r1_ohm_at_t", "c1_farad_at_t", "capacity_ah_at_t")


@dataclass
class EffectiveParams:
    """ECM parameters at given temperatures and SOH, as arrays of a common shape.

    A value, never changed once made (memos share it). Not a frozen dataclass: a frozen one
    costs 0.7 us more to make, and the one-cell EKF makes one per step.
    """

    r0_ohm: np.ndarray
    r1_ohm: np.ndarray
    c1_farad: np.ndarray
    q_eff_ah: np.ndarray
    #: Hysteresis half-gap ``M`` at these temperatures (0: none).
    hysteresis_v: np.ndarray | float = 0.0


class EcmCoefficients(Protocol):
    """What :func:`effective` reads of a cell profile (scalars, or per-cell arrays for a pack)."""

    capacity_ah: float
    r0_ohm: float
    r1_ohm: float
    c1_farad: float
    t_ref_c: float
    k_r0_age: float
    k_r1_age: float
    k_c1_age: float
    k_q_age: float
    k_r0_low_t: float
    k_r0_high_t: float
    k_r1_low_t: float
    k_r1_high_t: float
    k_q_low_t: float


def effective(cell: EcmCoefficients, temperature_c, soh, xp=np) -> EffectiveParams:
    """R0, R1, C1 and Q_eff at the given temperatures and SOH (broadcast together).

    With ``d = 1 - SOH``, ``cold = max(T_ref - T, 0)`` and ``hot = max(T - T_ref, 0)``::

        R0    = r0_ohm      (1 + k_r0_age d) clip(1 + k_r0_low_t cold - k_r0_high_t hot) A
        R1    = r1_ohm      (1 + k_r1_age d) clip(1 + k_r1_low_t cold - k_r1_high_t hot) A
        C1    = c1_farad    max(1 - k_c1_age d, 0.1)
        Q_eff = capacity_ah max(1 - k_q_age d, 0.05) max(1 - k_q_low_t cold, 0.5)

    ``clip`` keeps a temperature factor within :data:`TEMP_FACTOR_RANGE`. ``A`` is the Arrhenius
    factor ``exp(B (1 / T - 1 / T_ref))`` of ``B = resistance_activation_k`` (1 where it is 0;
    a profile has either it or the linear coefficients). A profile with
    temperature tables (``r0_ohm_at_t`` and the like over ``table_temperature_c``) takes that
    parameter's temperature dependence from its table instead, interpolated linearly and held
    beyond the table's ends; the aging factor still applies. The hysteresis half-gap
    (``hysteresis_v``, or its table ``hysteresis_v_at_t``) rides along, with no aging. Beyond
    the profile's fitted temperatures ``[low, high]`` (``fit_temperature_c``), R0 and R1 then
    gain ``exp(B_x (1 / T - 1 / T_end))`` with ``T_end = clip(T, low, high)`` and ``B_x =
    extrapolation_activation_k`` (1 within the range, and where ``B_x`` is 0).
    """
    if xp is np:
        temperature_c = np.asarray(temperature_c, dtype=np.float64)
        soh = np.asarray(soh, dtype=np.float64)
    d = 1.0 - soh
    cold = xp.maximum(cell.t_ref_c - temperature_c, 0.0)
    hot = xp.maximum(temperature_c - cell.t_ref_c, 0.0)
    if xp is np:
        cold, hot, d = np.broadcast_arrays(cold, hot, d)
    low, high = TEMP_FACTOR_RANGE
    g_r0 = clip(1.0 + cell.k_r0_low_t * cold - cell.k_r0_high_t * hot, low, high, xp)
    g_r1 = clip(1.0 + cell.k_r1_low_t * cold - cell.k_r1_high_t * hot, low, high, xp)
    activation = getattr(cell, "resistance_activation_k", 0.0)
    if np.any(activation):
        law = arrhenius(activation, temperature_c, cell.t_ref_c, xp)
        g_r0, g_r1 = g_r0 * law, g_r1 * law
    f_r0, f_r1, f_c1, f_q = aging = _aging(cell, d, xp)
    params = EffectiveParams(
        r0_ohm=cell.r0_ohm * f_r0 * g_r0,
        r1_ohm=cell.r1_ohm * f_r1 * g_r1,
        c1_farad=cell.c1_farad * f_c1,
        q_eff_ah=cell.capacity_ah * f_q * xp.maximum(1.0 - cell.k_q_low_t * cold, 0.5),
        hysteresis_v=getattr(cell, "hysteresis_v", 0.0),
    )
    if getattr(cell, "table_temperature_c", ()):
        params = _from_tables(cell, params, temperature_c, aging, xp)
    if np.any(getattr(cell, "extrapolation_activation_k", 0.0)):
        law = extrapolation_factor(cell, temperature_c, xp)
        params = EffectiveParams(
            params.r0_ohm * law, params.r1_ohm * law, params.c1_farad, params.q_eff_ah, params.hysteresis_v
        )
    return params


def extrapolation_factor(cell: EcmCoefficients, temperature_c, xp=np):
    """``exp(B_x (1 / T - 1 / T_end))``, ``T_end = clip(T, low, high)``: what R0 and R1 gain beyond
    the fitted temperatures ``fit_temperature_c`` (1 within them) by ``extrapolation_activation_k``."""
    low, high = cell.fit_temperature_c
    return arrhenius(cell.extrapolation_activation_k, temperature_c, clip(temperature_c, low, high, xp), xp)


def arrhenius(b, temperature_c, reference_c, xp=np):
    """``exp(b (1 / T - 1 / T_ref))`` in kelvin (arrays or torch), ``T`` at least
    :data:`LAW_FLOOR_K` and the exponent at most :data:`MAX_LAW_EXPONENT`; NaN stays NaN."""
    kelvin = clip(temperature_c + ZERO_C_K, LAW_FLOOR_K, None, xp)
    return xp.exp(
        clip(b * (1.0 / kelvin - 1.0 / (reference_c + ZERO_C_K)), -MAX_LAW_EXPONENT, MAX_LAW_EXPONENT, xp)
    )


def arrhenius_one(b: float, temperature_c: float, inverse_reference_k: float) -> float:
    """:func:`arrhenius` on floats (``inverse_reference_k`` = 1 / T_ref in kelvin), the same bounds."""
    kelvin = temperature_c + ZERO_C_K
    kelvin = LAW_FLOOR_K if kelvin < LAW_FLOOR_K else kelvin
    x = b * (1.0 / kelvin - inverse_reference_k)
    x = MAX_LAW_EXPONENT if x > MAX_LAW_EXPONENT else (-MAX_LAW_EXPONENT if x < -MAX_LAW_EXPONENT else x)
    return math.exp(x)


def _aging(cell: EcmCoefficients, d, xp) -> tuple:
    """The aging factors of R0, R1, C1 and Q_eff at ``d = 1 - SOH`` (see :func:`effective`)."""
    return (
        1.0 + cell.k_r0_age * d,
        1.0 + cell.k_r1_age * d,
        xp.maximum(1.0 - cell.k_c1_age * d, 0.1),
        xp.maximum(1.0 - cell.k_q_age * d, 0.05),
    )


def _from_tables(cell, params: EffectiveParams, temperature_c, aging: tuple, xp) -> EffectiveParams:
    """``params`` with each tabulated parameter read from its temperature table (times its ``aging``)."""
    grid = cell.table_temperature_c
    aging = dict(zip(_TABLE_KEYS, aging, strict=True))
    fields = dict(zip(_TABLE_KEYS, list(params.__dict__)[:4], strict=True))
    values = dict(params.__dict__)
    for table_key, name in fields.items():
        table = getattr(cell, table_key)
        if len(table):
            values[name] = _interp(temperature_c, grid, table, xp) * aging[table_key]
    hysteresis = getattr(cell, "hysteresis_v_at_t", ())
    if len(hysteresis):
        values["hysteresis_v"] = _interp(temperature_c, grid, hysteresis, xp)
    return EffectiveParams(**values)


def _interp(x, grid, table, xp):
    """Piecewise-linear ``table(grid)`` at ``x``, held beyond the ends (floats or numpy).

    On a float it is ``np.interp``'s arithmetic, so both give the same value to the bit.
    """
    if xp is np:
        return np.interp(x, grid, table)
    j, dx = _segment(float(x), grid)
    return table[j] if dx == 0.0 else (table[j + 1] - table[j]) / (grid[j + 1] - grid[j]) * dx + table[j]


def _segment(x: float, grid) -> tuple[int, float]:
    """Where ``np.interp`` places ``x`` on ``grid``: the knot ``j`` below and ``x - grid[j]``.

    ``dx`` is 0 at a knot and beyond the ends (``j`` the nearest end), where ``np.interp``
    returns the table value itself; NaN stays NaN.
    """
    if x != x:
        return 0, x
    if x <= grid[0]:
        return 0, 0.0
    if x >= grid[-1]:
        return len(grid) - 1, 0.0
    j = bisect.bisect_right(grid, x) - 1
    return j, x - grid[j]


class OneCell:
    """One cell's ECM parameters at one SOH, on Python floats, read at each sample's temperature.

    The one-cell EKF's path (:meth:`at` per sample): its SOH changes per record and its
    temperature every sample, so the aging factors are worked out once here and a sample pays
    only the temperature part, a microsecond less than :func:`effective` on floats. Same
    formulas, same order of operations: :func:`effective`'s values to the bit, but for the
    Arrhenius factor of a profile with one, whose exponential libm and numpy may round one unit
    in the last place apart.
    """

    def __init__(self, cell: EcmCoefficients, soh: float) -> None:
        self.cell, self.soh = cell, soh
        aging = f_r0, f_r1, f_c1, f_q = _aging(cell, 1.0 - soh, SCALARS)
        self._aged = (cell.r0_ohm * f_r0, cell.r1_ohm * f_r1, cell.c1_farad * f_c1, cell.capacity_ah * f_q)
        self._coeffs = (cell.t_ref_c, cell.k_r0_low_t, cell.k_r0_high_t, cell.k_r1_low_t, cell.k_r1_high_t)
        self._k_q_low_t = cell.k_q_low_t
        self._activation_k = float(getattr(cell, "resistance_activation_k", 0.0))
        self._inverse_ref_k = 1.0 / (cell.t_ref_c + ZERO_C_K)
        self._hysteresis_v = getattr(cell, "hysteresis_v", 0.0)
        self._grid = tuple(getattr(cell, "table_temperature_c", ()))
        self._tables = _one_cell_tables(cell, aging) if self._grid else ()
        self._beyond_k = float(getattr(cell, "extrapolation_activation_k", 0.0))
        self._fit_range = tuple(getattr(cell, "fit_temperature_c", ())) if self._beyond_k else ()

    def at(self, temperature_c: float) -> EffectiveParams:
        """R0, R1, C1, Q_eff and the hysteresis half-gap at ``temperature_c``."""
        t_ref, k_r0_low, k_r0_high, k_r1_low, k_r1_high = self._coeffs
        cold, hot = t_ref - temperature_c, temperature_c - t_ref
        cold, hot = 0.0 if cold < 0.0 else cold, 0.0 if hot < 0.0 else hot
        low, high = TEMP_FACTOR_RANGE
        g_r0 = 1.0 + k_r0_low * cold - k_r0_high * hot
        g_r1 = 1.0 + k_r1_low * cold - k_r1_high * hot
        g_r0 = low if g_r0 < low else (high if g_r0 > high else g_r0)
        g_r1 = low if g_r1 < low else (high if g_r1 > high else g_r1)
        if self._activation_k:
            law = arrhenius_one(self._activation_k, temperature_c, self._inverse_ref_k)
            g_r0, g_r1 = g_r0 * law, g_r1 * law
        g_q = 1.0 - self._k_q_low_t * cold
        r0, r1, c1, q = self._aged
        values = [
            r0 * g_r0,
            r1 * g_r1,
            c1,
            q * (0.5 if g_q < 0.5 else g_q),
            self._hysteresis_v,
        ]
        if self._tables:
            j, dx = _segment(temperature_c, self._grid)
            for index, table, slopes, aging in self._tables:
                value = table[j] if dx == 0.0 else slopes[j] * dx + table[j]
                values[index] = value if aging is None else value * aging
        if self._beyond_k and not self._fit_range[0] <= temperature_c <= self._fit_range[1]:
            low, high = self._fit_range  # within them the factor is 1 exactly: skipped
            end = low if temperature_c < low else high
            law = arrhenius_one(self._beyond_k, temperature_c, 1.0 / (end + ZERO_C_K))
            values[0], values[1] = values[0] * law, values[1] * law
        return EffectiveParams(*values)


def _one_cell_tables(cell: EcmCoefficients, aging: tuple) -> tuple:
    """``(field index, table, segment slopes, aging factor or None)`` of each tabulated parameter.

    The slopes are ``np.interp``'s own, ``dy / dx`` per segment, worked out once; the
    hysteresis table has no aging.
    """
    grid = cell.table_temperature_c
    keys = (*_TABLE_KEYS, "hysteresis_v_at_t")
    out = []
    for index, (key, factor) in enumerate(zip(keys, (*aging, None), strict=True)):
        table = tuple(getattr(cell, key, ()))
        if len(table):
            slopes = tuple((table[j + 1] - table[j]) / (grid[j + 1] - grid[j]) for j in range(len(grid) - 1))
            out.append((index, table, slopes, factor))
    return tuple(out)


def rc_factor(dt_s, params: EffectiveParams, xp=np):
    """``a = exp(-dt / (R1 C1))``: how much of ``V_rc`` is left after ``dt``."""
    return xp.exp(-dt_s / (params.r1_ohm * params.c1_farad))


def soc_after(soc, current_a, dt_s, q_eff_ah):
    """SOC after ``dt_s`` of ``current_a`` (Coulomb counting over one step, unclipped)."""
    return soc - dt_s * current_a / (S_PER_H * q_eff_ah)


def charge_fraction(current_a, dt_s, q_eff_ah):
    """The SOC that ``current_a`` over ``dt_s`` removes: what :func:`soc_after` subtracts."""
    return current_a * dt_s / (S_PER_H * q_eff_ah)


def vrc_after(vrc_v, current_a, a, r1_ohm):
    """RC voltage after a step whose relaxation factor is ``a`` (:func:`rc_factor`)."""
    return a * vrc_v + (1.0 - a) * r1_ohm * current_a


def hysteresis_factor(charge_moved, rate, xp=np):
    """``b = exp(-gamma |u|)``: how much of the hysteresis state is left after ``u`` of SOC moved."""
    return xp.exp(-rate * xp.abs(charge_moved))


def hysteresis_after(h, current_a, b, xp=np):
    """The hysteresis state after a step whose factor is ``b`` (:func:`hysteresis_factor`).

    Discharge drives it towards -1, charge towards +1; at rest it holds.
    """
    return b * h - (1.0 - b) * xp.sign(current_a)


def terminal_voltage(ocv_v, vrc_v, current_a, r0_ohm, temperature_c, temp_coeff_v_per_c, t_ref_c):
    """Measurement model: ``OCV - V_rc - R0 I + k_T (T - T_ref)`` (``ocv_v`` includes ``M h``)."""
    return ocv_v - vrc_v - r0_ohm * current_a + temp_coeff_v_per_c * (temperature_c - t_ref_c)


def rested_ocv(voltage_v, current_a, r0_ohm, temperature_c, temp_coeff_v_per_c, t_ref_c):
    """The OCV that a measured voltage implies with ``V_rc = 0`` (a rested cell)."""
    return voltage_v + r0_ohm * current_a - temp_coeff_v_per_c * (temperature_c - t_ref_c)
