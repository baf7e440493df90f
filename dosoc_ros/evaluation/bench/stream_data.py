"""Measurement streams the ROS bench publishes: the synthetic true cell, simulated for a pack.

Cells in series share the current. The current is the benchmark's drive cycle made
charge-neutral (its mean removed), so a long stream stays inside the OCV table without
recharging breaks. Cells differ in initial SOC, SOH and ambient temperature, and the
sensors add the benchmark's noise. Samples are 1 s apart in data time; the probe publishes
them faster than that, as the simulator node does with ``rate_factor``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dosoc_ros.data import synthetic
from dosoc_ros.files import atomic_write_bytes

#: The SOH the EKF node is given (parameter ``soh``): the middle of the simulated spread.
NOMINAL_SOH = 0.95


def charge_neutral_current(n_samples: int, capacity_ah: float, rng: np.random.Generator) -> np.ndarray:
    """Drive-cycle current (positive on discharge) of ``n_samples``, with its mean removed."""
    cycles = -(-n_samples // synthetic.N_SAMPLES)
    current = np.concatenate([synthetic.drive_cycle_current(rng, capacity_ah) for _ in range(cycles)])
    current = current[:n_samples]
    return current - current.mean()


def pack_stream(n_cells: int, n_samples: int, seed: int = synthetic.DEFAULT_SEED) -> dict[str, np.ndarray]:
    """``current_a (n,)``, ``voltage_v`` and ``temperature_c (n, n_cells)`` of a simulated pack."""
    rng = np.random.default_rng([seed, n_cells, n_samples])
    cell = synthetic.reference_profile()
    current = charge_neutral_current(n_samples, cell.capacity_ah, rng)
    truth = synthetic.simulate(
        cell,
        np.broadcast_to(current, (n_cells, n_samples)),
        soc0=rng.uniform(0.55, 0.75, n_cells),
        soh=rng.uniform(NOMINAL_SOH - 0.03, NOMINAL_SOH + 0.03, n_cells),
        ambient_c=25.0 + rng.normal(0.0, 1.0, n_cells),
    )
    return {
        "current_a": current + rng.normal(0.0, 0.010, n_samples),
        "voltage_v": (truth["voltage_v"] + rng.normal(0.0, 0.002, (n_cells, n_samples))).T.copy(),
        "temperature_c": (truth["temperature_c"] + rng.normal(0.0, 0.2, (n_cells, n_samples))).T.copy(),
    }


def save_stream(path: Path, stream: dict[str, np.ndarray]) -> Path:
    """Write a stream as ``.npz`` (plain arrays, read back with ``allow_pickle=False``), atomically."""
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **stream)
    return atomic_write_bytes(path, buffer.getvalue())


def load_stream(path: Path) -> dict[str, np.ndarray]:
    """Read a stream written by :func:`save_stream`."""
    with np.load(path, allow_pickle=False) as data:
        return {key: np.asarray(data[key]) for key in ("current_a", "voltage_v", "temperature_c")}
