"""ekf_lifecycle_node and residual_lifecycle_node driven through the lifecycle_msgs services.

A client node calls ``<node>/change_state`` and ``<node>/get_state`` over DDS, as ``ros2
lifecycle set`` does: unconfigured nodes have no publishers, configure loads the files and
creates the (quiet) publishers, activate subscribes so measurements flow to
``battery/state``, deactivate stops the flow and saves the EKF state file, cleanup destroys
the publishers and frees the filter and the model, a second configure restores the state,
shutdown finalizes. A bad file fails configure, naming it. The executable runs as a process.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
import rclpy
import yaml
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from node_helpers import REPO, Collector, overrides, spin_until
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray
from test_ekf_node_faults import nasa_msgs

from dosoc_ros.ros import messages, qos, topics
from dosoc_ros.ros.ekf_lifecycle_node import EkfLifecycleNode
from dosoc_ros.ros.residual_lifecycle_node import ResidualLifecycleNode

pytestmark = pytest.mark.ros
OUTPUT = f"/{topics.EKF_OUTPUT}"
STATE = f"/{topics.STATE}"


class Lifecycle:
    """A client of one node's lifecycle services."""

    def __init__(self, client: rclpy.node.Node, executor, node_name: str) -> None:
        self.executor = executor
        self.change = client.create_client(ChangeState, f"{node_name}/change_state")
        self.get = client.create_client(GetState, f"{node_name}/get_state")

    def _call(self, client, request):
        assert spin_until(self.executor, client.service_is_ready, timeout_s=30)
        future = client.call_async(request)
        assert spin_until(self.executor, future.done, timeout_s=30)
        return future.result()

    @property
    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def set(self, transition_id: int) -> bool:
        """Request a transition; whether it succeeded."""
        return self._call(self.change, ChangeState.Request(transition=Transition(id=transition_id))).success


class Rig:
    """Lifecycle EKF and residual nodes, a measurement source, collectors and lifecycle clients."""

    def __init__(self, ctx, ekf_params: dict, residual_params: dict) -> None:
        self.ekf = EkfLifecycleNode(context=ctx, parameter_overrides=overrides(**ekf_params))
        self.residual = ResidualLifecycleNode(context=ctx, parameter_overrides=overrides(**residual_params))
        self.client = rclpy.create_node("lifecycle_client", context=ctx)
        self.pub = self.client.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
        self.got = Collector(self.client, {topics.EKF_OUTPUT: Float64MultiArray, topics.STATE: BatteryState})
        self.executor = SingleThreadedExecutor(context=ctx)
        for node in (self.ekf, self.residual, self.client):
            self.executor.add_node(node)
        self.ekf_lc = Lifecycle(self.client, self.executor, "/ekf_node")
        self.residual_lc = Lifecycle(self.client, self.executor, "/residual_node")

    def publishers(self, topic: str) -> int:
        return self.client.count_publishers(topic)

    def settle(self, seconds: float = 0.5) -> None:
        spin_until(self.executor, lambda: False, timeout_s=seconds)

    def close(self) -> None:
        for node in (self.ekf, self.residual, self.client):
            self.executor.remove_node(node)
            node.destroy_node()


