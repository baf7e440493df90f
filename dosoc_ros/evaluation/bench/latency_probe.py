"""``latency_probe``: times measurement -> ``battery/state`` through running nodes (``dosoc bench``).

For each pipeline of a plan (a namespace with an ``ekf_node`` and a ``residual_node``, the
one-process ``estimator_node``, or the two relays of the floor), the probe publishes
``battery/measurement`` samples of a stream file at a set rate and records, per sample, the
time from its ``publish`` call to the arrival of the ``battery/state`` with the same stamp.
The plan's runs go in order, each a list of phases on one pipeline: fixed-rate latency runs
and a search for the highest rate with no sample lost
(:func:`dosoc_ros.evaluation.bench.rate_search.search_rate`); a pipeline's first run begins
with a warm-up that fills the residual window. Results go to a JSON file, written atomically,
keyed by run. Run by :mod:`dosoc_ros.evaluation.bench.ros_pipeline` as its own process::

    python -m dosoc_ros.evaluation.bench.latency_probe PLAN.json

Stamps advance 1 s of data time per sample, whatever the publishing rate; the stream wraps
with a gap longer than the EKF node's ``reinit_gap_s``, which starts a new record.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import BatteryState

from dosoc_ros.evaluation.bench.rate_search import SearchSettings, search_rate
from dosoc_ros.evaluation.bench.stream_data import load_stream
from dosoc_ros.files import atomic_write_text
from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.units import NS_PER_S

#: Data time between samples, and the stamp gap (in samples) when the stream wraps.
SAMPLE_NS = NS_PER_S
WRAP_GAP_SAMPLES = 3600
#: A drain ends when every sample is answered, nothing arrived for QUIET_S, or after DRAIN_MAX_S.
QUIET_S = 1.0
DRAIN_MAX_S = 20.0
#: A trial passes only if the publisher kept at least this fraction of the asked rate.
MIN_RATE_FRACTION = 0.97


@dataclass
class Arrivals:
    """Publish times of unanswered stamps and the latency of answered ones (ns)."""

    pending: dict[int, int] = field(default_factory=dict)
    latency_ns: dict[int, int] = field(default_factory=dict)
    last_arrival_ns: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)


class LatencyProbe(Node):
    """Publishes one pipeline's measurements and times the estimates that come back."""

    def __init__(
        self, namespace: str, stream: dict[str, np.ndarray], middle_topic: str = topics.EKF_OUTPUT, **kwargs
    ) -> None:
        super().__init__("latency_probe", namespace=namespace, **kwargs)
        self.stream = stream
        self.middle_topic = middle_topic
        self.n_cells = stream["voltage_v"].shape[1]
        self.next_index = 0
        self.base_ns = self.get_clock().now().nanoseconds
        self.arrivals = Arrivals()
        self.publisher = self.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        self.subscription = self.create_subscription(
            BatteryState, topics.STATE, self.on_state, qos.stream_qos()
        )

    def ready(self) -> bool:
        """Both processes are up: the measurement is subscribed, the middle topic (the EKF output)
        flows, the state is offered."""
        return (
            self.publisher.get_subscription_count() >= 1
            and self.subscription.get_publisher_count() >= 1
            and self.count_publishers(self.middle_topic) >= 1
            and self.count_subscribers(self.middle_topic) >= 1
        )

    def on_state(self, msg: BatteryState) -> None:
        now = time.perf_counter_ns()
        stamp = messages.stamp_to_ns(msg.header.stamp)
        a = self.arrivals
        with a.lock:
            sent = a.pending.pop(stamp, None)
            if sent is not None:
                a.latency_ns[stamp] = now - sent
            a.last_arrival_ns = now

    def publish_next(self) -> int:
        """Publish the next sample of the stream; its stamp."""
        i = self.next_index
        n = len(self.stream["current_a"])
        k = i % n
        stamp_ns = self.base_ns + (i + (i // n) * WRAP_GAP_SAMPLES) * SAMPLE_NS
        voltage, temperature = self.stream["voltage_v"][k], self.stream["temperature_c"][k]
        msg = messages.measurement_to_msg(
            stamp_ns, float(self.stream["current_a"][k]), float(voltage.sum()), float(temperature.max())
        )
        if self.n_cells > 1:
            msg.cell_voltage = messages.float32_field(voltage)
            msg.cell_temperature = messages.float32_field(temperature)
        with self.arrivals.lock:
            self.arrivals.pending[stamp_ns] = time.perf_counter_ns()
        self.publisher.publish(msg)
        self.next_index += 1
        return stamp_ns

    def run_rate(self, rate_hz: float, n_samples: int) -> dict:
        """Publish ``n_samples`` at ``rate_hz`` (absolute schedule), drain, and report."""
        stamps = []
        start = time.perf_counter()
        for i in range(n_samples):
            delay = start + i / rate_hz - time.perf_counter()
            if delay > 0.0:
                time.sleep(delay)
            stamps.append(self.publish_next())
        elapsed = time.perf_counter() - start
        self.drain(stamps)
        with self.arrivals.lock:
            latencies = [self.arrivals.latency_ns[s] for s in stamps if s in self.arrivals.latency_ns]
            for s in stamps:
                self.arrivals.pending.pop(s, None)
        achieved = (n_samples - 1) / elapsed if n_samples > 1 and elapsed > 0 else float(rate_hz)
        return {
            "rate_hz": float(rate_hz),
            "achieved_rate_hz": float(achieved),
            "sent": n_samples,
            "received": len(latencies),
            "lost": n_samples - len(latencies),
            "latency_ms": (np.asarray(latencies, dtype=np.float64) * 1e-6).tolist(),
        }

    def drain(self, stamps: list[int]) -> None:
        """Wait until every stamp is answered, arrivals stop for QUIET_S, or DRAIN_MAX_S passes."""
        deadline = time.perf_counter() + DRAIN_MAX_S
        quiet_ns = int(QUIET_S * 1e9)
        wait_start = time.perf_counter_ns()
        while time.perf_counter() < deadline:
            with self.arrivals.lock:
                done = not any(s in self.arrivals.pending for s in stamps)
                last = max(self.arrivals.last_arrival_ns, wait_start)
            if done or time.perf_counter_ns() - last > quiet_ns:
                return
            time.sleep(0.01)


def latency_phase(probe: LatencyProbe, phase: dict) -> dict:
    """A fixed-rate run: every sample's latency, and the losses."""
    n = max(1, round(phase["rate_hz"] * phase["duration_s"]))
    return probe.run_rate(phase["rate_hz"], n)


def search_phase(probe: LatencyProbe, phase: dict) -> dict:
    """The highest rate sustained for ``duration_s`` with no sample lost."""
    settings = SearchSettings(
        start_hz=phase["start_hz"],
        max_hz=phase["max_hz"],
        refine_steps=phase["refine_steps"],
        duration_s=phase["duration_s"],
    )
    runs: list[dict] = []

    def trial(rate_hz: float) -> bool:
        result = probe.run_rate(rate_hz, max(2, round(rate_hz * settings.duration_s)))
        result["passed"] = result["lost"] == 0 and result["achieved_rate_hz"] >= MIN_RATE_FRACTION * rate_hz
        lat = np.asarray(result.pop("latency_ms"))
        result["p50_ms"] = float(np.percentile(lat, 50)) if lat.size else None
        result["p99_ms"] = float(np.percentile(lat, 99)) if lat.size else None
        runs.append(result)
        return result["passed"]

    best, _ = search_rate(trial, settings)
    return {"max_rate_hz": best, "duration_s": settings.duration_s, "trials": runs}


PHASES = {"latency": latency_phase, "search": search_phase}


def start_pipeline(probe: LatencyProbe, spec: dict, timeout_s: float) -> dict:
    """Wait for the pipeline's processes, then warm up (fill the residual window)."""
    deadline = time.monotonic() + timeout_s
    while not probe.ready():
        if time.monotonic() > deadline:
            raise TimeoutError(f"nodes in namespace {probe.get_namespace()!r} not up after {timeout_s} s")
        time.sleep(0.05)
    time.sleep(1.0)  # the middle topic's writer and reader match
    warmup = probe.run_rate(spec["warmup_rate_hz"], spec["warmup_samples"])
    warmup.pop("latency_ms")
    return warmup


def run_phases(probe: LatencyProbe, phases: list[dict]) -> dict:
    """One run: its phases in order, by phase name."""
    return {phase["name"]: PHASES[phase["kind"]](probe, phase) for phase in phases}


def run_plan(probes: dict[str, LatencyProbe], plan: dict) -> dict:
    """Every run of the plan in order; a pipeline's first run also records its warm-up."""
    results: dict = {}
    started: set[str] = set()
    for run in plan["runs"]:
        name = run["pipeline"]
        out: dict = {"pipeline": name}
        if name not in started:
            out["warmup"] = start_pipeline(probes[name], plan["pipelines"][name], plan["ready_timeout_s"])
            started.add(name)
        results[run["name"]] = {**out, **run_phases(probes[name], run["phases"])}
    return results


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = rclpy.utilities.remove_ros_args(argv)
    if len(args) != 1:
        print(
            "usage: python -m dosoc_ros.evaluation.bench.latency_probe PLAN.json [--ros-args ...]",
            file=sys.stderr,
        )
        return 2
    plan = json.loads(Path(args[0]).read_text())
    rclpy.init(args=argv)
    # No parameter services: the probe is the measuring tool, and one executor spins the probes
    # of every pipeline, so each entity it needs not wait on is work taken off every sample.
    probes = {
        name: LatencyProbe(
            spec["namespace"],
            load_stream(Path(spec["stream_file"])),
            spec["middle_topic"],
            start_parameter_services=False,
        )
        for name, spec in plan["pipelines"].items()
    }
    executor = SingleThreadedExecutor()
    for probe in probes.values():
        executor.add_node(probe)
    stop = threading.Event()
    spinner = threading.Thread(target=_spin, args=(executor, stop))
    spinner.start()
    results: dict = {}
    code = 0
    try:
        results = run_plan(probes, plan)
    except (TimeoutError, KeyboardInterrupt) as exc:
        results["error"] = f"{type(exc).__name__}: {exc}"
        code = 1
    finally:
        atomic_write_text(plan["output_file"], json.dumps(results))
        stop.set()
        spinner.join()
        for probe in probes.values():
            executor.remove_node(probe)
            probe.destroy_node()
        rclpy.try_shutdown()
    return code


def _spin(executor: SingleThreadedExecutor, stop: threading.Event) -> None:
    """Deliver arrivals until ``stop`` is set (then the main thread tears the nodes down)."""
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)


if __name__ == "__main__":
    raise SystemExit(main())
