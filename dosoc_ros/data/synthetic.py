"""Synthetic Monte Carlo benchmark (Algorithm 1 of the paper), deterministic from a seed.

150 scenarios of 900 samples of a first-order ECM cell with the Appendix A reference
parameters, shuffled with a fixed seed into 96 training, 24 internal-validation and 30
final-validation scenarios. The estimator is given a deliberately wrong cell
(:func:`estimator_profile`): R0 x0.88, R1 x1.18, C1 x0.82, k_T x0.65 and the OCV bias
``b(SOC) = 0.008 sin(pi SOC) - 0.006 (SOC - 0.5)``.

The paper leaves these choices open; dosoc_ros makes them as follows.

- OCV table: a typical NMC/graphite 18650 curve, 101 points, 3.00 V at SOC 0 to 4.19 V
  at SOC 1 (:func:`reference_ocv`, a monotone cubic through twelve anchor points).
- Sampling: ``dt = 1 s``; 900 samples are 15 minutes.
- Initial conditions: ``SOC0 ~ U(0.35, 0.95)``, ``SOH0 ~ U(0.80, 1.00)`` (constant within
  the 15-minute scenario), ambient ``T_amb ~ U(0, 40) degC``.
- Current: the first 10 s at rest, then piecewise-constant segments of 5-60 s drawn from
  a drive-like mixture (40 % cruise at 0.3-1.5C, 25 % acceleration at 1.5-2.5C, 20 %
  regenerative charge at 0.2-1C, 15 % rest), plus a 0.05C ripple. If a draw would take SOC
  below 0.05 the scenario's discharge levels are scaled down until it does not.
- Temperature: a lumped thermal model, heat ``I^2 (R0 + R1)`` into 40 J/K with a 600 s
  time constant towards ambient.
- Sensors: white noise sigma 2 mV / 10 mA / 0.2 degC; per-scenario bias
  U(-3, 3) mV / U(-20, 20) mA / U(-0.5, 0.5) degC. The reference SOC integrates the true
  current; the estimator sees only the measured signals and the scenario's SOH.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record
from dosoc_ros.units import S_PER_H

DEFAULT_SEED = 447
N_SCENARIOS = 150
N_SAMPLES = 900
DT_S = 1.0
SPLIT = (96, 24, 30)

#: Estimator mismatch of section 2.1.
MISMATCH = {"r0_ohm": 0.88, "r1_ohm": 1.18, "c1_farad": 0.82, "temp_coeff_v_per_c": 0.65}

_THERMAL_MASS_J_PER_K = 40.0
_THERMAL_TAU_S = 600.0
_NOISE_SIGMA = {"voltage_v": 0.002, "current_a": 0.010, "temperature_c": 0.2}
_BIAS_HALF_RANGE = {"voltage_v": 0.003, "current_a": 0.020, "temperature_c": 0.5}


#: Anchor points of the reference OCV curve (SOC, volts), a typical NMC/graphite 18650.
_OCV_ANCHORS = (
    (0.00, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00),
    (3.00, 3.35, 3.45, 3.55, 3.61, 3.65, 3.70, 3.77, 3.85, 3.94, 4.05, 4.19),
)


def reference_ocv(soc: np.ndarray) -> np.ndarray:
    """The reference OCV curve: a monotone cubic (PCHIP) through :data:`_OCV_ANCHORS`."""
    return PchipInterpolator(*_OCV_ANCHORS)(np.clip(soc, 0.0, 1.0))


def ocv_bias(soc: np.ndarray) -> np.ndarray:
    """The estimator's OCV error ``b(SOC)`` of section 2.1."""
    soc = np.asarray(soc, dtype=np.float64)
    return 0.008 * np.sin(np.pi * soc) - 0.006 * (soc - 0.5)


def reference_profile() -> CellProfile:
    """The true synthetic cell (Appendix A, Table A1)."""
    soc = np.linspace(0.0, 1.0, 101)
    return CellProfile(
        name="synthetic-reference",
        description="Synthetic reference cell, Appendix A of the DO-EKFRes paper.",
        capacity_ah=2.0,
        r0_ohm=0.018,
        r1_ohm=0.012,
        c1_farad=2500.0,
        temp_coeff_v_per_c=3.5e-4,
        t_ref_c=25.0,
        ocv_soc=tuple(np.round(soc, 6)),
        ocv_v=tuple(np.round(reference_ocv(soc), 6)),
        k_r0_age=1.10,
        k_r1_age=0.80,
        k_c1_age=0.40,
        k_q_age=1.15,
        k_r0_low_t=0.030,
        k_r0_high_t=0.008,
        k_r1_low_t=0.025,
        k_r1_high_t=0.006,
        k_q_low_t=0.004,
    )


