"""Params files reach nodes in a namespace, and the project's reader matches sections as rcl does.

The oracle is rclpy itself: a node started with ``--ros-args --params-file FILE`` in its
context's arguments gets exactly the overrides the reader computes for its fully qualified name.
"""

from __future__ import annotations

import pytest
import rclpy
from node_helpers import REPO, node_parameters
from rclpy.node import Node

from dosoc_ros.files import FileFormatError
from dosoc_ros.ros.ekf_node import EkfNode

SHIPPED = ["nasa.params.yaml", "synthetic.params.yaml"]
NODES = ["cell_sim_node", "ekf_node", "residual_node"]
#: Parameters every rclpy node declares itself.
ROS_OWN = {"use_sim_time", "start_type_description_service"}

FORMS = {
    "bare": "ekf_node:\n  ros__parameters:\n    x: 1\n",
    "root": "/ekf_node:\n  ros__parameters:\n    x: 1\n",
    "namespaced": "/pack2/ekf_node:\n  ros__parameters:\n    x: 1\n",
    "nested": "pack2:\n  ekf_node:\n    ros__parameters:\n      x: 1\n",
    "any_namespace": "/**/ekf_node:\n  ros__parameters:\n    x: 1\n",
    "every_node": "/**:\n  ros__parameters:\n    x: 1\n",
    "one_token": "/*/ekf_node:\n  ros__parameters:\n    x: 1\n",
    "one_token_each": "/*/*:\n  ros__parameters:\n    x: 1\n",
    "inner_any": "/**/pack2/ekf_node:\n  ros__parameters:\n    x: 1\n",
    "nested_any": "/**:\n  ekf_node:\n    ros__parameters:\n      x: 1\n",
    "later_wins": "/**:\n  ros__parameters:\n    x: 1\n/**/ekf_node:\n  ros__parameters:\n    x: 2\n",
    "later_wins_back": "/**/ekf_node:\n  ros__parameters:\n    x: 2\n/**:\n  ros__parameters:\n    x: 1\n",
    "exact_then_any": (
        "/pack2/ekf_node:\n  ros__parameters:\n    x: 3\n/**/ekf_node:\n  ros__parameters:\n    x: 2\n"
    ),
}


def _ros_overrides(ros_domain: int, params_path, name: str, namespace: str) -> dict:
    """What rclpy gives a node ``namespace``/``name`` from ``params_path`` in its context's args."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(params_path)])
    try:
        node = Node(
            name,
            namespace=namespace,
            context=ctx,
            automatically_declare_parameters_from_overrides=True,
        )
        values = {k: p.value for k, p in node.get_parameters_by_prefix("").items() if k not in ROS_OWN}
        node.destroy_node()
        return values
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("params_file", SHIPPED)
def test_shipped_files_reach_namespaced_nodes(ros_domain, params_file):
    path = REPO / "params" / "ros" / params_file
    for name in NODES:
        expected = node_parameters(path, name, "pack2")
        assert expected, f"{params_file} gives /pack2/{name} nothing"
        assert _ros_overrides(ros_domain, path, name, "pack2") == expected, name
        assert node_parameters(path, name) == expected


def test_namespaced_ekf_node_runs_on_the_file_values(ros_domain):
    path = REPO / "params" / "ros" / "synthetic.params.yaml"
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(path)])
    try:
        node = EkfNode(context=ctx, namespace="pack2")
        assert node.get_fully_qualified_name() == "/pack2/ekf_node"
        assert node.params["voltage_margin_v"] == 1.0  # the node's default is 1.6
        assert node.params["soh"] == 0.9
        assert node.params["cell_file"] == "params/synthetic/cell.yaml"
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("form", sorted(FORMS))
def test_reader_matches_rcl(ros_domain, tmp_path, form):
    path = tmp_path / f"{form}.yaml"
    path.write_text(FORMS[form])
    for namespace in ("", "pack2", "site/pack2"):
        ours = node_parameters(path, "ekf_node", namespace)
        assert ours == _ros_overrides(ros_domain, path, "ekf_node", namespace), (form, namespace)


@pytest.mark.parametrize("key", ["/**/ekf_*", "/pack2/*_node", "/**/ekf_nod?"])
def test_reader_refuses_what_rcl_refuses(ros_domain, tmp_path, key):
    path = tmp_path / "partial.yaml"
    path.write_text(f"{key}:\n  ros__parameters:\n    x: 1\n")
    with pytest.raises(FileFormatError, match="name token"):
        node_parameters(path, "ekf_node")
    ctx = rclpy.context.Context()
    with pytest.raises(Exception, match="node name"):
        rclpy.init(context=ctx, domain_id=ros_domain, args=["--ros-args", "--params-file", str(path)])
    rclpy.try_shutdown(context=ctx)
