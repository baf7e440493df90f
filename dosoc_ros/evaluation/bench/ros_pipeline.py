"""ROS end to end through real DDS: the node executables as processes, timed by a probe process.

Each pipeline (one cell, a pack) is an ``ekf_node`` and a ``residual_node`` in a namespace
of their own, started as ``python -m dosoc_ros.ros.<node> --ros-args --params-file ...`` on
a private domain with loopback-only discovery. A floor pipeline of the same size is two
:mod:`~dosoc_ros.evaluation.bench.relay` processes that only copy the messages. One
:mod:`~dosoc_ros.evaluation.bench.latency_probe` process publishes the measurements and times every
``battery/state``, running the plan's runs in order (a floor right before and right after
the pipeline it is the floor of). Peak resident memory (``VmHWM``) of each node process is
read from ``/proc`` before the nodes are stopped. This module itself does not import rclpy.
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
from dosoc_ros.ros import topics
from dosoc_ros.ros_domain import private_domain

NODES = ("ekf_node", "residual_node")
#: What a pipeline runs: the project's two nodes, the one-process estimator (``estimator_node``:
#: both nodes on one executor, the EKF output handed over in memory), or the two relays of the floor.
NODE_PIPELINE = "nodes"
ONE_PIPELINE = "one"
RELAY_PIPELINE = "relay"
#: The executable of the one-process pipeline.
ESTIMATOR = "estimator_node"
#: The topic between the two relays of a floor chain.
MIDDLE_TOPIC = "battery/relay"
#: ``(node name, input topic, output topic)`` of the floor chain's two relays.
RELAY_CHAIN = (("relay_in", topics.MEASUREMENT, MIDDLE_TOPIC), ("relay_out", MIDDLE_TOPIC, topics.STATE))
#: Seconds a node may take to start (torch import on a loaded 2-core machine is slow).
READY_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 20.0


class RosBenchError(RuntimeError):
    """The ROS measurement could not run; the message carries the processes' output."""


@dataclass(frozen=True)
class PipelineSpec:
    """One pipeline's processes and stream: the nodes or the relays, cell count, stream length, warm-up."""

    name: str
    n_cells: int
    n_samples: int
    warmup_samples: int
    warmup_rate_hz: float
    kind: str = NODE_PIPELINE
    #: The residual network of a node pipeline: a key of the model files given to :func:`run`.
    model: str = "bilstm"

    @property
    def namespace(self) -> str:
        return f"/bench_{self.name}"

    @property
    def middle_topic(self) -> str:
        """The topic between the pipeline's two processes (the probe waits until it is matched).

        The one-process estimator has none on DDS: the probe then waits for its measurement reader.
        """
        if self.kind == RELAY_PIPELINE:
            return MIDDLE_TOPIC
        return topics.MEASUREMENT if self.kind == ONE_PIPELINE else topics.EKF_OUTPUT


@dataclass(frozen=True)
class RunSpec:
    """One run of the probe's plan: phases (latency, rate search) on one pipeline, its result key ``name``."""

    name: str
    pipeline: str
    phases: tuple[dict, ...]

    def seconds(self) -> float:
        """A generous bound on how long the probe spends on this run."""
        total = 0.0
        for phase in self.phases:
            trials = 12 if phase["kind"] == "search" else 1
            total += trials * (phase["duration_s"] + 25.0)
        return total


def ekf_parameters(n_cells: int) -> dict:
    """The EKF node's parameters in every timed pipeline: the synthetic estimator cell and its Q/R."""
    folder = params_dir() / "synthetic"
    return {
        "cell_file": str(folder / "cell.yaml"),
        "qr_file": str(folder / "qr.yaml"),
        "n_cells": n_cells,
        "soh": NOMINAL_SOH,
        "voltage_margin_v": 1.0,
        "current_max_abs_a": 20.0,
    }


