"""Synthetic flat-OCV family with hysteresis: an LFP-like cell, what a hysteresis model is for.

An LFP/graphite cell's OCV is nearly flat over most of its range (here about 0.7 mV per % SOC
between 30 and 90 %), and the OCV after charge sits above the OCV after discharge. The
reference cell carries one-state hysteresis (:mod:`dosoc_ros.cell.ecm`) with a half-gap of
12 mV, which on the plateau is worth 15 % SOC: a filter that ignores it reads a charged cell
as fuller than it is and a discharged one as emptier.

The family has what a lab would measure and what a BMS would meet:

- :func:`ocv_test`: a C/20 discharge from full to empty and a C/20 charge back, with an hour
  of rest at each end, at 25 degC, sampled every 10 s (the two branches apart);
- :func:`drive_records`: drive-cycle records at 10 to 35 degC ambient, SOH 0.85 to 1, that
  start anywhere between the branches and between 70 and 98 % SOC, discharge by drive
  cycles, rest, take a partial C/2 charge, rest, and discharge again to about 15 % SOC.

Sensors: white noise 2 mV / 10 mA / 0.2 degC and per-record biases up to 2 mV / 10 mA.
Everything is deterministic from ``(seed, index)``; the fit and held-out sets of
``scripts/flat_ocv.py`` use different seeds.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import Record
from dosoc_ros.units import S_PER_H

DEFAULT_SEED = 1707
#: The held-out records' seed: no fit (profile, Q/R) ever sees them.
TEST_SEED = 9001
N_FIT = 9
N_VAL = 6
N_TEST = 12
#: A mid-run start begins at this fraction of a record's rows, with no SOC hint.
MID_FRACTION = 0.2
CAPACITY_AH = 2.5
OCV_TEST_DT_S = 10.0
OCV_TEST_C_RATE = 0.05
CHARGE_C_RATE = 0.5
END_SOC = 0.15

#: Anchor points of the LFP-like OCV (SOC, volts): steep ends, a plateau in between.
_OCV_ANCHORS = (
    (0.0, 0.02, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 0.95, 0.98, 1.00),
    (2.60, 2.95, 3.12, 3.20, 3.245, 3.270, 3.285, 3.295, 3.300, 3.315, 3.330, 3.340, 3.355, 3.40, 3.55),
)
_NOISE_SIGMA = {"voltage_v": 0.002, "current_a": 0.010, "temperature_c": 0.2}
_BIAS_HALF_RANGE = {"voltage_v": 0.002, "current_a": 0.010, "temperature_c": 0.3}


def reference_profile() -> CellProfile:
    """The true LFP-like cell: the middle OCV branch, 12 mV half-gap, rate 50 per unit SOC."""
    soc = np.linspace(0.0, 1.0, 101)
    return CellProfile(
        name="flat-ocv-reference",
        description="Synthetic LFP-like reference cell with one-state hysteresis (flat-OCV family).",
        capacity_ah=CAPACITY_AH,
        r0_ohm=0.010,
        r1_ohm=0.006,
        c1_farad=5000.0,
        temp_coeff_v_per_c=1.0e-4,
        t_ref_c=25.0,
        ocv_soc=tuple(np.round(soc, 6)),
        ocv_v=tuple(np.round(PchipInterpolator(*_OCV_ANCHORS)(soc), 6)),
        k_r0_low_t=0.02,
        k_r0_high_t=0.006,
        k_r1_low_t=0.02,
        k_r1_high_t=0.005,
        k_q_low_t=0.002,
        hysteresis_v=0.012,
        hysteresis_rate=50.0,
    )


def _measured(rng: np.random.Generator, truth: dict, current_a: np.ndarray, row: int = 0) -> dict:
    """The signals a BMS reads: truth plus per-record bias and white noise."""
    n = current_a.size
    signals = {
        "current_a": current_a,
        "voltage_v": truth["voltage_v"][row],
        "temperature_c": truth["temperature_c"][row],
    }
    return {
        key: value
        + rng.uniform(-_BIAS_HALF_RANGE[key], _BIAS_HALF_RANGE[key])
        + rng.normal(0.0, _NOISE_SIGMA[key], n)
        for key, value in signals.items()
    }


def ocv_test(seed: int = DEFAULT_SEED, temperature_c: float = 25.0, dt_s: float = OCV_TEST_DT_S) -> Record:
    """A C/20 discharge from full to empty and a C/20 charge back, with rests, every ``dt_s``."""
    cell = reference_profile()
    rng = np.random.default_rng([seed, 10_000])
    rest = np.zeros(int(3600 / dt_s))
    amps = OCV_TEST_C_RATE * cell.capacity_ah
    q_eff = float(cell.effective(np.asarray(temperature_c), np.asarray(1.0)).q_eff_ah)
    n_leg = int(q_eff * S_PER_H / (amps * dt_s) * 0.999)
    current = np.concatenate([rest, np.full(n_leg, amps), rest, np.full(n_leg, -amps), rest])
    truth = synthetic.simulate(
        cell, current[None], np.ones(1), np.ones(1), np.full(1, temperature_c), hyst0=1.0, dt_s=dt_s
    )
    return Record(
        name=f"ocv_test_{temperature_c:g}C",
        time_s=np.arange(current.size) * dt_s,
        soh=1.0,
        soc_true=truth["soc"][0],
        soc0=1.0,
        meta={"kind": "ocv_test", "ambient_c": temperature_c},
        **_measured(rng, truth, current),
    )


def _drive(rng: np.random.Generator, soc_drop: float, q_ah: float) -> np.ndarray:
    """Drive-cycle current (positive on discharge) until ``soc_drop`` of ``q_ah`` has gone."""
    current = synthetic.drive_cycle_current(rng, CAPACITY_AH)
    while np.sum(current) / S_PER_H < soc_drop * q_ah:
        current = np.concatenate([current, synthetic.drive_cycle_current(rng, CAPACITY_AH)])
    drawn = np.cumsum(current) / S_PER_H
    return current[: int(np.searchsorted(drawn, soc_drop * q_ah)) + 1]


def _plan(rng: np.random.Generator, soc0: float, q_ah: float) -> np.ndarray:
    """Rest, drive down, rest, partial C/2 charge, rest, drive down to about :data:`END_SOC`."""
    first = rng.uniform(0.25, 0.4) * (soc0 - END_SOC)
    up = rng.uniform(0.10, 0.25)
    last = soc0 - first + up - END_SOC
    charge_s = int(up * q_ah * S_PER_H / (CHARGE_C_RATE * CAPACITY_AH))
    return np.concatenate(
        [
            np.zeros(300),
            _drive(rng, first, q_ah),
            np.zeros(600),
            np.full(charge_s, -CHARGE_C_RATE * CAPACITY_AH),
            np.zeros(300),
            _drive(rng, last, q_ah),
            np.zeros(600),
        ]
    )


def drive_records(indices: list[int] | range, seed: int = DEFAULT_SEED) -> list[Record]:
    """Drive-cycle records by index, at 1 s; the same (index, seed) always gives the same data."""
    cell = reference_profile()
    records = []
    for index in indices:
        rng = np.random.default_rng([seed, index])
        soc0, soh = rng.uniform(0.70, 0.98), rng.uniform(0.85, 1.0)
        ambient_c, hyst0 = rng.uniform(10.0, 35.0), rng.uniform(-1.0, 1.0)
        q_ah = float(cell.effective(np.asarray(ambient_c), np.asarray(soh)).q_eff_ah)
        current = _plan(rng, soc0, q_ah)
        truth = synthetic.simulate(
            cell, current[None], np.array([soc0]), np.array([soh]), np.array([ambient_c]), hyst0=hyst0
        )
        records.append(
            Record(
                name=f"flat_ocv_{seed}_{index:03d}",
                time_s=np.arange(current.size) * synthetic.DT_S,
                soh=float(soh),
                soc_true=truth["soc"][0],
                meta={"kind": "drive", "soc0": soc0, "ambient_c": ambient_c, "hyst0": hyst0},
                **_measured(rng, truth, current),
            )
        )
    return records


def fit_set() -> list[Record]:
    """The drive records the fits train on (:data:`N_FIT` of :data:`DEFAULT_SEED`; with :func:`ocv_test`)."""
    return drive_records(range(N_FIT))


def val_set() -> list[Record]:
    """The drive records the fits select on (the next :data:`N_VAL` of :data:`DEFAULT_SEED`)."""
    return drive_records(range(N_FIT, N_FIT + N_VAL))


def test_set(start: str = "mid") -> list[Record]:
    """The held-out drive records; ``start="mid"`` cuts each at :data:`MID_FRACTION` with no SOC hint."""
    records = drive_records(range(N_TEST), seed=TEST_SEED)
    if start == "full":
        return records
    return [mid_start(r) for r in records]


def mid_start(record: Record) -> Record:
    """``record`` from :data:`MID_FRACTION` of its rows on, its SOC unknown to the estimator."""
    return record.from_sample(int(MID_FRACTION * record.time_s.size), f"{record.name}_mid")
