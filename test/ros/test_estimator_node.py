"""The one-process estimator (``estimator_node``) publishes exactly what ``ekf_node`` + ``residual_node`` do.

Both pipelines get the same measurements over DDS, each in its own namespace: the two nodes
connected by ``battery/ekf/output``, and the one-process pair where the EKF node hands each
output to the residual stage in memory. Every message of every topic must be byte for byte
the same (serialized CDR). The executable runs as a process beside the two executables and
exits 0 on SIGINT with its state file written, equal to ekf_node's; a bad file stops it with
ekf_node's one line; the params file's ``/**/ekf_node`` and ``/**/residual_node`` sections
reach its nodes; the lifecycle variant gates the in-memory hand-over on the residual node's
state.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import rclpy
import yaml
from lifecycle_msgs.msg import Transition
from node_helpers import REPO, Collector, node_parameters, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import serialize_message
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from test_lifecycle_nodes import Lifecycle

from dosoc_ros.data.simulation import NasaSource
from dosoc_ros.estimation.residual import ResidualNet, save_residual
from dosoc_ros.estimation.residual_streaming import streaming_net
from dosoc_ros.ros import estimator_lifecycle_node, estimator_node, messages, qos, topics
from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.residual_node import ResidualNode

pytestmark = pytest.mark.ros
PARAMS = REPO / "params/ros/nasa.params.yaml"
T0_NS = 1_207_149_941_593_000_000
#: What each pipeline publishes, compared message for message.
OUTPUTS = {
    topics.EKF_OUTPUT: Float64MultiArray,
    topics.EKF_STATE: BatteryState,
    topics.STATE: BatteryState,
    topics.CELL_SOC: Float64MultiArray,
}
#: Per-cell voltage offsets that make a pack of the one NASA cell (its cells then differ), V.
PACK_OFFSETS_V = np.array([0.0, -0.004, 0.006])


def nasa_measurements(n_cells: int, last_cycle: int) -> list[BatteryState]:
    """NASA B0005 cycles 1..last_cycle as measurement messages (rests after a charge are FULL),
    one cell or a pack of ``n_cells`` copies with offset voltages."""
    out = []
    for s in NasaSource("B0005", 1, last_cycle, 3600.0).samples:
        stamp = T0_NS + s.stamp_offset_ns
        if n_cells == 1:
            out.append(
                messages.measurement_to_msg(
                    stamp, s.current_a, s.voltage_v[0], s.temperature_c[0], "battery", s.full
                )
            )
        else:
            volts = s.voltage_v[0] + PACK_OFFSETS_V[:n_cells]
            temps = np.full(n_cells, s.temperature_c[0])
            out.append(messages.pack_measurement_to_msg(stamp, s.current_a, volts, temps, "battery", s.full))
    return out


def random_model(path, arch: str):
    """A small untrained (seeded) residual network with the paper's 100-sample window, so that the
    correction is not zero: the windowed BiLSTM or a streaming GRU (state carried per cell)."""
    import torch

    torch.manual_seed(0)
    sizes = {"window": 100, "clip": 0.03, "hidden": 4, "layers": 1, "head": (8,)}
    if arch == "bilstm":
        net = ResidualNet(np.zeros(14), np.ones(14), **sizes)
    else:
        net = streaming_net(arch, np.zeros(14), np.ones(14), **sizes)
    save_residual(path, net, {"purpose": "estimator_node test"})
    return path


def scoped(ns: str, topic: str) -> str:
    """``topic`` in namespace ``ns`` ("": the root)."""
    return f"/{ns}/{topic}" if ns else f"/{topic}"


class Feed:
    """A probe node that publishes the same measurements into several namespaces and collects
    every output topic of each, on one executor with the nodes under test."""

    def __init__(self, ctx, namespaces: list[str]) -> None:
        self.node = rclpy.create_node("feed", context=ctx)
        self.pubs = {
            ns: self.node.create_publisher(BatteryState, scoped(ns, topics.MEASUREMENT), qos.stream_qos())
            for ns in namespaces
        }
        self.got = {
            ns: Collector(self.node, {scoped(ns, t): kind for t, kind in OUTPUTS.items()})
            for ns in namespaces
        }
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)

    def count(self, ns: str, topic: str = topics.STATE) -> int:
        return self.got[ns].count(scoped(ns, topic))

    def messages(self, ns: str, topic: str) -> list:
        return self.got[ns].messages[scoped(ns, topic)]

    def send(self, msgs: list[BatteryState], chunk: int = 20, timeout_s: float = 30.0) -> None:
        """Publish ``msgs`` to every namespace, ``chunk`` at a time, each chunk answered before the
        next (well inside the stream QoS's depth of 200: no sample may be dropped)."""
        sent = 0
        for start in range(0, len(msgs), chunk):
            for msg in msgs[start : start + chunk]:
                for pub in self.pubs.values():
                    pub.publish(msg)
            sent = min(start + chunk, len(msgs))
            assert spin_until(
                self.executor, lambda n=sent: all(self.count(ns) >= n for ns in self.pubs), timeout_s
            ), {ns: self.count(ns) for ns in self.pubs}
        spin_until(self.executor, lambda: False, timeout_s=0.3)  # nothing more may arrive

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def assert_same_messages(feed: Feed, one: str, two: str, n: int) -> None:
    """Every topic: the same number of messages, ``n`` each, byte for byte equal."""
    for topic in OUTPUTS:
        a, b = feed.messages(one, topic), feed.messages(two, topic)
        assert len(a) == len(b) == n, topic
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert serialize_message(x) == serialize_message(y), f"{topic} message {k} differs"


@pytest.mark.slow
@pytest.mark.parametrize(("arch", "n_cells"), [("bilstm", 1), ("gru", 3)])
def test_one_process_publishes_exactly_what_the_two_nodes_do(ros_context, tmp_path, arch, n_cells):
    ctx = ros_context
    model = random_model(tmp_path / "residual.pt", arch)
    ekf_params = overrides(n_cells=n_cells)
    residual_params = overrides(model_file=str(model))
    two = [
        EkfNode(context=ctx, namespace="two", parameter_overrides=ekf_params),
        ResidualNode(context=ctx, namespace="two", parameter_overrides=residual_params),
    ]
    one = estimator_node.compose(
        lambda: EkfNode(context=ctx, namespace="one", parameter_overrides=ekf_params),
        lambda: estimator_node.InProcessResidualNode(
            context=ctx, namespace="one", parameter_overrides=residual_params
        ),
    )
    feed = Feed(ctx, ["one", "two"])
    for node in [*one, *two]:
        feed.executor.add_node(node)
    assert one[1].subscription is None  # the residual stage takes the EKF output in memory only
    assert spin_until(
        feed.executor,
        lambda: (
            all(pub.get_subscription_count() == 1 for pub in feed.pubs.values())
            and two[0].output_pub.get_subscription_count() == 2  # the residual node and the feed
            and one[0].output_pub.get_subscription_count() == 1  # the feed only
            and all(node.state_pub.get_subscription_count() == 1 for node in (one[1], two[1]))
        ),
    )
    spin_until(feed.executor, lambda: False, timeout_s=0.5)  # let every writer match its readers
    msgs = nasa_measurements(n_cells, last_cycle=2)
    feed.send(msgs)

    assert_same_messages(feed, "one", "two", len(msgs))
    cells = [
        messages.table_from_msg(m, messages.CELL_SOC_COLUMNS) for m in feed.messages("one", topics.CELL_SOC)
    ]
    correction = np.array([c["correction"] for c in cells])
    assert correction.shape == (len(msgs), n_cells)
    assert np.max(np.abs(correction)) > 1e-3  # the residual really corrects, not only the EKF SOC
    pct = {ns: np.array([m.percentage for m in feed.messages(ns, topics.STATE)]) for ns in ("one", "two")}
    assert np.array_equal(pct["one"], pct["two"])  # bit-equal SOC percentages
    stamps = [messages.stamp_to_ns(m.header.stamp) for m in feed.messages("one", topics.STATE)]
    assert stamps == [messages.stamp_to_ns(m.header.stamp) for m in msgs]
    for node in [*one, *two]:
        feed.executor.remove_node(node)
        node.destroy_node()
    feed.close()


def test_params_file_sections_reach_both_nodes(ros_domain):
    """``/**/ekf_node`` and ``/**/residual_node`` of the shipped file apply in a namespace."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(PARAMS)])
    try:
        nodes = estimator_node.make_nodes(context=ctx, namespace="pack2")
        assert [n.get_fully_qualified_name() for n in nodes] == ["/pack2/ekf_node", "/pack2/residual_node"]
        for node in nodes:
            expected = node_parameters(PARAMS, node.get_name(), "/pack2")
            assert expected, node.get_name()
            assert {name: node.get_parameter(name).value for name in expected} == expected
        for node in reversed(nodes):
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def _main_error(main, ros_args: list[str], capsys) -> tuple[int, str]:
    code = main(["--ros-args", *ros_args])
    return code, capsys.readouterr().err


@pytest.fixture
def own_domain(ros_domain, monkeypatch):
    """``main()`` initialises the default context: keep it on this test's domain."""
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_domain))
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize("problem", ["missing_cell", "corrupt_qr", "mismatched_qr", "bad_pack", "bad_value"])
def test_a_bad_file_stops_it_with_the_ekf_nodes_one_line(own_domain, tmp_path, capsys, problem):
    from dosoc_ros.ros import ekf_node

    bad = tmp_path / "bad.yaml"
    args = {
        "missing_cell": ["-p", f"cell_file:={tmp_path / 'no_such_cell.yaml'}"],
        "corrupt_qr": ["-p", f"qr_file:={bad}"],
        "mismatched_qr": ["-p", "cell_file:=params/synthetic/cell.yaml"],
        "bad_pack": ["-p", f"pack_file:={bad}"],
        "bad_value": ["-p", "reinit_gap_s:=-1.0"],
    }[problem]
    bad.write_text("theta: [1, 2\n" if problem == "corrupt_qr" else "cells:\n  - {soh: high}\n")
    code, err = _main_error(estimator_node.main, args, capsys)
    ekf_code, ekf_err = _main_error(ekf_node.main, args, capsys)
    assert code == ekf_code == 1
    assert err.count("\n") == 1 and err.startswith("estimator_node: error: ")
    assert err.removeprefix("estimator_node: ") == ekf_err.removeprefix("ekf_node: ")


