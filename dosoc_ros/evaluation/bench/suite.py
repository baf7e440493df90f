"""Every bench measurement in order, with the settings of a full or a quick run.

A full run uses the target sizes (30 validation scenarios, the paper's 160-epoch ``train qr``,
60 s ROS runs); a quick run shrinks each so the whole bench takes seconds, for CI, which
checks that every figure is produced, not its value.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import sys
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.features import N_FEATURES
from dosoc_ros.estimation.pipeline import Pipeline, load_pipeline
from dosoc_ros.estimation.residual import RUN_CHUNK_WINDOWS, bfloat16_lstm
from dosoc_ros.evaluation.bench import ekf_step, offline_pipeline, residual_step, ros_pipeline, train_qr
from dosoc_ros.evaluation.bench.ros_plan import ros_details, ros_figures, ros_plan
from dosoc_ros.evaluation.timing import summary
from dosoc_ros.paths import params_dir


@dataclass(frozen=True)
class BenchSettings:
    """Sizes of one bench run."""

    quick: bool
    repeats: int
    #: Repeats of the slowest figures (1024-cell residual passes).
    big_repeats: int
    ekf_steps: int
    offline_scenarios: int
    offline_repeats: int
    qr_repeats: int
    qr_epochs: int | None
    latency_s: float
    search_s: float
    search_start_hz: float
    search_max_hz: float
    search_refine: int
    #: Length of each floor run (one right before and one right after each pipeline's latency run).
    floor_s: float = 30.0

    @classmethod
    def full(cls, repeats: int = 5) -> BenchSettings:
        return cls(
            False,
            repeats,
            repeats,
            300,
            30,
            min(repeats, 3),
            min(repeats, 3),
            None,
            60.0,
            60.0,
            125.0,
            4000.0,
            3,
        )

    @classmethod
    def quick_run(cls, repeats: int = 3) -> BenchSettings:
        return cls(True, repeats, 1, 20, 2, 1, 1, 2, 2.0, 1.0, 200.0, 800.0, 1, floor_s=1.0)


def machine(torch_threads: int) -> dict:
    """What the figures depend on: cores, threads, interpreter and library versions."""
    import torch

    return {
        "cpu_count": os.cpu_count(),
        "torch_threads": torch_threads,
        "torch_threads_all_cores": residual_step.all_cores_threads(),
        "load_average_1min": os.getloadavg()[0],
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "torch": torch.__version__,
    }


def run_bench(settings: BenchSettings, say: Callable[[str], None]) -> dict:
    """Run every measurement; ``figures`` holds the numbers, ``details`` what produced them."""
    folder = params_dir() / "synthetic"
    pipeline = load_pipeline(str(folder / "cell.yaml"), str(folder / "qr.yaml"))
    say("synthetic split (150 scenarios)")
    split = synthetic.make_split()
    figures: dict = {}
    details: dict = {"settings": asdict(settings)}
    with tempfile.TemporaryDirectory(prefix="dosoc_bench_") as tmp:
        workdir = Path(tmp)
        say("EKF step")
        raw = ekf_step.measure(pipeline, split.final_val, settings.repeats, settings.ekf_steps)
        figures["ekf_step_us_per_cell_sample"] = {n: summary(v) for n, v in raw.items()}
        details["ekf_step"] = {"steps_per_repeat": settings.ekf_steps, "call": "BatchEkf.step (numpy)"}

        say("residual inference")
        model, source = _residual(pipeline, split, workdir / "model", folder)
        figures |= _residual_figures(pipeline, split, model, settings)
        streaming, streaming_source = _residual(pipeline, split, workdir / "model", folder, "gru")
        rows = residual_step.feature_windows(pipeline, split.final_val, 1, 1024)[:, 0]
        raw = residual_step.measure_streaming(streaming, rows, settings.repeats)
        figures["streaming_residual_ms_per_step"] = {n: summary(v) for n, v in raw.items()}
        details["residual"] = {
            "model": source,
            "torch_threads": model.threads,
            "streaming_model": streaming_source,
            "streaming_arch": streaming.arch,
            "mkldnn_lstm": _mkldnn(),
        }

        say("offline DO-EKFRes pipeline")
        records = split.final_val[: settings.offline_scenarios]
        offline, what = _offline_figures(pipeline, records, model, streaming, settings.offline_repeats)
        figures |= offline
        details["offline_pipeline"] = {
            **what,
            "model": source,
            "streaming_model": streaming_source,
            "run_threads": model.workers(),
            "chunk_windows": RUN_CHUNK_WINDOWS,
        }

        say("train qr" + (f" ({settings.qr_epochs} epochs)" if settings.qr_epochs else " (paper's settings)"))
        values, what = train_qr.measure(
            CellProfile.load(folder / "cell.yaml"), split, settings.qr_repeats, settings.qr_epochs
        )
        figures["train_qr_s"] = summary(values)
        details["train_qr"] = what

        say("ROS end to end (node processes over DDS)")
        try:
            pipelines, runs = ros_plan(settings, model.window)
            model_files = {"bilstm": Path(model.path), "gru": Path(streaming.path)}
            ros = ros_pipeline.run(pipelines, runs, workdir / "ros", model_files)
            figures["ros"] = ros_figures(ros, settings.repeats)
            details["ros"] = ros_details(ros)
        except ros_pipeline.RosBenchError as exc:
            figures["ros"] = {"error": str(exc)}
        return {"machine": machine(model.threads), "figures": figures, "details": details}


#: Shipped model files of the synthetic folder, by architecture.
MODEL_FILES = {"bilstm": "residual.pt", "gru": "residual_gru.pt"}


def _residual(
    pipeline: Pipeline, split: synthetic.SyntheticSplit, workdir: Path, folder: Path, arch: str = "bilstm"
):
    """The shipped model of ``arch``, or a fresh one scaled on DO-EKF features of training scenarios."""
    workdir.mkdir(parents=True, exist_ok=True)
    batch = SequenceBatch.from_records(split.train[:8])
    features = Pipeline(pipeline.profile, pipeline.config).run(batch).features
    shipped = folder / MODEL_FILES[arch]
    return residual_step.residual_model(shipped, workdir, features.reshape(-1, N_FEATURES), arch)


def _residual_figures(
    pipeline: Pipeline, split: synthetic.SyntheticSplit, model, settings: BenchSettings
) -> dict:
    """The BiLSTM's forward pass per time step for 1, 64 and 1024 cells, and 1024 on every core."""
    windows = residual_step.feature_windows(pipeline, split.final_val, model.window, 1024)
    raw = residual_step.measure(model, windows, settings.repeats, cell_counts=(1, 64))
    raw |= residual_step.measure(model, windows, settings.big_repeats, cell_counts=(1024,))
    all_cores = _with_threads(model, residual_step.all_cores_threads())
    raw_all = residual_step.measure(all_cores, windows, settings.big_repeats, cell_counts=(1024,))
    return {
        "residual_ms_per_step": {n: summary(v) for n, v in raw.items()},
        "residual_ms_per_step_all_cores": {n: summary(v) for n, v in raw_all.items()},
    }


