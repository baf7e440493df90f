"""What one message costs the one-process estimator when it arrives after a pause, against back to back.

    source scripts/env.sh
    .venv/bin/python scripts/callback_cold.py [--cells 1] [--model gru|bilstm] [--samples 150]
        [--gaps-s 0 0.001 0.01 0.1]

At 10 Hz a node sleeps about 100 ms between two messages, and on a shared machine its caches
are cold when the next one comes: the same Python and numpy code then takes several times
as long as in a loop. This times it without DDS in the way: the ``estimator_node``'s two nodes
(:func:`~dosoc_ros.ros.estimator_node.make_nodes`, the synthetic cell, its Q/R and a shipped
residual model) in this process, on a private domain, and the bench's measurement stream
(:func:`~dosoc_ros.evaluation.bench.stream_data.pack_stream`). After a warm-up that fills the
residual window, each measurement message goes straight to the EKF node's callback (which
hands the EKF output to the residual stage and publishes ``battery/state``), with a sleep of
``gap`` before each call. Printed per gap: median, p90 and p99 of the callback's wall time,
and the median over the back-to-back median.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import rclpy
from rclpy.parameter import Parameter

from dosoc_ros.evaluation.bench.ros_pipeline import ekf_parameters
from dosoc_ros.evaluation.bench.stream_data import pack_stream
from dosoc_ros.evaluation.bench.suite import MODEL_FILES
from dosoc_ros.paths import params_dir
from dosoc_ros.ros import messages
from dosoc_ros.ros.estimator_node import make_nodes
from dosoc_ros.ros_domain import private_domain

WARMUP_SAMPLES = 120


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=1)
    parser.add_argument("--model", choices=sorted(MODEL_FILES), default="gru")
    parser.add_argument("--samples", type=int, default=150, help="timed messages per gap")
    parser.add_argument("--gaps-s", type=float, nargs="+", default=[0.0, 0.001, 0.01, 0.1])
    return parser.parse_args()


def measurement_msgs(n_cells: int, n: int) -> list:
    """The bench's stream as measurement messages, 1 s apart in stamp."""
    stream = pack_stream(n_cells, n)
    out = []
    for k in range(n):
        stamp_ns = 10**18 + k * 10**9
        voltage, temperature = stream["voltage_v"][k], stream["temperature_c"][k]
        current = float(stream["current_a"][k])
        if n_cells == 1:
            out.append(
                messages.measurement_to_msg(stamp_ns, current, float(voltage[0]), float(temperature[0]))
            )
        else:
            out.append(messages.pack_measurement_to_msg(stamp_ns, current, voltage, temperature))
    return out


def node_overrides(n_cells: int, model: str) -> list[Parameter]:
    """The bench's node parameters (:func:`~dosoc_ros.evaluation.bench.ros_pipeline.ekf_parameters`)."""
    values = {**ekf_parameters(n_cells), "model_file": str(params_dir() / "synthetic" / MODEL_FILES[model])}
    return [Parameter(name, value=value) for name, value in values.items()]


def time_callbacks(callback, msgs: list, gap_s: float) -> np.ndarray:
    """Wall time (us) of ``callback`` on each message, after sleeping ``gap_s`` before each."""
    times = np.empty(len(msgs))
    for k, msg in enumerate(msgs):
        if gap_s > 0.0:
            time.sleep(gap_s)
        start = time.perf_counter_ns()
        callback(msg)
        times[k] = (time.perf_counter_ns() - start) / 1e3
    return times


def main() -> None:
    args = parse_args()
    msgs = measurement_msgs(args.cells, WARMUP_SAMPLES + args.samples * len(args.gaps_s))
    with private_domain() as domain:
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        rclpy.init()
        nodes = make_nodes(parameter_overrides=node_overrides(args.cells, args.model))
        try:
            ekf = nodes[0]
            for msg in msgs[:WARMUP_SAMPLES]:
                ekf.on_measurements(msg)
            print(f"one-process estimator, {args.cells} cell(s), {args.model}: callback wall time (us)")
            print("| sleep before each (s) | p50 | p90 | p99 | p50 / back-to-back p50 |")
            print("| --- | --- | --- | --- | --- |")
            base = None
            for i, gap in enumerate(args.gaps_s):
                part = msgs[WARMUP_SAMPLES + i * args.samples : WARMUP_SAMPLES + (i + 1) * args.samples]
                p50, p90, p99 = np.percentile(time_callbacks(ekf.on_measurements, part, gap), [50, 90, 99])
                base = p50 if base is None else base
                print(f"| {gap:g} | {p50:.0f} | {p90:.0f} | {p99:.0f} | {p50 / base:.1f} |")
        finally:
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
