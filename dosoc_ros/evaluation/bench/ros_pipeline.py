"""ROS end to end through real DDS: the node executables as processes, timed by a probe process.

Each pipeline (one cell, a pack) is an ``ekf_node`` and a ``residual_node`` in a namespace
of their own, started as ``python -m dosoc_ros.ros.<node> --ros-args --params-file ...`` on
a private domain with loopback-only discovery. One
:mod:`~dosoc_ros.evaluation.bench.latency_probe` process publishes the measurements and times every
``battery/state``. Peak resident memory (``VmHWM``) of each node process is read from
``/proc`` before the nodes are stopped. This module itself does not import rclpy.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from dosoc_ros.evaluation.bench.stream_data import NOMINAL_SOH, pack_stream, save_stream
from dosoc_ros.files import dump_yaml
from dosoc_ros.paths import params_dir
from dosoc_ros.ros_domain import private_domain

NODES = ("ekf_node", "residual_node")
#: Seconds a node may take to start (torch import on a loaded 2-core machine is slow).
READY_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 20.0


class RosBenchError(RuntimeError):
    """The ROS measurement could not run; the message carries the processes' output."""


@dataclass(frozen=True)
class PipelineSpec:
    """One pipeline to time: its cell count, stream length, warm-up and phases (probe plan)."""

    name: str
    n_cells: int
    n_samples: int
    warmup_samples: int
    warmup_rate_hz: float
    phases: tuple[dict, ...]

    @property
    def namespace(self) -> str:
        return f"/bench_{self.name}"

    def seconds(self) -> float:
        """A generous bound on how long the probe spends on this pipeline."""
        total = self.warmup_samples / self.warmup_rate_hz
        for phase in self.phases:
            trials = 12 if phase["kind"] == "search" else 1
            total += trials * (phase["duration_s"] + 25.0)
        return total


def node_params(path: Path, namespace: str, n_cells: int, model_file: Path) -> Path:
    """A params file for both nodes: the synthetic estimator cell, its Q/R and ``model_file``.

    Sections are keyed by the nodes' fully qualified names, as a params file must be for
    nodes outside the root namespace.
    """
    folder = params_dir() / "synthetic"
    return dump_yaml(
        path,
        {
            f"{namespace}/ekf_node": {
                "ros__parameters": {
                    "cell_file": str(folder / "cell.yaml"),
                    "qr_file": str(folder / "qr.yaml"),
                    "n_cells": n_cells,
                    "soh": NOMINAL_SOH,
                    "voltage_margin_v": 1.0,
                    "current_max_abs_a": 20.0,
                }
            },
            f"{namespace}/residual_node": {"ros__parameters": {"model_file": str(model_file)}},
        },
        header="dosoc bench: node parameters of one timed pipeline.",
    )


def peak_rss_mb(pid: int) -> float | None:
    """Peak resident set size (``VmHWM``) of a live process in MiB; ``None`` if unreadable."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def _start(argv: list[str], env: dict, log: Path) -> subprocess.Popen:
    with log.open("w") as out:
        return subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT, text=True)


def _stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def _tail(log: Path, lines: int = 15) -> str:
    try:
        return "\n".join(log.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def run(specs: list[PipelineSpec], workdir: Path, model_file: Path) -> dict:
    """Start every pipeline's nodes, run the probe over them, and return its figures and RSS."""
    workdir.mkdir(parents=True, exist_ok=True)
    plan = {"pipelines": {}, "ready_timeout_s": READY_TIMEOUT_S, "output_file": str(workdir / "probe.json")}
    for spec in specs:
        stream = save_stream(workdir / f"{spec.name}_stream.npz", pack_stream(spec.n_cells, spec.n_samples))
        plan["pipelines"][spec.name] = {
            "namespace": spec.namespace,
            "stream_file": str(stream),
            "warmup_samples": spec.warmup_samples,
            "warmup_rate_hz": spec.warmup_rate_hz,
            "phases": list(spec.phases),
        }
    plan_file = workdir / "probe_plan.json"
    plan_file.write_text(json.dumps(plan, indent=1))
    with private_domain() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        env.setdefault("ROS_LOG_DIR", str(workdir / "ros_logs"))
        nodes: dict[str, subprocess.Popen] = {}
        logs: dict[str, Path] = {}
        try:
            for spec in specs:
                params = node_params(
                    workdir / f"{spec.name}.params.yaml", spec.namespace, spec.n_cells, model_file
                )
                for node in NODES:
                    key = f"{spec.name}/{node}"
                    logs[key] = workdir / f"{spec.name}_{node}.log"
                    argv = [sys.executable, "-m", f"dosoc_ros.ros.{node}", "--ros-args", "--params-file"]
                    argv += [str(params), "-r", f"__ns:={spec.namespace}"]
                    nodes[key] = _start(argv, env, logs[key])
            logs["probe"] = workdir / "probe.log"
            probe = _start(
                [sys.executable, "-m", "dosoc_ros.evaluation.bench.latency_probe", str(plan_file)],
                env,
                logs["probe"],
            )
            timeout = READY_TIMEOUT_S + sum(spec.seconds() for spec in specs)
            try:
                probe_code = probe.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                probe_code = _stop(probe)
            rss = {key: peak_rss_mb(proc.pid) for key, proc in nodes.items()}
            alive = {key: proc.poll() is None for key, proc in nodes.items()}
        finally:
            codes = {key: _stop(proc) for key, proc in nodes.items()}
    results = _probe_results(Path(plan["output_file"]), probe_code, logs, alive)
    return {"pipelines": results, "peak_rss_mb": rss, "exit_codes": codes, "domain_id": domain}


def _probe_results(path: Path, code: int, logs: dict[str, Path], alive: dict[str, bool]) -> dict:
    """The probe's JSON; a failed probe or a dead node raises with the logs' last lines."""
    dead = [key for key, up in alive.items() if not up]
    results = json.loads(path.read_text()) if path.is_file() else {}
    if code != 0 or dead or "error" in results or not results:
        detail = "\n".join(f"--- {key} ({logs[key]}):\n{_tail(logs[key])}" for key in logs)
        problem = results.get("error", f"probe exited {code}") if results else f"probe exited {code}"
        raise RosBenchError(f"ROS bench failed: {problem}; dead nodes: {dead or 'none'}\n{detail}")
    return results