def test_transitions_through_the_lifecycle_services(ros_context, tmp_path):
    state_file = tmp_path / "ekf_state.yaml"
    rig = Rig(ros_context, {"state_file": str(state_file), "state_save_period_s": 0.0}, {})
    msgs = nasa_msgs(30)
    assert rig.ekf_lc.state == "unconfigured" and rig.residual_lc.state == "unconfigured"
    assert rig.publishers(OUTPUT) == 0 and rig.publishers(STATE) == 0

    # configure: files loaded, publishers created but quiet, nothing subscribed yet
    assert rig.ekf_lc.set(Transition.TRANSITION_CONFIGURE)
    assert rig.residual_lc.set(Transition.TRANSITION_CONFIGURE)
    assert rig.ekf_lc.state == "inactive" and rig.residual_lc.state == "inactive"
    assert rig.ekf.stream is not None and rig.residual.model is not None
    assert spin_until(rig.executor, lambda: rig.publishers(OUTPUT) == 1 and rig.publishers(STATE) == 1)
    assert rig.pub.get_subscription_count() == 0

    # activate: measurements flow through both nodes
    assert rig.ekf_lc.set(Transition.TRANSITION_ACTIVATE)
    assert rig.residual_lc.set(Transition.TRANSITION_ACTIVATE)
    assert rig.ekf_lc.state == "active" and rig.residual_lc.state == "active"
    assert spin_until(
        rig.executor,
        lambda: rig.pub.get_subscription_count() == 1 and rig.ekf.output_pub.get_subscription_count() == 2,
    )
    for msg in msgs[:10]:
        rig.pub.publish(msg)
    assert spin_until(rig.executor, lambda: rig.got.count(topics.STATE) == 10)

    # deactivate: the EKF stops and saves its state file; nothing flows
    assert not state_file.exists()  # state_save_period_s 0: saved only by deactivate and shutdown
    assert rig.ekf_lc.set(Transition.TRANSITION_DEACTIVATE)
    assert rig.ekf_lc.state == "inactive"
    saved = yaml.safe_load(state_file.read_text())
    assert saved["record_index"] == [0] and saved["last_stamp_ns"] == [
        messages.stamp_to_ns(msgs[9].header.stamp)
    ]
    assert spin_until(rig.executor, lambda: rig.pub.get_subscription_count() == 0)
    rig.pub.publish(msgs[10])
    rig.settle()
    assert rig.got.count(topics.EKF_OUTPUT) == 10

    # cleanup: publishers gone, filter and model freed
    assert rig.ekf_lc.set(Transition.TRANSITION_CLEANUP)
    assert rig.residual_lc.set(Transition.TRANSITION_DEACTIVATE)
    assert rig.residual_lc.set(Transition.TRANSITION_CLEANUP)
    assert rig.ekf_lc.state == "unconfigured" and rig.residual_lc.state == "unconfigured"
    assert rig.ekf.stream is None and rig.residual.model is None
    assert spin_until(rig.executor, lambda: rig.publishers(OUTPUT) == 0 and rig.publishers(STATE) == 0)

    # configure again: the state file is restored, and the record goes on where it stopped
    assert rig.ekf_lc.set(Transition.TRANSITION_CONFIGURE)
    assert rig.ekf.state_note.startswith(f"restored from {state_file}")
    assert rig.ekf_lc.set(Transition.TRANSITION_ACTIVATE)
    assert spin_until(rig.executor, lambda: rig.pub.get_subscription_count() == 1)
    assert spin_until(rig.executor, lambda: rig.ekf.output_pub.get_subscription_count() == 1)
    for msg in msgs[11:15]:
        rig.pub.publish(msg)
    assert spin_until(rig.executor, lambda: rig.got.count(topics.EKF_OUTPUT) == 14)
    resumed = messages.ekf_output_from_msg(rig.got.messages[topics.EKF_OUTPUT][10])
    assert resumed["record_index"][0] == 0 and resumed["dt_s"][0] > 0  # not a new record

    # shutdown from active: finalized, state saved
    assert rig.ekf_lc.set(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert rig.ekf_lc.state == "finalized"
    assert yaml.safe_load(state_file.read_text())["last_stamp_ns"] == [
        messages.stamp_to_ns(msgs[14].header.stamp)
    ]
    rig.close()


def test_configure_fails_naming_a_bad_file(ros_context, tmp_path):
    model = tmp_path / "residual.pt"
    model.write_bytes(b"PK\x03\x04 not a TorchScript archive")
    missing = tmp_path / "no_such_cell.yaml"
    rig = Rig(ros_context, {"cell_file": str(missing)}, {"model_file": str(model)})
    assert not rig.ekf_lc.set(Transition.TRANSITION_CONFIGURE)
    assert not rig.residual_lc.set(Transition.TRANSITION_CONFIGURE)
    assert rig.ekf_lc.state == "unconfigured" and rig.residual_lc.state == "unconfigured"
    assert str(missing) in rig.ekf.configure_error
    assert str(model) in rig.residual.configure_error
    assert rig.publishers(OUTPUT) == 0 and rig.publishers(STATE) == 0
    rig.close()


def test_the_executable_is_driven_over_dds_and_saves_on_sigint(ros_context, ros_domain, tmp_path):
    state_file = tmp_path / "ekf_state.yaml"
    env = {**os.environ, "ROS_DOMAIN_ID": str(ros_domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    params = REPO / "params/ros/nasa.params.yaml"
    proc = subprocess.Popen(
        [sys.executable, "-m", "dosoc_ros.ros.ekf_lifecycle_node", "--ros-args", "--params-file", str(params),
         "-p", f"state_file:={state_file}"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    client = rclpy.create_node("lifecycle_client", context=ros_context)
    pub = client.create_publisher(BatteryState, topics.MEASUREMENT, qos.stream_qos())
    got = Collector(client, {topics.EKF_OUTPUT: Float64MultiArray})
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(client)
    try:
        lifecycle = Lifecycle(client, executor, "/ekf_node")
        assert lifecycle.state == "unconfigured"
        assert lifecycle.set(Transition.TRANSITION_CONFIGURE) and lifecycle.set(
            Transition.TRANSITION_ACTIVATE
        )
        assert spin_until(
            executor,
            lambda: pub.get_subscription_count() == 1 and client.count_publishers(OUTPUT) == 1,
            timeout_s=20,
        )
        spin_until(executor, lambda: False, timeout_s=0.5)  # the output publisher matches the collector
        for msg in nasa_msgs(5):
            pub.publish(msg)
        assert spin_until(executor, lambda: got.count(topics.EKF_OUTPUT) == 5, timeout_s=20)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
        executor.remove_node(client)
        client.destroy_node()
    assert proc.returncode == 0, out
    assert yaml.safe_load(state_file.read_text())["record_index"] == [0]
