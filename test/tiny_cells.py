"""Tiny measurement files of the synthetic reference cell, for command-line tests.

Each file holds ``cycles`` full discharges of the cell (:func:`dosoc_ros.data.synthetic.simulate`):
a rest, then current pulses with rests between them (a coarse HPPC) down to about 10 % SOC,
then a rest; ``time_s`` runs on between cycles, and the SOH is left to the causal rule (no
``soh`` column) unless ``soh`` is given. Seconds to make, seconds to fit.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np

from dosoc_ros.data import synthetic

PULSE_S, PAUSE_S, REST_S = 120, 30, 60


def pulse_current(current_a: float, capacity_ah: float, depth: float = 0.85) -> np.ndarray:
    """One cycle's current (A, 1 s samples): rest, pulses of ``current_a`` until ``depth`` is out, rest."""
    n_pulses = int(np.ceil(depth * capacity_ah * 3600.0 / (current_a * PULSE_S)))
    one = np.r_[np.full(PULSE_S, current_a), np.zeros(PAUSE_S)]
    return np.r_[np.zeros(REST_S), np.tile(one, n_pulses), np.zeros(REST_S)]


def cycle_columns(
    ambient_c: float, cycles: int, seed: int, current_a: float = 4.0, soh: float = 1.0
) -> dict[str, np.ndarray]:
    """Columns of ``cycles`` discharges from full at ``ambient_c``, with 2 mV / 10 mA / 0.2 degC noise."""
    cell = synthetic.reference_profile()
    rng = np.random.default_rng(seed)
    current = pulse_current(current_a, cell.capacity_ah * soh)
    n = len(current)
    truth = synthetic.simulate(
        cell, np.tile(current, (cycles, 1)), np.ones(cycles), np.full(cycles, soh), np.full(cycles, ambient_c)
    )
    gap_s = 2 * 3600.0
    return {
        "cycle": np.repeat(np.arange(1, cycles + 1), n),
        "time_s": np.concatenate([np.arange(n) + c * (n + gap_s) for c in range(cycles)]),
        "current_a": np.tile(current, cycles) + rng.normal(0.0, 0.010, n * cycles),
        "voltage_v": truth["voltage_v"].ravel() + rng.normal(0.0, 0.002, n * cycles),
        "temperature_c": truth["temperature_c"].ravel() + rng.normal(0.0, 0.2, n * cycles),
        "soc_true": truth["soc"].ravel(),
    }


def write_cycles(path: Path, ambient_c: float, cycles: int = 1, seed: int = 0, **kwargs) -> Path:
    """A CSV (gzip-compressed if ``path`` ends in .gz) of :func:`cycle_columns`."""
    columns = cycle_columns(ambient_c, cycles, seed, **kwargs)
    lines = [",".join(columns)]
    lines += [",".join(f"{v:.9g}" for v in row) for row in zip(*columns.values(), strict=True)]
    data = ("\n".join(lines) + "\n").encode()
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)
    return path