def estimator_profile() -> CellProfile:
    """The deliberately wrong cell the EKF is given (section 2.1)."""
    ref = reference_profile()
    soc = np.asarray(ref.ocv_soc)
    changes = {key: float(f"{getattr(ref, key) * factor:.10g}") for key, factor in MISMATCH.items()}
    return ref.replace(
        name="synthetic-estimator",
        description="Synthetic estimator cell: reference with the paper's model mismatch.",
        ocv_v=tuple(np.round(np.asarray(ref.ocv_v) + ocv_bias(soc), 6)),
        **changes,
    )


@dataclass(frozen=True)
class SyntheticSplit:
    """The three subsets of Algorithm 1, as lists of records."""

    train: list[Record]
    internal_val: list[Record]
    final_val: list[Record]

    @property
    def development(self) -> list[Record]:
        return self.train + self.internal_val


def _current_profile(rng: np.random.Generator, capacity_ah: float) -> np.ndarray:
    """Drive-like current in amperes, positive on discharge (see module docstring)."""
    levels, durations = [], []
    total = 10
    levels.append(0.0)
    durations.append(10)
    while total < N_SAMPLES:
        kind = rng.choice(4, p=[0.40, 0.25, 0.20, 0.15])
        c_rate = (rng.uniform(0.3, 1.5), rng.uniform(1.5, 2.5), -rng.uniform(0.2, 1.0), 0.0)[kind]
        length = int(rng.integers(5, 61))
        levels.append(c_rate * capacity_ah)
        durations.append(length)
        total += length
    current = np.repeat(levels, durations)[:N_SAMPLES]
    t = np.arange(N_SAMPLES) * DT_S
    ripple = 0.05 * capacity_ah * np.sin(2 * np.pi * t / rng.uniform(20.0, 90.0))
    return current + np.where(current != 0.0, ripple, 0.0)


def simulate(
    profile: CellProfile,
    current_a: np.ndarray,
    soc0: np.ndarray,
    soh: np.ndarray,
    ambient_c: np.ndarray,
    hyst0: np.ndarray | float = 0.0,
    dt_s: float = DT_S,
) -> dict[str, np.ndarray]:
    """Step the true cell for many scenarios at once; every input has a leading scenario axis.

    ``current_a`` is ``(n, n_samples)``; the outputs (SOC, RC voltage, hysteresis state,
    terminal voltage, temperature) have that shape too. Same conventions as the estimator:
    sample ``k`` integrates ``I_k`` over ``[t_{k-1}, t_k]`` and the voltage is read at ``t_k``.
    ``hyst0`` is where a profile with hysteresis starts between its branches (-1 to 1).
    """
    current_a = np.atleast_2d(current_a)
    keys = ("soc", "vrc_v", "hyst", "voltage_v", "temperature_c")
    out = {key: np.empty_like(current_a) for key in keys}
    soc = np.asarray(soc0, dtype=np.float64).copy()
    vrc = np.zeros_like(soc)
    hyst = np.broadcast_to(np.asarray(hyst0, dtype=np.float64), soc.shape).copy()
    temp = np.asarray(ambient_c, dtype=np.float64).copy()
    for k in range(current_a.shape[1]):
        dt = 0.0 if k == 0 else dt_s
        soc, vrc, temp, voltage, hyst = step_cell(
            profile, soc, vrc, temp, current_a[:, k], dt, soh, ambient_c, hyst
        )
        for key, value in zip(keys, (soc, vrc, hyst, voltage, temp), strict=True):
            out[key][:, k] = value
    return out


