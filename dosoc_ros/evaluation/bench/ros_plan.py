"""What the bench's ROS section runs, and its figures: every pipeline kind and network beside its floor.

Pipelines, each in a namespace of its own on one private domain: the two node processes
(``ekf_node`` + ``residual_node``) and the one-process estimator (``estimator_node``), each
with the paper's BiLSTM and with the streaming GRU, for one cell and for the 96-cell pack
(:data:`ROS_PIPELINES`). The floor of each size is two relay processes that only copy the
messages. The floor runs go between the pipelines of its size (floor, pipeline, floor,
pipeline, ..., floor), so every pipeline is timed between two floor runs, and its ratio
divides by those two pooled. Then the highest loss-free single-cell rate of the one-process
estimator with the streaming GRU (the issue's deployment for that target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.evaluation.bench import ros_pipeline

#: Cells of the pack whose latency is measured.
PACK_CELLS = 96
#: Network names (``PipelineSpec.model``) and how the report names them.
NETWORKS = {"bilstm": "BiLSTM (paper)", "gru": "streaming GRU"}
#: How the report names each pipeline kind.
KINDS = {ros_pipeline.NODE_PIPELINE: "two nodes", ros_pipeline.ONE_PIPELINE: "one process"}


@dataclass(frozen=True)
class RosPipeline:
    """One timed pipeline of the ROS section: name (result key), kind, cells, network."""

    name: str
    kind: str
    n_cells: int
    model: str

    @property
    def size(self) -> str:
        """``cell`` or ``pack``: which floor it is timed against."""
        return "cell" if self.n_cells == 1 else "pack"

    @property
    def label(self) -> str:
        cells = "1 cell" if self.n_cells == 1 else f"{self.n_cells}-cell pack"
        return f"{cells}, {KINDS[self.kind]}, {NETWORKS[self.model]}"


#: Every timed pipeline, in run order within its size.
ROS_PIPELINES = (
    RosPipeline("cell", ros_pipeline.NODE_PIPELINE, 1, "bilstm"),
    RosPipeline("cell_gru", ros_pipeline.NODE_PIPELINE, 1, "gru"),
    RosPipeline("cell_one", ros_pipeline.ONE_PIPELINE, 1, "bilstm"),
    RosPipeline("cell_one_gru", ros_pipeline.ONE_PIPELINE, 1, "gru"),
    RosPipeline("pack", ros_pipeline.NODE_PIPELINE, PACK_CELLS, "bilstm"),
    RosPipeline("pack_gru", ros_pipeline.NODE_PIPELINE, PACK_CELLS, "gru"),
    RosPipeline("pack_one_gru", ros_pipeline.ONE_PIPELINE, PACK_CELLS, "gru"),
)
#: The pipeline whose highest loss-free rate is searched (target: 1,000 Hz).
RATE_PIPELINE = "cell_one_gru"
SIZES = ("cell", "pack")


def by_name() -> dict[str, RosPipeline]:
    return {p.name: p for p in ROS_PIPELINES}


def floor_run(size: str, i: int) -> str:
    """Name of the ``i``-th floor run of a size (0: before its first pipeline)."""
    return f"floor_{size}_{i}"


def ros_plan(settings, window: int) -> tuple[list[ros_pipeline.PipelineSpec], list[ros_pipeline.RunSpec]]:
    """The ROS pipelines and the probe's runs: per size, floor runs between its pipelines' 10 Hz
    latency runs, then the rate search. ``settings``: a ``BenchSettings``."""
    latency = {"name": "latency_10hz", "kind": "latency", "rate_hz": 10.0, "duration_s": settings.latency_s}
    floor = {**latency, "duration_s": settings.floor_s}
    search = {
        "name": "max_rate",
        "kind": "search",
        "start_hz": settings.search_start_hz,
        "max_hz": settings.search_max_hz,
        "refine_steps": settings.search_refine,
        "duration_s": settings.search_s,
    }
    warmup = window + 10
    long_stream = 2000 if settings.quick else 9000
    pipelines = [
        ros_pipeline.PipelineSpec(
            p.name,
            p.n_cells,
            long_stream if p.name == RATE_PIPELINE else 1000,
            warmup,
            100.0,
            p.kind,
            p.model,
        )
        for p in ROS_PIPELINES
    ]
    pipelines += [
        ros_pipeline.PipelineSpec(f"floor_{size}", n, 1000, warmup, 100.0, ros_pipeline.RELAY_PIPELINE)
        for size, n in (("cell", 1), ("pack", PACK_CELLS))
    ]
    runs = []
    for size in SIZES:
        timed = [p for p in ROS_PIPELINES if p.size == size]
        runs.append(ros_pipeline.RunSpec(floor_run(size, 0), f"floor_{size}", (floor,)))
        for i, p in enumerate(timed, start=1):
            runs.append(ros_pipeline.RunSpec(p.name, p.name, (latency,)))
            runs.append(ros_pipeline.RunSpec(floor_run(size, i), f"floor_{size}", (floor,)))
    runs.append(ros_pipeline.RunSpec(f"{RATE_PIPELINE}_rate", RATE_PIPELINE, (search,)))
    return pipelines, runs


def latency_figure(run: dict, blocks: int) -> dict:
    """p50, p99 and max of one fixed-rate run, with the p99 of each of ``blocks`` equal parts."""
    lat = np.asarray(run["latency_ms"], dtype=np.float64)
    if lat.size == 0:
        return {"samples": 0, "sent": run["sent"], "lost": run["lost"]}
    parts = [p for p in np.array_split(lat, max(1, min(blocks, lat.size))) if p.size]
    block_p99 = [float(np.percentile(p, 99)) for p in parts]
    q1, p50, q3, p99 = np.percentile(lat, [25, 50, 75, 99])
    return {
        "p50": float(p50),
        "p99": float(p99),
        "q1": float(q1),
        "q3": float(q3),
        "max": float(lat.max()),
        "p99_block_min": min(block_p99),
        "p99_block_max": max(block_p99),
        "p99_blocks": block_p99,
        "blocks": len(parts),
        "samples": int(lat.size),
        "sent": run["sent"],
        "lost": run["lost"],
        "achieved_rate_hz": run["achieved_rate_hz"],
    }


def floor_figures(runs: dict, before: str, after: str, blocks: int) -> dict:
    """A pipeline's floor: the floor run right before it, the one right after, both pooled, and
    ``p99``: the median of the two runs' block p99s.

    The ratio divides by that median rather than the pooled p99, so that a burst of other work
    in one block of a floor run (a floor block at 383 ms made a pipeline at twice the floor
    read 0.4x) cannot make a pipeline pass; the pipeline's own p99 stays pooled, every block in.
    """
    first, last = runs[before]["latency_10hz"], runs[after]["latency_10hz"]
    pooled = {
        "latency_ms": first["latency_ms"] + last["latency_ms"],
        "sent": first["sent"] + last["sent"],
        "lost": first["lost"] + last["lost"],
        "achieved_rate_hz": min(first["achieved_rate_hz"], last["achieved_rate_hz"]),
    }
    figures = {"before": latency_figure(first, blocks), "after": latency_figure(last, blocks)}
    block_p99 = [x for side in figures.values() for x in side.get("p99_blocks", [])]
    return {
        **figures,
        "pooled": latency_figure(pooled, blocks),
        "p99": float(np.median(block_p99)) if block_p99 else None,
        "runs": [before, after],
    }


def ratio_to_floor(pipeline: dict, floor: dict) -> dict:
    """Pipeline p50 over the pooled floor's, and pipeline p99 over the floor's median block p99
    (:func:`floor_figures`): how much the nodes' work adds to bare rclpy."""
    under = {"p50": floor["pooled"].get("p50"), "p99": floor.get("p99")}
    return {q: pipeline[q] / under[q] if pipeline.get(q) and under[q] else None for q in ("p50", "p99")}


