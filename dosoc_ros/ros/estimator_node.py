"""``estimator_node``: ``ekf_node`` and ``residual_node`` in one process, on one executor.

The composition idea of ROS 2 for the lowest latency: the two nodes of the estimator share a
process and a ``SingleThreadedExecutor``, and the residual stage gets each EKF output in
memory, by a direct call from the EKF node's measurement callback
(:meth:`~dosoc_ros.ros.ekf_node.EkfWork.add_output_sink`: the columns of the output's table,
no message built or unpacked), instead of over DDS. Nothing else changes: the nodes are the
classes of the two executables, with the same node names, so the ``/**/ekf_node`` and
``/**/residual_node`` sections of a params file apply as before; the topics are the same,
``battery/ekf/output`` and ``battery/ekf/state`` are still published for other clients when
they have any (the residual node just does not subscribe), and each node publishes its own
``/diagnostics`` status. The residual stage runs before the EKF's topics are published, so
``battery/state`` of a sample leaves before ``battery/ekf/output`` of that sample.

    ros2 run dosoc_ros estimator_node --ros-args --params-file nasa.params.yaml -p state_file:=ekf_state.yaml

A ``-p name:=value`` reaches both nodes, and each takes only the parameters it declares; a
value for one node of a name both declare (``frame_id``, ``diagnostics_period_s``, ...) goes
in its params file section (rcl's ``-p ekf_node:name:=value`` matches ``/ekf_node`` only, not
a node in a namespace). ``-r __node:=...`` would rename both nodes: move the estimator with
``-r __ns:=/pack2`` instead. Exit codes and shutdown are
:func:`~dosoc_ros.ros.node_main.run_node`'s: a bad cell profile, Q/R or pack file stops the
process with the EKF node's one line (``estimator_node: error: ...``, exit 1), a bad residual
model gives the DO-EKF SOC with an ERROR status, as with ``residual_node``; SIGINT and SIGTERM
exit 0 and save the EKF state file.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from rclpy.node import Node

from dosoc_ros.ros.ekf_node import EkfNode
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.residual_node import ResidualNode

#: The nodes this executable runs, by name: their parameters are ekf_node's and residual_node's.
NODE_NAMES = ("ekf_node", "residual_node")


class InProcessResidualNode(ResidualNode):
    """``residual_node`` fed by the EKF node of its process: no ``battery/ekf/output`` subscription."""

    subscribe_ekf_output = False


def compose(make_ekf: Callable[[], Node], make_residual: Callable[[], Node]) -> list[Node]:
    """Build both nodes (an ``EkfWork`` and a ``ResidualWork`` node, plain or lifecycle) and
    connect the EKF output to the residual stage in memory.

    The residual node is built first: it loads no file that stops it, so an EKF node that
    refuses to start (a bad file) leaves only the residual node to destroy, and no state file
    is written by a process that never ran.
    """
    residual = make_residual()
    try:
        ekf = make_ekf()
    except BaseException:
        residual.destroy_node()
        raise
    ekf.add_output_sink(residual.take_ekf_output)
    return [ekf, residual]


def make_nodes(**kwargs) -> list[Node]:
    """The one-process estimator's nodes (``kwargs`` go to both, e.g. ``context``)."""
    return compose(lambda: EkfNode(**kwargs), lambda: InProcessResidualNode(**kwargs))


def main(args: list[str] | None = None) -> int:
    return run_node("estimator_node", make_nodes, args)


if __name__ == "__main__":
    sys.exit(main())