def step_cell(
    profile: CellProfile,
    soc: np.ndarray,
    vrc_v: np.ndarray,
    temperature_c: np.ndarray,
    current_a: np.ndarray,
    dt_s: np.ndarray | float,
    soh: np.ndarray,
    ambient_c: np.ndarray,
    hyst: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One sample of the true cell: ``(soc, vrc_v, temperature_c, voltage_v, hyst)`` after ``dt_s``.

    The step :func:`simulate` repeats, public so the cell simulator node steps the same
    model live, one sample at a time.
    """
    p = profile.effective(temperature_c, soh)
    a = ecm.rc_factor(dt_s, p)
    moved = ecm.charge_fraction(current_a, dt_s, p.q_eff_ah)
    soc = soc - moved
    vrc = ecm.vrc_after(vrc_v, current_a, a, p.r1_ohm)
    if profile.has_hysteresis:
        hyst = ecm.hysteresis_after(hyst, current_a, ecm.hysteresis_factor(moved, profile.hysteresis_rate))
    heat_w = current_a * current_a * (p.r0_ohm + p.r1_ohm)
    temp = temperature_c + dt_s * (
        heat_w / _THERMAL_MASS_J_PER_K - (temperature_c - ambient_c) / _THERMAL_TAU_S
    )
    voltage = profile.terminal_voltage(soc, vrc, current_a, temp, p.r0_ohm, p.hysteresis_v * hyst)
    return soc, vrc, temp, voltage, hyst


def drive_cycle_current(rng: np.random.Generator, capacity_ah: float) -> np.ndarray:
    """One benchmark drive cycle: 900 one-second samples of current, positive on discharge."""
    return _current_profile(rng, capacity_ah)


def _draw(index: int, seed: int, cell: CellProfile) -> dict:
    """Random conditions, current profile and sensor errors of one scenario."""
    rng = np.random.default_rng([seed, index])
    draw = {
        "soc0": rng.uniform(0.35, 0.95),
        "soh": rng.uniform(0.80, 1.00),
        "ambient_c": rng.uniform(0.0, 40.0),
    }
    current = _current_profile(rng, cell.capacity_ah)
    q_eff = float(cell.effective(np.asarray(draw["ambient_c"]), np.asarray(draw["soh"])).q_eff_ah)
    for _ in range(20):
        soc_path = draw["soc0"] - np.cumsum(current) * DT_S / (S_PER_H * q_eff)
        if soc_path.min() >= 0.05:
            break
        current = np.where(current > 0.0, current * 0.8, current)
    draw["current_a"] = current
    draw["errors"] = {
        key: rng.uniform(-_BIAS_HALF_RANGE[key], _BIAS_HALF_RANGE[key]) + rng.normal(0.0, sigma, N_SAMPLES)
        for key, sigma in _NOISE_SIGMA.items()
    }
    return draw


def make_scenarios(indices: list[int] | range, seed: int = DEFAULT_SEED) -> list[Record]:
    """Scenarios by index; the same (index, seed) always gives the same data."""
    cell = reference_profile()
    draws = [_draw(i, seed, cell) for i in indices]
    stack = lambda key: np.array([d[key] for d in draws])  # noqa: E731
    truth = simulate(cell, stack("current_a"), stack("soc0"), stack("soh"), stack("ambient_c"))
    records = []
    for row, (index, draw) in enumerate(zip(indices, draws, strict=True)):
        measured = {
            "current_a": draw["current_a"],
            "voltage_v": truth["voltage_v"][row],
            "temperature_c": truth["temperature_c"][row],
        }
        measured = {key: value + draw["errors"][key] for key, value in measured.items()}
        records.append(
            Record(
                name=f"scenario_{index:03d}",
                time_s=np.arange(N_SAMPLES) * DT_S,
                soh=float(draw["soh"]),
                soc_true=truth["soc"][row],
                meta={"index": index, "soc0": draw["soc0"], "ambient_c": draw["ambient_c"]},
                **measured,
            )
        )
    return records


def make_split(seed: int = DEFAULT_SEED, n_scenarios: int = N_SCENARIOS) -> SyntheticSplit:
    """All scenarios, shuffled with a fixed seed into train / internal validation / final validation."""
    records = make_scenarios(range(n_scenarios), seed)
    order = np.random.default_rng(seed).permutation(n_scenarios)
    n_train = round(n_scenarios * SPLIT[0] / N_SCENARIOS)
    n_dev = round(n_scenarios * (SPLIT[0] + SPLIT[1]) / N_SCENARIOS)
    return SyntheticSplit(
        train=[records[i] for i in order[:n_train]],
        internal_val=[records[i] for i in order[n_train:n_dev]],
        final_val=[records[i] for i in order[n_dev:]],
    )
