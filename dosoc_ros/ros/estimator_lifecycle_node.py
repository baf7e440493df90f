"""``estimator_lifecycle_node``: the one-process estimator with both nodes as lifecycle nodes.

``ekf_lifecycle_node`` and ``residual_lifecycle_node`` in one process on one executor, the
EKF output handed to the residual stage in memory as in ``estimator_node``
(:mod:`dosoc_ros.ros.estimator_node`). Each node keeps its own lifecycle services and is
driven on its own, as in two processes (``ros2 lifecycle set /ekf_node configure``, or a
lifecycle manager given both names); the residual stage takes EKF outputs only while it is
active. Both start unconfigured.

    ros2 run dosoc_ros estimator_lifecycle_node --ros-args --params-file nasa.params.yaml
    ros2 lifecycle set /residual_node configure && ros2 lifecycle set /residual_node activate
    ros2 lifecycle set /ekf_node configure && ros2 lifecycle set /ekf_node activate
"""

from __future__ import annotations

import sys

from rclpy.node import Node

from dosoc_ros.ros.ekf_lifecycle_node import EkfLifecycleNode
from dosoc_ros.ros.estimator_node import compose
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.residual_lifecycle_node import ResidualLifecycleNode


class InProcessResidualLifecycleNode(ResidualLifecycleNode):
    """``residual_lifecycle_node`` fed by the EKF node of its process (no subscription)."""

    subscribe_ekf_output = False


def make_nodes(**kwargs) -> list[Node]:
    """Both lifecycle nodes, unconfigured, the EKF output connected in memory."""
    return compose(lambda: EkfLifecycleNode(**kwargs), lambda: InProcessResidualLifecycleNode(**kwargs))


def main(args: list[str] | None = None) -> int:
    return run_node("estimator_lifecycle_node", make_nodes, args)


if __name__ == "__main__":
    sys.exit(main())