def _offline_figures(pipeline: Pipeline, records: list, model, streaming, repeats: int) -> tuple[dict, dict]:
    """Offline DO-EKFRes per sample with the BiLSTM (every core; one worker thread; its LSTM in
    bfloat16; int8) and the streaming network, and the synthetic RMSE of each."""
    from dosoc_ros.evaluation.residual_int8 import int8_model

    variants = {
        "bilstm": model,
        "bilstm_one_thread": dataclasses.replace(model, run_threads=1),
        "bilstm_bf16": bfloat16_lstm(model),
        "bilstm_int8": int8_model(Path(model.path)),
        "streaming": streaming,
    }
    keys = {
        "bilstm": "offline_pipeline_us_per_sample",
        "bilstm_one_thread": "offline_pipeline_one_thread_us_per_sample",
        "bilstm_bf16": "offline_pipeline_bf16_us_per_sample",
        "bilstm_int8": "offline_pipeline_int8_us_per_sample",
        "streaming": "offline_pipeline_streaming_us_per_sample",
    }
    pipelines = {name: Pipeline(pipeline.profile, pipeline.config, r) for name, r in variants.items()}
    load_before = os.getloadavg()[0]
    measured, what = offline_pipeline.measure(pipelines, records, repeats)
    what["load_average_1min"] = {"before": load_before, "after": os.getloadavg()[0]}
    figures = {keys[name]: summary(values) for name, values in measured["us_per_sample"].items()}
    rmse = measured["rmse_pct"]
    rmse["streaming_minus_bilstm_pp"] = rmse["streaming"] - rmse["bilstm"]
    rmse["bf16_minus_bilstm_pp"] = rmse["bilstm_bf16"] - rmse["bilstm"]
    rmse["int8_minus_bilstm_pp"] = rmse["bilstm_int8"] - rmse["bilstm"]
    figures["synthetic_rmse_pct"] = rmse
    return figures, what


def _mkldnn() -> bool:
    """Whether torch's LSTM runs on oneDNN here (the fastest CPU backend measured for the BiLSTM)."""
    import torch

    return bool(torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled)


def _with_threads(model, threads: int):
    """The same scripted model, correcting with ``threads`` torch threads."""
    from dosoc_ros.estimation.residual import ResidualModel

    return ResidualModel(model.module, model.metadata, model.path, threads)
