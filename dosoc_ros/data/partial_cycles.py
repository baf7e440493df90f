"""Synthetic partial cycling of a faded cell: what the online capacity estimate is for.

Each record is one faded synthetic reference cell (true SOH 0.75-0.95, which the record does
not say: its ``soh`` is 1) cycled between rests as a BMS sees it: a rest, then swings of 20 to
45 % SOC down with drive-cycle current and back up with a constant C/2 charge, each followed
by a 15-minute rest, never a full discharge. The causal SOH rule has nothing to work with here
(no record is a full discharge) and Coulomb counting against the nominal capacity drifts by
the fade times the charge moved.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data import synthetic
from dosoc_ros.data.records import Record
from dosoc_ros.units import S_PER_H

DEFAULT_SEED = 2026
REST_S = 900
SOC_LOW, SOC_HIGH = 0.15, 0.95
CHARGE_C_RATE = 0.5
VOLTAGE_NOISE_V = 0.002
CURRENT_NOISE_A = 0.01


def _discharge(rng: np.random.Generator, capacity_ah: float, charge_ah: float) -> np.ndarray:
    """Drive-cycle current (positive on discharge) until ``charge_ah`` has been drawn."""
    current = synthetic.drive_cycle_current(rng, capacity_ah)
    while np.sum(current) * synthetic.DT_S / S_PER_H < charge_ah:
        current = np.concatenate([current, synthetic.drive_cycle_current(rng, capacity_ah)])
    drawn = np.cumsum(current) * synthetic.DT_S / S_PER_H
    return current[: int(np.searchsorted(drawn, charge_ah)) + 1]


def _plan(rng: np.random.Generator, capacity_ah: float, q_true_ah: float, soc0: float) -> np.ndarray:
    """The record's current: rests and partial swings that keep the true SOC within bounds."""
    rest = np.zeros(REST_S)
    parts, soc = [rest], soc0
    for _ in range(int(rng.integers(3, 6))):
        down = min(rng.uniform(0.20, 0.45), soc - SOC_LOW)
        parts += [_discharge(rng, capacity_ah, down * q_true_ah), rest]
        soc -= down
        up = min(rng.uniform(0.20, 0.45), SOC_HIGH - soc)
        charge_s = int(up * q_true_ah * S_PER_H / (CHARGE_C_RATE * capacity_ah))
        parts += [np.full(charge_s, -CHARGE_C_RATE * capacity_ah), rest]
        soc += up
    return np.concatenate(parts)


def make_records(n_records: int = 8, seed: int = DEFAULT_SEED) -> list[Record]:
    """``n_records`` partial-cycling records; the same (n, seed) always gives the same data."""
    cell = synthetic.reference_profile()
    records = []
    for i in range(n_records):
        rng = np.random.default_rng([seed, i])
        soh, ambient_c, soc0 = rng.uniform(0.75, 0.95), rng.uniform(10.0, 35.0), rng.uniform(0.7, 0.9)
        q_true = float(cell.effective(np.asarray(ambient_c), np.asarray(soh)).q_eff_ah)
        current = _plan(rng, cell.capacity_ah, q_true, soc0)
        n = current.size
        truth = synthetic.simulate(
            cell, current[None], np.array([soc0]), np.array([soh]), np.array([ambient_c])
        )
        records.append(
            Record(
                name=f"partial_{i:02d}",
                time_s=np.arange(n) * synthetic.DT_S,
                current_a=current + rng.normal(0.0, CURRENT_NOISE_A, n),
                voltage_v=truth["voltage_v"][0] + rng.normal(0.0, VOLTAGE_NOISE_V, n),
                temperature_c=truth["temperature_c"][0],
                soh=1.0,
                soc_true=truth["soc"][0],
                meta={"true_soh": float(soh), "ambient_c": float(ambient_c), "soc0": float(soc0)},
            )
        )
    return records
