"""The project's speed targets and the paper's figures, checked against a bench result.

Each target names a figure by its path in the result's ``figures`` and a limit; the status
is ``pass``, ``miss`` or ``missing`` (the figure was not produced), with the ratio to the
limit so a miss says by how much.

The ROS latency targets are ratios to the floor measured in the same run (two relay
processes that only copy the messages, :mod:`~dosoc_ros.evaluation.bench.relay`): a fixed
limit in milliseconds would say more about the machine and its load than about the nodes.
The 96-cell pack's target is written against the streaming GRU, the pack deployment; the
paper's BiLSTM pack (a 100-sample window recomputed every step) is reported beside it, with
no target. The one-process estimator's one-cell target is its p99 below the two-hop floor
itself (ratio at most 1): one DDS hop fewer must pay for the estimator's work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Target:
    """``figure`` (a path of keys, ending at the value) at most (or at least) ``limit``."""

    name: str
    figure: tuple[str, ...]
    limit: float
    unit: str
    at_least: bool = False

    def check(self, figures: dict) -> dict:
        value = lookup(figures, self.figure)
        row = {"target": self.name, "figure": "/".join(self.figure), "limit": self.limit, "unit": self.unit}
        row["op"] = ">=" if self.at_least else "<="
        if value is None or not math.isfinite(value):
            return {**row, "value": None, "status": "missing", "ratio": None}
        ok = value >= self.limit if self.at_least else value <= self.limit
        ratio = self.limit / value if self.at_least else value / self.limit
        return {**row, "value": value, "status": "pass" if ok else "miss", "ratio": ratio}


@dataclass(frozen=True)
class PaperFigure:
    """A figure the paper reports, beside the one measured here."""

    name: str
    figure: tuple[str, ...]
    paper: float
    unit: str

    def compare(self, figures: dict) -> dict:
        value = lookup(figures, self.figure)
        ok = value is not None and math.isfinite(value) and value > 0
        return {
            "name": self.name,
            "figure": "/".join(self.figure),
            "paper": self.paper,
            "value": value if ok else None,
            "unit": self.unit,
            "speedup": self.paper / value if ok else None,
        }


TARGETS = (
    Target("EKF, 1 cell", ("ekf_step_us_per_cell_sample", "1", "median"), 10.0, "us/sample"),
    Target("EKF, 1024 cells", ("ekf_step_us_per_cell_sample", "1024", "median"), 0.5, "us/cell-sample"),
    Target("residual (BiLSTM), 1 cell", ("residual_ms_per_step", "1", "median"), 2.0, "ms/step"),
    Target(
        "offline DO-EKFRes, paper's BiLSTM", ("offline_pipeline_us_per_sample", "median"), 93.5, "us/sample"
    ),
    Target(
        "offline DO-EKFRes, paper's BiLSTM, LSTM in bfloat16",
        ("offline_pipeline_bf16_us_per_sample", "median"),
        93.5,
        "us/sample",
    ),
    Target(
        "streaming residual, 1024 cells",
        ("streaming_residual_ms_per_step", "1024", "median"),
        20.0,
        "ms/step",
    ),
    Target(
        "offline DO-EKFRes, streaming residual",
        ("offline_pipeline_streaming_us_per_sample", "median"),
        30.0,
        "us/sample",
    ),
    Target(
        "synthetic RMSE, streaming minus BiLSTM",
        ("synthetic_rmse_pct", "streaming_minus_bilstm_pp"),
        0.05,
        "pp",
    ),
    Target("train qr", ("train_qr_s", "median"), 30.0, "s"),
    Target(
        "ROS p99 / floor p99, 1 cell at 10 Hz, two nodes, BiLSTM (paper)",
        ("ros", "ratio_to_floor", "cell", "p99"),
        1.3,
        "x floor",
    ),
    Target(
        "ROS p99 / floor p99, 1 cell at 10 Hz, two nodes, streaming GRU",
        ("ros", "ratio_to_floor", "cell_gru", "p99"),
        1.3,
        "x floor",
    ),
    Target(
        "ROS p99 / two-hop floor p99, 1 cell at 10 Hz, one process, BiLSTM (paper)",
        ("ros", "ratio_to_floor", "cell_one", "p99"),
        1.0,
        "x floor",
    ),
    Target(
        "ROS p99 / two-hop floor p99, 1 cell at 10 Hz, one process, streaming GRU",
        ("ros", "ratio_to_floor", "cell_one_gru", "p99"),
        1.0,
        "x floor",
    ),
    Target(
        "ROS p99 / floor p99, 96-cell pack at 10 Hz, two nodes, streaming GRU (the pack deployment)",
        ("ros", "ratio_to_floor", "pack_gru", "p99"),
        2.0,
        "x floor",
    ),
    Target(
        "ROS p99 / floor p99, 96-cell pack at 10 Hz, one process, streaming GRU",
        ("ros", "ratio_to_floor", "pack_one_gru", "p99"),
        2.0,
        "x floor",
    ),
    Target(
        "ROS sustained rate, 1 cell, no loss, one process, streaming GRU",
        ("ros", "cell_max_rate_hz", "value"),
        1000.0,
        "Hz",
        True,
    ),
    Target("peak RSS, largest node process", ("ros", "peak_rss_mb", "max"), 400.0, "MiB"),
)

PAPER = (
    PaperFigure(
        "DO-EKFRes per sample (paper: online)", ("offline_pipeline_us_per_sample", "median"), 93.5, "us"
    ),
    PaperFigure("offline Q/R optimisation", ("train_qr_s", "median"), 2461.6, "s"),
)


def lookup(figures: dict, path: tuple[str, ...]) -> float | None:
    """The number at ``path`` in ``figures``, or ``None`` if any step is absent."""
    node: object = figures
    for key in path:
        if not isinstance(node, dict) or key not in node:
            return None
        node = node[key]
    return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else None


def check_all(figures: dict) -> tuple[list[dict], list[dict]]:
    """Target rows and paper rows for a result's ``figures``."""
    return [t.check(figures) for t in TARGETS], [p.compare(figures) for p in PAPER]
