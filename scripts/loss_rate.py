"""Highest measurement rate that ekf_node + residual_node (separate processes) pass with no sample lost,
and what their stamp-gap loss detection reported at the rates that lost samples.

    source scripts/env.sh
    .venv/bin/python scripts/loss_rate.py [--duration-s 20] [--start-hz 100] [--max-hz 2000] [-o OUT.json]

The nodes run as ``python -m dosoc_ros.ros.<node> --ros-args --params-file params/ros/nasa.params.yaml``
(the shipped NASA cell, Q/R and residual model) on a private domain. This process publishes NASA
B0005 cycle 1's samples on ``battery/measurement`` at a rate, stamped 1/rate apart as a BMS
sampling at that rate would, and counts the ``battery/state`` that come back (its own queue is
deep, so it loses none itself). A trial passes when every sample came back and the publisher kept
97 % of the rate; the rate search (doubling, then bisection) is
:func:`dosoc_ros.evaluation.bench.rate_search.search_rate`. Between trials the stamps jump by more
than ``reinit_gap_s``, so each trial is a record of its own and the nodes learn its period anew.
For every trial the script prints the samples lost end to end and the lost counts the nodes' own
``/diagnostics`` gave (``lost_samples`` of ekf_node, ``lost_samples`` of residual_node: holes in
``battery/ekf/output``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import BatteryState

from dosoc_ros.data import nasa
from dosoc_ros.evaluation.bench.rate_search import SearchSettings, search_rate
from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.ros_domain import private_domain

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params/ros/nasa.params.yaml"
#: Stamp jump between trials: longer than the EKF node's reinit_gap_s (600 s).
TRIAL_GAP_NS = 3600 * 10**9
MIN_RATE_FRACTION = 0.97
QUIET_S = 2.0


class Probe:
    """Publishes measurements, counts estimates, keeps the nodes' latest diagnostic values."""

    def __init__(self) -> None:
        self.node = rclpy.create_node("loss_probe")
        self.pub = self.node.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        deep = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=100_000, reliability=ReliabilityPolicy.RELIABLE
        )
        self.node.create_subscription(BatteryState, topics.STATE, self._on_state, deep)
        self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, qos.diagnostics_qos()
        )
        self.lock = threading.Lock()
        self.answered: set[int] = set()
        self.last_arrival = time.monotonic()
        self.diag: dict[str, dict[str, str]] = {}
        record = nasa.load_cell("B0005")[0]
        self.samples = list(zip(record.current_a, record.voltage_v, record.temperature_c, strict=True))
        self.stamp_ns = time.time_ns()

    def _on_state(self, msg: BatteryState) -> None:
        with self.lock:
            self.answered.add(messages.stamp_to_ns(msg.header.stamp))
            self.last_arrival = time.monotonic()

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            for status in msg.status:
                self.diag[status.name.split(":")[0]] = {kv.key: kv.value for kv in status.values}

    def lost_counts(self) -> dict[str, int]:
        """Each node's ``lost_samples`` total, and the EKF node's rejected samples (holes downstream too)."""
        with self.lock:
            counts = {node: int(values.get("lost_samples", 0)) for node, values in self.diag.items()}
            counts.update(
                {f"{node} rejected": int(v["rejected"]) for node, v in self.diag.items() if "rejected" in v}
            )
            return counts

    def ready(self) -> bool:
        return self.pub.get_subscription_count() >= 1 and self.node.count_publishers(topics.STATE) >= 1

    def trial(self, rate_hz: float, duration_s: float) -> dict:
        """Publish ``rate_hz * duration_s`` samples on an absolute schedule, drain, count."""
        n = max(2, round(rate_hz * duration_s))
        period_ns = round(1e9 / rate_hz)
        self.stamp_ns += TRIAL_GAP_NS
        stamps = [self.stamp_ns + k * period_ns for k in range(n)]
        self.stamp_ns = stamps[-1]
        lost_before = self.lost_counts()
        start = time.perf_counter()
        for k, stamp in enumerate(stamps):
            delay = start + k / rate_hz - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            current, voltage, temperature = self.samples[k % len(self.samples)]
            self.pub.publish(messages.measurement_to_msg(stamp, current, voltage, temperature))
        achieved = (n - 1) / (time.perf_counter() - start)
        self._drain(stamps)
        time.sleep(2.5)  # two diagnostics periods: the nodes report what they saw
        with self.lock:
            received = sum(s in self.answered for s in stamps)
        lost_after = self.lost_counts()
        detected = {node: lost_after.get(node, 0) - lost_before.get(node, 0) for node in lost_after}
        result = {
            "rate_hz": rate_hz,
            "achieved_rate_hz": round(achieved, 1),
            "sent": n,
            "received": received,
            "lost": n - received,
            "detected_lost": detected,
        }
        result["passed"] = result["lost"] == 0 and achieved >= MIN_RATE_FRACTION * rate_hz
        print(json.dumps(result), flush=True)
        return result

    def _drain(self, stamps: list[int]) -> None:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            with self.lock:
                done = all(s in self.answered for s in stamps[-50:])
                quiet = time.monotonic() - self.last_arrival > QUIET_S
            if done or quiet:
                return
            time.sleep(0.05)


def spin(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    """Deliver arrivals in the background while the main thread publishes on its schedule."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)


def start_nodes(env: dict) -> list[subprocess.Popen]:
    return [
        subprocess.Popen(
            [sys.executable, "-m", f"dosoc_ros.ros.{node}", "--ros-args", "--params-file", str(PARAMS)],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.STDOUT,
        )
        for node in ("ekf_node", "residual_node")
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=20.0, help="length of each trial")
    parser.add_argument("--start-hz", type=float, default=100.0)
    parser.add_argument("--max-hz", type=float, default=2000.0)
    parser.add_argument("--refine", type=int, default=3, help="bisection steps")
    parser.add_argument("-o", "--output", type=Path, default=REPO / "out/loss_rate.json")
    args = parser.parse_args()
    settings = SearchSettings(args.start_hz, args.max_hz, args.refine, args.duration_s)
    with private_domain() as domain:
        env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        os.environ.update(env)
        procs = start_nodes(env)
        rclpy.init()
        probe = Probe()
        executor = SingleThreadedExecutor()
        executor.add_node(probe.node)
        stop = threading.Event()
        spinner = threading.Thread(target=spin, args=(executor, stop))
        spinner.start()
        trials: list[dict] = []

        def trial(rate_hz: float) -> bool:
            trials.append(probe.trial(rate_hz, args.duration_s))
            return trials[-1]["passed"]

        try:
            deadline = time.monotonic() + 120
            while not probe.ready() and time.monotonic() < deadline:
                time.sleep(0.1)
            time.sleep(2.0)  # ekf_node -> residual_node match
            best, _ = search_rate(trial, settings)
        finally:
            stop.set()
            spinner.join()
            for proc in procs:
                proc.send_signal(signal.SIGINT)
            for proc in procs:
                proc.wait(timeout=30)
            rclpy.try_shutdown()
    report = {"max_loss_free_rate_hz": best, "duration_s": args.duration_s, "load_average": os.getloadavg()}
    report["trials"] = trials
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=1))
    load = os.getloadavg()[0]
    print(f"highest loss-free rate over {args.duration_s:g} s: {best} Hz (load average {load:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
