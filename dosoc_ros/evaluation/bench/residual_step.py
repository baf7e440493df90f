"""Residual inference cost: milliseconds per time step, one batched call for all cells.

The paper's BiLSTM: one forward pass over every cell's 100-sample window. A streaming
network (``train residual --arch gru``): one step of every cell, its state carried. Each
model is the shipped TorchScript file when there is one, else a freshly initialised network of
the same architecture, saved and loaded back as TorchScript so the timed code is the file path
the nodes take. Inputs are real DO-EKF features of the synthetic scenarios.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.pipeline import Pipeline, ResidualCorrector
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.paths import display_path

#: Cell counts measured: one cell, a pack, a fleet-sized batch.
CELL_COUNTS = (1, 64, 1024)


def residual_model(
    shipped: Path, workdir: Path, features: np.ndarray, arch: str = "bilstm"
) -> tuple[ResidualCorrector, str]:
    """The shipped model at ``shipped`` if it exists, else a fresh one of ``arch`` under ``workdir``."""
    from dosoc_ros.estimation.residual import load_residual, save_residual
    from dosoc_ros.training.residual_settings import ResidualSettings
    from dosoc_ros.training.train_residual import new_network, torch_settings

    if shipped.is_file():
        return load_residual(shipped), display_path(shipped)
    settings = ResidualSettings.for_arch(arch)
    with torch_settings(settings.threads, settings.seed):
        net = new_network(features, settings)
    path = save_residual(
        workdir / f"residual_untrained_{arch}.pt", net, {"note": "untrained, for dosoc bench"}
    )
    return load_residual(path), f"untrained {arch} network ({display_path(shipped)} absent)"


def feature_windows(pipeline: Pipeline, records: list[Record], window: int, n_windows: int) -> np.ndarray:
    """``n_windows`` causal feature windows ``(n, window, 14)`` of the DO-EKF on ``records``."""
    features = Pipeline(pipeline.profile, pipeline.config).run(SequenceBatch.from_records(records)).features
    ends = np.arange(window - 1, features.shape[1])
    seq = np.arange(n_windows) % features.shape[0]
    end = ends[(np.arange(n_windows) * 7) % len(ends)]
    return np.stack([features[s, e - window + 1 : e + 1] for s, e in zip(seq, end, strict=True)])


def ms_per_step(model: ResidualCorrector, windows: np.ndarray) -> float:
    """One timed ``correct`` call on all ``windows`` (one time step of that many cells), ms."""
    return 1e3 * timed(lambda: model.correct(windows))[1]


def measure(
    model: ResidualCorrector, windows: np.ndarray, repeats: int, cell_counts=CELL_COUNTS
) -> dict[str, list[float]]:
    """Per cell count, ``repeats`` ms-per-step figures at the model's thread count."""
    out = {}
    for n_cells in cell_counts:
        batch = np.ascontiguousarray(windows[:n_cells])
        ms_per_step(model, batch)
        out[str(n_cells)] = [ms_per_step(model, batch) for _ in range(repeats)]
    return out


def measure_streaming(
    model, rows: np.ndarray, repeats: int, cell_counts=CELL_COUNTS
) -> dict[str, list[float]]:
    """Per cell count, ``repeats`` ms-per-step figures of a streaming model on feature rows ``(n, 14)``:
    successive steps of that many cells, each from the state the previous one left (one warm-up)."""
    out = {}
    for n_cells in cell_counts:
        features = np.ascontiguousarray(rows[:n_cells])
        _, state = model.step(features, model.initial_state(n_cells))
        times = []
        for _ in range(repeats):
            (_, state), seconds = timed(lambda: model.step(features, state))  # noqa: B023 (called at once)
            times.append(1e3 * seconds)
        out[str(n_cells)] = times
    return out


def all_cores_threads() -> int:
    """The thread count of the all-cores figure: every core the machine reports."""
    return os.cpu_count() or 1