def ros_figures(ros: dict, blocks: int) -> dict:
    """The ROS figures of the probe's results: latencies, floors and ratios, sustained rate, peak RSS."""
    runs = ros["runs"]
    search = runs[f"{RATE_PIPELINE}_rate"]["max_rate"]
    rss = {key: value for key, value in ros["peak_rss_mb"].items() if value is not None}
    latency, floors, ratios = {}, {}, {}
    for size in SIZES:
        timed = [p for p in ROS_PIPELINES if p.size == size]
        floor_runs = [name for name in runs if name.startswith(f"floor_{size}_")]
        for i, p in enumerate(timed, start=1):
            latency[p.name] = latency_figure(runs[p.name]["latency_10hz"], blocks)
            floors[p.name] = floor_figures(runs, floor_run(size, i - 1), floor_run(size, i), blocks)
            ratios[p.name] = ratio_to_floor(latency[p.name], floors[p.name])
        all_floor = {
            "latency_ms": [x for r in floor_runs for x in runs[r]["latency_10hz"]["latency_ms"]],
            "sent": sum(runs[r]["latency_10hz"]["sent"] for r in floor_runs),
            "lost": sum(runs[r]["latency_10hz"]["lost"] for r in floor_runs),
            "achieved_rate_hz": min(runs[r]["latency_10hz"]["achieved_rate_hz"] for r in floor_runs),
        }
        floors[f"all_{size}"] = {"pooled": latency_figure(all_floor, blocks), "runs": floor_runs}
    return {
        "pipelines": {
            p.name: {"kind": p.kind, "cells": p.n_cells, "model": p.model, "label": p.label}
            for p in ROS_PIPELINES
        },
        "latency_10hz_ms": latency,
        "floor_10hz_ms": floors,
        "floor_runs_10hz_ms": {
            name: latency_figure(run["latency_10hz"], blocks)
            for name, run in runs.items()
            if name.startswith("floor_")
        },
        "ratio_to_floor": ratios,
        "pack_cells": PACK_CELLS,
        "cell_max_rate_hz": {
            "value": search["max_rate_hz"],
            "duration_s": search["duration_s"],
            "pipeline": RATE_PIPELINE,
            "label": by_name()[RATE_PIPELINE].label,
        },
        "peak_rss_mb": {**rss, "max": max(rss.values()) if rss else None},
        "relay_rss_mb": {k: v for k, v in ros.get("relay_rss_mb", {}).items() if v is not None},
    }


def ros_details(ros: dict) -> dict:
    runs = ros["runs"]
    return {
        "rate_trials": runs[f"{RATE_PIPELINE}_rate"]["max_rate"]["trials"],
        "warmup": {run["pipeline"]: run["warmup"] for run in runs.values() if "warmup" in run},
        "run_order": list(runs),
        "node_exit_codes": ros["exit_codes"],
        "cpu_s": ros.get("cpu_s", {}),
        "domain_id": ros["domain_id"],
    }
