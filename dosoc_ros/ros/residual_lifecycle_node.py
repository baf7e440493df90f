"""``residual_lifecycle_node``: ``residual_node`` as a managed (lifecycle) node.

Same node name, parameters, topics and diagnostics as ``residual_node``
(:class:`~dosoc_ros.ros.residual_node.ResidualWork`), one step per transition
(:mod:`dosoc_ros.ros.managed`): configure loads and checks the TorchScript model, and fails
naming the file when it does not load (the plain node would publish the DO-EKF SOC with an
ERROR status; an empty ``model_file`` configures a node that publishes the DO-EKF SOC);
activate subscribes and starts publishing; deactivate stops and restarts the windows (the
samples in between are missed); cleanup destroys the publishers and frees the model.

    ros2 run dosoc_ros residual_lifecycle_node
    ros2 lifecycle set /residual_node configure && ros2 lifecycle set /residual_node activate
"""

from __future__ import annotations

import sys

from dosoc_ros.ros.managed import ManagedNode
from dosoc_ros.ros.node_main import run_node
from dosoc_ros.ros.residual_node import PARAMETERS, ResidualWork


class ResidualLifecycleNode(ResidualWork, ManagedNode):
    """The residual correction under the ROS 2 lifecycle state machine."""

    refuse_bad_model = True

    def __init__(self, **kwargs) -> None:
        super().__init__("residual_node", PARAMETERS, **kwargs)


def main(args: list[str] | None = None) -> int:
    return run_node("residual_lifecycle_node", ResidualLifecycleNode, args)


if __name__ == "__main__":
    sys.exit(main())
