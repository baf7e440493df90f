"""``ekf_lifecycle_node``: ``ekf_node`` as a managed (lifecycle) node, driven by ``lifecycle_msgs``.

Same node name, parameters, topics and diagnostics as ``ekf_node``
(:class:`~dosoc_ros.ros.ekf_node.EkfWork`); it starts unconfigured and does its work one
transition at a time (:mod:`dosoc_ros.ros.managed`): configure loads and validates the cell
profile, Q/R and pack files and restores the state file (a bad file fails the transition,
naming it), activate subscribes and starts publishing, deactivate stops and saves the state
file, cleanup destroys the publishers and frees the filter.

    ros2 run dosoc_ros ekf_lifecycle_node
    ros2 lifecycle set /ekf_node configure && ros2 lifecycle set /ekf_node activate
"""

from __future__ import annotations

import sys

from dosoc_ros.ros.ekf_node import PARAMETERS, EkfWork
from dosoc_ros.ros.managed import ManagedNode
from dosoc_ros.ros.node_main import run_node


class EkfLifecycleNode(EkfWork, ManagedNode):
    """The DO-EKF node under the ROS 2 lifecycle state machine."""

    def __init__(self, **kwargs) -> None:
        super().__init__("ekf_node", PARAMETERS, **kwargs)


def main(args: list[str] | None = None) -> int:
    return run_node("ekf_lifecycle_node", EkfLifecycleNode, args)


if __name__ == "__main__":
    sys.exit(main())
