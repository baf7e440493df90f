"""EKF step cost: microseconds per cell-sample of :meth:`BatchEkf.step`, the EKF node's hot path.

Each repeat resets the filter for ``n_cells`` cells and advances it over ``n_steps`` real
samples of the synthetic scenarios (cell ``j`` follows scenario ``j mod n``), so the OCV
lookup and parameter model see realistic, varying inputs.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.data.records import Record
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.evaluation.timing import timed

#: Cell counts measured: one cell, a pack, a fleet-sized batch.
CELL_COUNTS = (1, 64, 1024)


def cell_inputs(records: list[Record], n_cells: int, n_steps: int) -> dict[str, np.ndarray]:
    """``(n_steps, n_cells)`` current, voltage, temperature, interval and SOH arrays from ``records``."""
    rows = np.arange(n_cells) % len(records)
    steps = np.arange(1, n_steps + 1) % min(len(r) for r in records)
    pick = lambda key: np.stack([getattr(records[r], key)[steps] for r in rows], axis=1)  # noqa: E731
    return {
        "current_a": pick("current_a"),
        "voltage_v": pick("voltage_v"),
        "temperature_c": pick("temperature_c"),
        "dt_s": np.ones((n_steps, n_cells)),
        "soh": np.array([records[r].soh for r in rows]),
        "soc0": np.array([records[r].soc_true[0] for r in rows]),
    }


def us_per_cell_sample(ekf: BatchEkf, inputs: dict[str, np.ndarray]) -> float:
    """One repeat: reset, then ``n_steps`` calls of ``step``; wall time per cell-sample (us)."""
    ekf.start(inputs["soc0"])
    n_steps, n_cells = inputs["current_a"].shape
    cur, volt, temp, dt, soh = (inputs[k] for k in ("current_a", "voltage_v", "temperature_c", "dt_s", "soh"))

    def steps() -> None:
        for k in range(n_steps):
            ekf.step(cur[k], volt[k], temp[k], dt[k], soh)

    return 1e6 * timed(steps)[1] / (n_steps * n_cells)


def measure(
    pipeline: Pipeline, records: list[Record], repeats: int, n_steps: int, cell_counts=CELL_COUNTS
) -> dict[str, list[float]]:
    """Per cell count, ``repeats`` figures of microseconds per cell-sample (one warm-up repeat)."""
    out = {}
    for n_cells in cell_counts:
        inputs = cell_inputs(records, n_cells, n_steps)
        ekf = pipeline.make_estimator()
        us_per_cell_sample(ekf, inputs)
        out[str(n_cells)] = [us_per_cell_sample(ekf, inputs) for _ in range(repeats)]
    return out
