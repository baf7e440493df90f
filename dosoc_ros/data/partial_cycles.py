"""Synthetic partial cycling of a faded cell: what the online capacity estimate is for.

Each record is cycled between rests as a BMS sees it: a rest, then swings of 20 to 45 % SOC
down with drive-cycle current and back up with a constant C/2 charge, each followed by a
15-minute rest, never a full discharge. The record does not say the cell's SOH (its ``soh``
is 1). The causal SOH rule has nothing to work with here (no record is a full discharge) and
Coulomb counting against the nominal capacity drifts by the fade times the charge moved.

Two shapes of the family:

- :func:`make_records`: independent faded cells (true SOH 0.75-0.95), one record each.
- :func:`make_run`: one cell over a run of records whose capacity fades by :data:`RUN_FADE`
  (20 % of the nominal) from the first record to the last, each record starting where the
  previous one ended (a log split into files), at its own ambient temperature. The online
  estimate is carried from record to record, as a BMS keeps it in its state file; this is the
  run the issue's target ("capacity within 2 % after ten records") is measured on.

The true cell is the synthetic reference, the estimator gets the deliberately wrong profile of
:mod:`dosoc_ros.data.synthetic` (OCV bias up to 8 mV, R and C off): the anchors the OCV gives
are biased by as much as 2 % SOC, as those of a real cell with a fitted OCV curve are.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import Record
from dosoc_ros.units import S_PER_H

DEFAULT_SEED = 2026
#: Seed of the held-out runs (never used to choose a setting).
HELD_OUT_SEED = 7331
REST_S = 900
SOC_LOW, SOC_HIGH = 0.15, 0.95
CHARGE_C_RATE = 0.5
VOLTAGE_NOISE_V = 0.002
CURRENT_NOISE_A = 0.01
#: Capacity lost over a run, as a fraction of the nominal capacity.
RUN_FADE = 0.20
#: Records in a run by default.
RUN_RECORDS = 20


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


def _record(
    cell: CellProfile, rng: np.random.Generator, name: str, soh: float, ambient_c: float, soc0: float
) -> Record:
    """One record of partial swings of the true ``cell`` at ``soh``, starting rested at ``soc0``."""
    q_true = float(cell.effective(np.asarray(ambient_c), np.asarray(soh)).q_eff_ah)
    current = _plan(rng, cell.capacity_ah, q_true, soc0)
    n = current.size
    truth = synthetic.simulate(cell, current[None], np.array([soc0]), np.array([soh]), np.array([ambient_c]))
    return Record(
        name=name,
        time_s=np.arange(n) * synthetic.DT_S,
        current_a=current + rng.normal(0.0, CURRENT_NOISE_A, n),
        voltage_v=truth["voltage_v"][0] + rng.normal(0.0, VOLTAGE_NOISE_V, n),
        temperature_c=truth["temperature_c"][0],
        soh=1.0,
        soc_true=truth["soc"][0],
        meta={
            "true_soh": float(soh),
            "true_capacity_ratio": float(1.0 - cell.k_q_age * (1.0 - soh)),
            "ambient_c": float(ambient_c),
            "soc0": float(soc0),
        },
    )


def make_records(n_records: int = 8, seed: int = DEFAULT_SEED) -> list[Record]:
    """``n_records`` independent faded cells, one record each; the same (n, seed) gives the same data."""
    cell = synthetic.reference_profile()
    records = []
    for i in range(n_records):
        rng = np.random.default_rng([seed, i])
        soh, ambient_c, soc0 = rng.uniform(0.75, 0.95), rng.uniform(10.0, 35.0), rng.uniform(0.7, 0.9)
        records.append(_record(cell, rng, f"partial_{i:02d}", soh, ambient_c, soc0))
    return records


def run_capacity_ratios(n_records: int, start: float, fade: float = RUN_FADE) -> np.ndarray:
    """The true capacity (fraction of nominal) of each record of a run: from ``start`` down by ``fade``."""
    return start - fade * np.linspace(0.0, 1.0, n_records)


def make_run(n_records: int = RUN_RECORDS, seed: int = DEFAULT_SEED, run: int = 0) -> list[Record]:
    """One cell over ``n_records`` records while its capacity fades by :data:`RUN_FADE`.

    The cell starts at 97-100 % of the nominal capacity; each record holds its capacity
    constant (the fade within one record is a twentieth of the run's) and starts at the SOC the
    previous one ended at, rested, at a new ambient temperature (10-35 degC).
    """
    cell = synthetic.reference_profile()
    rng = np.random.default_rng([seed, run])
    ratios = run_capacity_ratios(n_records, rng.uniform(0.97, 1.0))
    soc = rng.uniform(0.7, 0.9)
    records = []
    for j, ratio in enumerate(ratios):
        record_rng = np.random.default_rng([seed, run, j])
        soh = 1.0 - (1.0 - ratio) / cell.k_q_age
        record = _record(
            cell, record_rng, f"run{run:02d}_rec{j:02d}", float(soh), record_rng.uniform(10.0, 35.0), soc
        )
        records.append(record)
        soc = float(record.soc_true[-1])
    return records


def make_runs(n_runs: int, n_records: int = RUN_RECORDS, seed: int = DEFAULT_SEED) -> list[list[Record]]:
    """``n_runs`` cells, each a :func:`make_run` of ``n_records``."""
    return [make_run(n_records, seed, run) for run in range(n_runs)]