def test_a_bad_model_gives_the_residual_nodes_error_not_a_stop(ros_context, tmp_path):
    model = tmp_path / "residual.pt"
    model.write_bytes(b"PK\x03\x04 not a TorchScript archive")
    params = overrides(model_file=str(model))
    ekf, residual = estimator_node.compose(
        lambda: EkfNode(context=ros_context),
        lambda: estimator_node.InProcessResidualNode(context=ros_context, parameter_overrides=params),
    )
    plain = ResidualNode(context=ros_context, namespace="plain", parameter_overrides=params)
    assert residual.model is None and residual.model_error and residual.model_error == plain.model_error
    assert residual.diagnostic_status().message == plain.diagnostic_status().message
    for node in (plain, residual, ekf):
        node.destroy_node()


def _start(module: str, domain: int, *ros_args: str) -> subprocess.Popen:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            f"dosoc_ros.ros.{module}",
            "--ros-args",
            "--params-file",
            str(PARAMS),
            *ros_args,
        ],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _stop(proc: subprocess.Popen) -> tuple[int, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return proc.returncode, out


@pytest.mark.slow
def test_the_executable_matches_the_two_executables_and_saves_on_sigint(ros_context, ros_domain, tmp_path):
    """estimator_node and ekf_node + residual_node as processes, the shipped NASA params file."""
    states = {ns: tmp_path / f"{ns}_state.yaml" for ns in ("one", "two")}
    procs = {
        "estimator_node": _start(
            "estimator_node", ros_domain, "-r", "__ns:=/one", "-p", f"state_file:={states['one']}"
        ),
        "ekf_node": _start("ekf_node", ros_domain, "-r", "__ns:=/two", "-p", f"state_file:={states['two']}"),
        "residual_node": _start("residual_node", ros_domain, "-r", "__ns:=/two"),
    }
    feed = Feed(ros_context, ["one", "two"])
    try:
        assert spin_until(
            feed.executor,
            lambda: (
                all(pub.get_subscription_count() == 1 for pub in feed.pubs.values())
                and feed.node.count_subscribers(f"/two/{topics.EKF_OUTPUT}") == 2
                and feed.node.count_subscribers(f"/one/{topics.EKF_OUTPUT}") == 1  # the feed only
                and all(feed.node.count_publishers(f"/{ns}/{topics.STATE}") == 1 for ns in ("one", "two"))
            ),
            timeout_s=60,
        ), "the processes did not come up"
        spin_until(feed.executor, lambda: False, timeout_s=1.0)  # let every writer match its readers
        msgs = nasa_measurements(1, last_cycle=2)
        feed.send(msgs)
    finally:
        results = {name: _stop(proc) for name, proc in procs.items()}
    for name, (code, out) in results.items():
        assert code == 0, f"{name} exited {code}:\n{out}"
    assert_same_messages(feed, "one", "two", len(msgs))
    assert feed.messages("one", topics.STATE)[0].header.frame_id == "battery"  # /**/residual_node applied
    assert "(in process, from the EKF node): model params/nasa/residual.pt" in results["estimator_node"][1]
    saved = {ns: yaml.safe_load(path.read_text()) for ns, path in states.items()}  # written on SIGINT
    assert saved["one"] == saved["two"] and saved["one"]["record_index"] == [1]
    feed.close()


def test_lifecycle_variant_hands_over_only_while_the_residual_node_is_active(ros_context):
    ekf, residual = estimator_lifecycle_node.make_nodes(context=ros_context)
    feed = Feed(ros_context, [""])
    for node in (ekf, residual):
        feed.executor.add_node(node)
    ekf_lc = Lifecycle(feed.node, feed.executor, "/ekf_node")
    residual_lc = Lifecycle(feed.node, feed.executor, "/residual_node")
    msgs = nasa_measurements(1, last_cycle=1)

    assert ekf_lc.set(Transition.TRANSITION_CONFIGURE) and ekf_lc.set(Transition.TRANSITION_ACTIVATE)
    assert residual_lc.set(Transition.TRANSITION_CONFIGURE)  # inactive: takes nothing
    assert spin_until(
        feed.executor,
        lambda: feed.pubs[""].get_subscription_count() == 1 and ekf.output_pub.get_subscription_count() == 1,
    )
    spin_until(feed.executor, lambda: False, timeout_s=0.5)
    for msg in msgs[:5]:
        feed.pubs[""].publish(msg)
    assert spin_until(feed.executor, lambda: feed.count("", topics.EKF_OUTPUT) == 5)
    feed.executor.spin_once(timeout_sec=0.3)
    assert feed.count("") == 0 and residual.counters.received == 0

    assert residual_lc.set(Transition.TRANSITION_ACTIVATE)
    assert residual.subscription is None  # in memory, still
    spin_until(feed.executor, lambda: residual.state_pub.get_subscription_count() == 1)
    for msg in msgs[5:10]:
        feed.pubs[""].publish(msg)
    assert spin_until(feed.executor, lambda: feed.count("") == 5)

    assert residual_lc.set(Transition.TRANSITION_DEACTIVATE)
    for msg in msgs[10:12]:
        feed.pubs[""].publish(msg)
    assert spin_until(feed.executor, lambda: feed.count("", topics.EKF_OUTPUT) == 12)
    spin_until(feed.executor, lambda: False, timeout_s=0.3)
    assert feed.count("") == 5
    for node in (residual, ekf):
        feed.executor.remove_node(node)
        node.destroy_node()
    feed.close()