def node_params(path: Path, namespace: str, n_cells: int, model_file: Path) -> Path:
    """A params file for both nodes: the synthetic estimator cell, its Q/R and ``model_file``.

    Sections are keyed by the nodes' fully qualified names, as a params file must be for
    nodes outside the root namespace.
    """
    return dump_yaml(
        path,
        {
            f"{namespace}/ekf_node": {"ros__parameters": ekf_parameters(n_cells)},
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


def cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system) a live process has used so far, in seconds; ``None`` if unreadable."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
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


def probe_plan(pipelines: list[PipelineSpec], runs: list[RunSpec], workdir: Path) -> dict:
    """The probe's plan: each pipeline's namespace, stream and warm-up, and the runs in order."""
    plan = {
        "pipelines": {},
        "runs": [{"name": r.name, "pipeline": r.pipeline, "phases": list(r.phases)} for r in runs],
        "ready_timeout_s": READY_TIMEOUT_S,
        "output_file": str(workdir / "probe.json"),
    }
    for spec in pipelines:
        stream = save_stream(workdir / f"{spec.name}_stream.npz", pack_stream(spec.n_cells, spec.n_samples))
        plan["pipelines"][spec.name] = {
            "namespace": spec.namespace,
            "middle_topic": spec.middle_topic,
            "stream_file": str(stream),
            "warmup_samples": spec.warmup_samples,
            "warmup_rate_hz": spec.warmup_rate_hz,
        }
    return plan


def process_argvs(
    spec: PipelineSpec, workdir: Path, model_files: dict[str, Path] | Path
) -> dict[str, list[str]]:
    """The command lines of a pipeline's processes (two, or one for the estimator), by
    ``<pipeline>/<executable>``; ``model_files``: the residual model of each network name, or
    one model file for every pipeline."""
    remap = ["-r", f"__ns:={spec.namespace}"]
    if spec.kind == RELAY_PIPELINE:
        relay = [sys.executable, "-m", "dosoc_ros.evaluation.bench.relay"]
        return {
            f"{spec.name}/{name}": [*relay, src, dst, "--ros-args", *remap, "-r", f"__node:={name}"]
            for name, src, dst in RELAY_CHAIN
        }
    model_file = model_files[spec.model] if isinstance(model_files, dict) else model_files
    params = node_params(workdir / f"{spec.name}.params.yaml", spec.namespace, spec.n_cells, model_file)
    ros_args = ["--ros-args", "--params-file", str(params), *remap]
    if spec.kind == ONE_PIPELINE:
        return {f"{spec.name}/{ESTIMATOR}": [sys.executable, "-m", f"dosoc_ros.ros.{ESTIMATOR}", *ros_args]}
    return {
        f"{spec.name}/{node}": [sys.executable, "-m", f"dosoc_ros.ros.{node}", *ros_args] for node in NODES
    }


def run(
    pipelines: list[PipelineSpec], runs: list[RunSpec], workdir: Path, model_files: dict[str, Path]
) -> dict:
    """Start every pipeline's processes, run the probe's plan over them, return its figures and RSS.

    ``model_files``: the residual model file of each network a pipeline names (``PipelineSpec.model``).
    ``peak_rss_mb`` holds the node processes, ``relay_rss_mb`` the relays (the memory floor).
    """
    workdir.mkdir(parents=True, exist_ok=True)
    plan = probe_plan(pipelines, runs, workdir)
    plan_file = workdir / "probe_plan.json"
    plan_file.write_text(json.dumps(plan, indent=1))
    relays = {spec.name for spec in pipelines if spec.kind == RELAY_PIPELINE}
    with private_domain() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        env.setdefault("ROS_LOG_DIR", str(workdir / "ros_logs"))
        procs: dict[str, subprocess.Popen] = {}
        logs: dict[str, Path] = {}
        try:
            for spec in pipelines:
                for key, argv in process_argvs(spec, workdir, model_files).items():
                    logs[key] = workdir / f"{key.replace('/', '_')}.log"
                    procs[key] = _start(argv, env, logs[key])
            logs["probe"] = workdir / "probe.log"
            probe = _start(
                [sys.executable, "-m", "dosoc_ros.evaluation.bench.latency_probe", str(plan_file)],
                env,
                logs["probe"],
            )
            timeout = READY_TIMEOUT_S + sum(r.seconds() for r in runs) + _warmup_seconds(pipelines)
            try:
                probe_code = probe.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                probe_code = _stop(probe)
            rss = {key: peak_rss_mb(proc.pid) for key, proc in procs.items()}
            cpu = {key: cpu_seconds(proc.pid) for key, proc in procs.items()}
            alive = {key: proc.poll() is None for key, proc in procs.items()}
        finally:
            codes = {key: _stop(proc) for key, proc in procs.items()}
    results = _probe_results(Path(plan["output_file"]), probe_code, logs, alive)
    return {
        "runs": results,
        "peak_rss_mb": {k: v for k, v in rss.items() if k.split("/")[0] not in relays},
        "relay_rss_mb": {k: v for k, v in rss.items() if k.split("/")[0] in relays},
        "cpu_s": cpu,
        "exit_codes": codes,
        "domain_id": domain,
    }


def _warmup_seconds(pipelines: list[PipelineSpec]) -> float:
    return sum(spec.warmup_samples / spec.warmup_rate_hz + 25.0 for spec in pipelines)


def _probe_results(path: Path, code: int, logs: dict[str, Path], alive: dict[str, bool]) -> dict:
    """The probe's JSON; a failed probe or a dead node raises with the logs' last lines."""
    dead = [key for key, up in alive.items() if not up]
    results = json.loads(path.read_text()) if path.is_file() else {}
    if code != 0 or dead or "error" in results or not results:
        detail = "\n".join(f"--- {key} ({logs[key]}):\n{_tail(logs[key])}" for key in logs)
        problem = results.get("error", f"probe exited {code}") if results else f"probe exited {code}"
        raise RosBenchError(f"ROS bench failed: {problem}; dead nodes: {dead or 'none'}\n{detail}")
    return results
