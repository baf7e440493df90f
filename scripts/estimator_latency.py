"""Latency of the one-process ``estimator_node`` against ``ekf_node`` + ``residual_node`` and the floor.

    source scripts/env.sh
    .venv/bin/python scripts/estimator_latency.py [--duration-s 60] [--rounds 2] [--cells 1]
        [--model bilstm|gru] [--search] [-o out/estimator_latency.json]

``dosoc bench``'s own parts, unchanged (:mod:`dosoc_ros.evaluation.bench`): the synthetic
stream, params files keyed by the nodes' fully qualified names, the shipped synthetic
residual model (``params/synthetic/residual.pt``; ``--model gru``: the streaming GRU), and
one ``latency_probe`` process that publishes ``battery/measurement`` at 10 Hz and times every
``battery/state``. Three pipelines
of ``--cells`` cells run side by side on one private domain, each in its namespace: the two
node processes (``two``), the one-process estimator (``one``) and the floor, two empty relay
processes (``floor``). Each round times floor, two, one, floor in that order (the next round
reversed: floor, one, two, floor), so slow drift in the machine's load falls on both evenly.
``--search`` adds the highest loss-free rate of ``two`` and ``one`` (the bench's doubling and
bisection, 5 s trials). The script prints p50 and p99 per run and pooled, and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from dosoc_ros.evaluation.bench import ros_pipeline
from dosoc_ros.evaluation.bench.ros_pipeline import PipelineSpec, RunSpec
from dosoc_ros.paths import params_dir
from dosoc_ros.ros import topics
from dosoc_ros.ros_domain import private_domain

#: ``--model``: the shipped synthetic residual networks (the bench's BiLSTM, and the streaming GRU).
MODELS = {"bilstm": "residual.pt", "gru": "residual_gru.pt"}
#: The estimator's middle topic is inside its process; the probe waits for its measurement reader.
ONE_MIDDLE_TOPIC = topics.MEASUREMENT


def plan(args: argparse.Namespace, workdir: Path) -> tuple[list[PipelineSpec], dict]:
    """The pipelines, and the probe's plan (the runs in order)."""
    warmup = 110  # the residual window (100) and a few more
    n = max(1000, round(10.0 * args.duration_s * args.rounds) + warmup + 100)
    pipelines = [
        PipelineSpec("two", args.cells, n, warmup, 100.0),
        PipelineSpec("one", args.cells, n, warmup, 100.0),
        PipelineSpec("floor", args.cells, n, warmup, 100.0, ros_pipeline.RELAY_PIPELINE),
    ]
    latency = {"name": "latency_10hz", "kind": "latency", "rate_hz": 10.0, "duration_s": args.duration_s}
    runs = []
    for r in range(args.rounds):
        order = ("two", "one") if r % 2 == 0 else ("one", "two")
        runs.append(RunSpec(f"floor_{r}_before", "floor", (latency,)))
        runs += [RunSpec(f"{name}_{r}", name, (latency,)) for name in order]
        runs.append(RunSpec(f"floor_{r}_after", "floor", (latency,)))
    if args.search:
        search = {
            "name": "max_rate", "kind": "search", "start_hz": 125.0, "max_hz": 4000.0,
            "refine_steps": 3, "duration_s": 5.0,
        }  # fmt: skip
        runs += [RunSpec(f"{name}_rate", name, (search,)) for name in ("two", "one")]
    probe_plan = ros_pipeline.probe_plan(pipelines, runs, workdir)
    probe_plan["pipelines"]["one"]["middle_topic"] = ONE_MIDDLE_TOPIC
    return pipelines, probe_plan


def argvs(pipelines: list[PipelineSpec], workdir: Path, model: Path) -> dict[str, list[str]]:
    """Every process's command line: bench's for ``two`` and the floor, estimator_node for ``one``."""
    out: dict[str, list[str]] = {}
    for spec in pipelines:
        if spec.name != "one":
            out |= ros_pipeline.process_argvs(spec, workdir, model)
            continue
        params = ros_pipeline.node_params(workdir / "one.params.yaml", spec.namespace, spec.n_cells, model)
        ros_args = ["--ros-args", "--params-file", str(params), "-r", f"__ns:={spec.namespace}"]
        out["one/estimator_node"] = [sys.executable, "-m", "dosoc_ros.ros.estimator_node", *ros_args]
    return out


