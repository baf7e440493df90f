"""``bringup``: the whole pipeline in one process, fed by a NASA bag, with a report at the end.

Nodes, all on one executor and one context (a ``SingleThreadedExecutor`` unless
``--threads`` asks for more; rclpy's ``MultiThreadedExecutor`` was some 40 times slower here,
its threads waiting on each other in ``wait_for_ready_callbacks``):

- ``bag_player`` plays ``battery/measurement`` and ``battery/soc_truth`` from the bag as
  fast as the pipeline keeps up (``pace: keep_up`` on ``/battery/state``);
- ``ekf_node`` (DO-EKF: the optimised Q/R file) -> ``residual_node`` (DO-EKFRes) publish
  ``/battery/ekf/...`` and ``/battery/state``;
- a second ``ekf_node`` in namespace ``/theta0`` with the paper's starting covariances
  (theta0, no Q/R file) subscribes to the same ``/battery/measurement``: the plain EKF
  baseline runs live, not recomputed afterwards;
- ``recorder`` writes every topic of the run to an MCAP bag.

When the bag is played and every answer is in, the recorder closes its bag; the report is
computed from that recorded bag (so it also proves the recording): SOC of each estimator
matched to the reference SOC by header stamp, RMSE over all samples and the mean of the
per-cycle RMSEs, and a PNG of the SOC traces (:mod:`dosoc_ros.estimation.soc_report`).
Arguments before ``--ros-args`` are this program's; the rest go to ROS. Exit status: 0 for a
complete run, 1 for a run stopped early (a signal, or the timeout), 2 when a file or
argument keeps it from starting (argparse's usage status).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.parameter import Parameter

from dosoc_ros import bag
from dosoc_ros.estimation.soc_report import make_report, plot_report
from dosoc_ros.files import FileFormatError
from dosoc_ros.paths import resolve
from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.bag_player_node import BagPlayerNode
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.node_main import STARTUP_ERRORS
from dosoc_ros.ros.recorder_node import RecorderNode
from dosoc_ros.ros.residual_node import ResidualNode

THETA0_NAMESPACE = "/theta0"
#: Estimators in the report: label -> topic whose ``percentage`` is the SOC.
ESTIMATORS = {
    "EKF (theta0)": f"{THETA0_NAMESPACE}/{topics.EKF_STATE}",
    "DO-EKF": f"/{topics.EKF_STATE}",
    "DO-EKFRes": f"/{topics.STATE}",
}
TRUTH = f"/{topics.SOC_TRUTH}"
#: After the player finished, how long the last estimates may take to reach the recorder.
DRAIN_S = 30.0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="bringup", description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    p.add_argument("--bag", default="bags/nasa_B0005", help="NASA bag to play (default bags/nasa_B0005)")
    p.add_argument("--cell", default="params/nasa/cell.yaml", help="cell profile YAML")
    p.add_argument("--qr", default="params/nasa/qr.yaml", help="optimised Q/R YAML of the DO-EKF")
    p.add_argument("--model", default="params/nasa/residual.pt", help="TorchScript residual model")
    p.add_argument("--record", help="bag directory for the run (default out/bringup_<date>-<time>)")
    p.add_argument("--plot", default="out/bringup_soc.png", help="PNG of the SOC traces")
    p.add_argument("--max-in-flight", type=int, default=20, help="measurements ahead of the estimates")
    p.add_argument("--timeout-s", type=float, default=600.0, help="give up after this long")
    p.add_argument(
        "--threads", type=int, default=1, help="executor threads (1: SingleThreadedExecutor, the fastest)"
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p


@dataclass
class Pipeline:
    """The nodes of one bringup run."""

    player: BagPlayerNode
    nodes: list
    recorder: RecorderNode


def start_nodes(args: argparse.Namespace, context: Context, record: Path) -> Pipeline:
    """Construct every node; a bad file or parameter raises naming it."""

    def params(**values) -> list[Parameter]:
        return [Parameter(k, value=v) for k, v in values.items()]

    ekf = EkfNode(context=context, parameter_overrides=params(cell_file=args.cell, qr_file=args.qr))
    theta0 = EkfNode(
        context=context,
        namespace=THETA0_NAMESPACE,
        cli_args=["--ros-args", "-r", f"{topics.MEASUREMENT}:=/{topics.MEASUREMENT}"],
        parameter_overrides=params(cell_file=args.cell, qr_file=""),
    )
    residual = ResidualNode(context=context, parameter_overrides=params(model_file=args.model))
    recorder = RecorderNode(
        context=context,
        parameter_overrides=params(
            output=str(record),
            topics=[
                TRUTH,
                f"/{topics.MEASUREMENT}",
                *ESTIMATORS.values(),
                f"/{topics.EKF_OUTPUT}",
                f"/{topics.CELL_SOC}",
                topics.DIAGNOSTICS,
            ],
        ),
    )
    player = BagPlayerNode(
        context=context,
        parameter_overrides=params(
            bag=str(resolve(args.bag)),
            topics=[f"/{topics.MEASUREMENT}", TRUTH],
            pace="keep_up",
            pace_topic=f"/{topics.STATE}",
            max_in_flight=args.max_in_flight,
        ),
    )
    return Pipeline(player, [ekf, theta0, residual], recorder)


def wired(pipe: Pipeline) -> bool:
    """Every subscription of the run is matched: playback may start without losing a message.

    The estimators and the recorder hear the player, the recorder hears every estimate, the
    residual node hears the DO-EKF and the player hears the answers it paces on.
    """
    ekf, theta0, residual = pipe.nodes
    recorded = pipe.recorder.subscriptions_by_topic
    needed = [f"/{topics.MEASUREMENT}", TRUTH, *ESTIMATORS.values()]
    matched = {
        pipe.player.publishers_by_topic[f"/{topics.MEASUREMENT}"]: 3,
        pipe.player.publishers_by_topic[TRUTH]: 1,
        ekf.state_pub: 1,
        ekf.output_pub: 1,
        theta0.state_pub: 1,
        residual.state_pub: 2,
    }
    return all(recorded.get(t) is not None for t in needed) and all(
        pub.get_subscription_count() >= n for pub, n in matched.items()
    )


def make_executor(threads: int, context: Context) -> Executor:
    """One thread: ``SingleThreadedExecutor``; more: ``MultiThreadedExecutor`` with that many."""
    if threads < 1:
        raise ValueError(f"--threads: {threads} is not a positive number of threads")
    if threads == 1:
        return SingleThreadedExecutor(context=context)
    return MultiThreadedExecutor(num_threads=threads, context=context)


def run_pipeline(pipe: Pipeline, executor: Executor, timeout_s: float, quiet: bool) -> bool:
    """Spin until the bag is played and the recorder holds every estimate.

    ``False`` if the wiring, the run or the last estimates (``DRAIN_S`` after the player
    finished) did not complete in time.
    """
    player, recorder = pipe.player, pipe.recorder
    deadline = time.monotonic() + timeout_s
    while not wired(pipe) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    if not wired(pipe):
        return False
    executor.add_node(player)
    n_meas = sum(m.topic == f"/{topics.MEASUREMENT}" for m in player.messages)
    started = time.monotonic()
    last_print = 0.0
    finished_at = None

    def complete() -> bool:
        counts = recorder.counts
        return player.finished.done() and all(counts.get(t, 0) >= n_meas for t in ESTIMATORS.values())

    while not complete() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        if player.finished.done():
            finished_at = finished_at or now
            if now - finished_at > DRAIN_S:
                break
        if not quiet and now - last_print > 0.5:
            last_print = now
            done = recorder.counts.get(ESTIMATORS["DO-EKFRes"], 0)
            rate = done / max(now - started, 1e-9)
            print(f"\rbringup: {done}/{n_meas} samples estimated ({rate:.0f}/s)", end="", file=sys.stderr)
    if not quiet:
        print(file=sys.stderr)
    return complete()


def soc_traces(record: Path) -> tuple[dict[int, float], dict[str, dict[int, float]]]:
    """``percentage`` by header stamp of the truth and of every estimator in a recorded run."""
    by_topic: dict[str, dict[int, float]] = {TRUTH: {}, **{t: {} for t in ESTIMATORS.values()}}
    for message in bag.read_messages(record, topics=by_topic):
        msg = bag.deserialize(message)
        by_topic[message.topic][messages.stamp_to_ns(msg.header.stamp)] = float(msg.percentage)
    return by_topic[TRUTH], {label: by_topic[topic] for label, topic in ESTIMATORS.items()}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = build_parser().parse_args(argv[:split])
    record = Path(args.record or f"out/bringup_{_dt.datetime.now():%Y_%m_%d-%H_%M_%S}")
    try:
        bag.bag_info(resolve(args.bag))  # before any node starts or the record directory is made
    except FileFormatError as exc:
        print(f"bringup: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    context = Context()
    try:
        rclpy.init(args=["bringup", *argv[split:]], context=context)
    except Exception as exc:  # unparsable --ros-args: rcl says why
        print(f"bringup: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    pipe = None
    executor = None
    finished = False
    try:
        executor = make_executor(args.threads, context)
        pipe = start_nodes(args, context, record)
        for node in [*pipe.nodes, pipe.recorder]:
            executor.add_node(node)
        finished = run_pipeline(pipe, executor, args.timeout_s, args.quiet)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except STARTUP_ERRORS as exc:
        if context.ok():
            print(f"bringup: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return 2
    except Exception:
        if context.ok():
            raise  # else a signal shut the context down mid-spin: the run stops as on Ctrl-C
    finally:
        if pipe is not None:
            for node in [pipe.player, *pipe.nodes, pipe.recorder]:
                node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown(context=context)
    if not finished:
        print(f"bringup: stopped before the end; the run so far is in {record}", file=sys.stderr)
        if not record.exists():
            return 1
    report = make_report(*soc_traces(record))
    partial = "" if finished else " (partial run: only the samples every estimator answered)"
    print(f"bringup: {len(report.stamps_ns)} samples in {len(report.cycles)} cycle(s) of {args.bag}{partial}")
    print(report.table())
    plot = plot_report(report, Path(args.plot), f"{args.bag}: SOC of EKF, DO-EKF and DO-EKFRes")
    print(f"bringup: run recorded to {record}; plot {plot}")
    return 0 if finished else 1


if __name__ == "__main__":
    sys.exit(main())