def measure(args: argparse.Namespace, workdir: Path) -> dict:
    """Start the processes and the probe, wait for it, stop everything; the probe's results and RSS."""
    workdir.mkdir(parents=True, exist_ok=True)
    pipelines, probe_plan = plan(args, workdir)
    plan_file = workdir / "probe_plan.json"
    plan_file.write_text(json.dumps(probe_plan, indent=1))
    procs: dict[str, subprocess.Popen] = {}
    with private_domain() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        try:
            model = params_dir() / "synthetic" / MODELS[args.model]
            for key, argv in argvs(pipelines, workdir, model).items():
                log = (workdir / f"{key.replace('/', '_')}.log").open("w")
                procs[key] = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT)
            probe_argv = [sys.executable, "-m", "dosoc_ros.evaluation.bench.latency_probe", str(plan_file)]
            with (workdir / "probe.log").open("w") as log:
                code = subprocess.call(probe_argv, env=env, stdout=log, stderr=subprocess.STDOUT)
            rss = {key: ros_pipeline.peak_rss_mb(proc.pid) for key, proc in procs.items()}
        finally:
            codes = {key: stop(proc) for key, proc in procs.items()}
    results = json.loads(Path(probe_plan["output_file"]).read_text())
    if code != 0 or "error" in results:
        raise SystemExit(f"probe failed ({code}): {results.get('error')}; logs in {workdir}")
    return {"runs": results, "peak_rss_mb": rss, "exit_codes": codes, "load_average": os.getloadavg()}


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def summary(latency_ms: list[float], sent: int, lost: int) -> dict:
    lat = np.asarray(latency_ms)
    p50, p99 = np.percentile(lat, [50, 99]) if lat.size else (float("nan"), float("nan"))
    return {"p50_ms": float(p50), "p99_ms": float(p99), "samples": int(lat.size), "sent": sent, "lost": lost}


def figures(results: dict) -> dict:
    """Per run and pooled per pipeline: p50, p99, losses; and the ratios to the pooled floor."""
    pooled: dict[str, dict] = {}
    per_run = {}
    for name, run in results["runs"].items():
        if "latency_10hz" not in run:
            continue
        lat = run["latency_10hz"]
        per_run[name] = summary(lat["latency_ms"], lat["sent"], lat["lost"])
        pool = pooled.setdefault(run["pipeline"], {"latency_ms": [], "sent": 0, "lost": 0})
        pool["latency_ms"] += lat["latency_ms"]
        pool["sent"] += lat["sent"]
        pool["lost"] += lat["lost"]
    out = {"runs": per_run, "pooled": {k: summary(**v) for k, v in pooled.items()}}
    floor = out["pooled"]["floor"]
    out["ratio_to_floor"] = {
        k: {q: v[q] / floor[q] for q in ("p50_ms", "p99_ms")}
        for k, v in out["pooled"].items()
        if k != "floor"
    }
    two = out["pooled"]["two"]
    out["one_over_two"] = {q: out["pooled"]["one"][q] / two[q] for q in ("p50_ms", "p99_ms")}
    rates = {k: v["max_rate"]["max_rate_hz"] for k, v in results["runs"].items() if "max_rate" in v}
    if rates:
        out["max_rate_hz"] = rates
    out["peak_rss_mb"] = results["peak_rss_mb"]
    out["exit_codes"] = results["exit_codes"]
    out["load_average_at_end"] = results["load_average"]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration-s", type=float, default=60.0, help="length of each 10 Hz run, s")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of floor, two, one, floor")
    parser.add_argument("--cells", type=int, default=1, help="cells per message (pack size)")
    parser.add_argument("--model", choices=sorted(MODELS), default="bilstm", help="residual network")
    parser.add_argument("--search", action="store_true", help="also the highest loss-free rate")
    parser.add_argument("--workdir", type=Path, default=Path("out/estimator_latency"))
    parser.add_argument("-o", "--output", type=Path, default=None, help="JSON of the figures")
    args = parser.parse_args(argv)
    result = figures(measure(args, args.workdir))
    text = json.dumps(result, indent=1)
    print(text)
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
