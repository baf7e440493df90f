"""Two packs side by side, each a pipeline of ``pipeline.launch.py`` in its own namespace.

    ros2 launch dosoc_ros multi_pack.launch.py
    ros2 launch dosoc_ros multi_pack.launch.py record:=true

``/pack1``: the NASA B0005 cell replayed at 1000x (``params/ros/nasa.params.yaml``).
``/pack2``: a simulated 4-cell series string of the synthetic cell, each cell with its own
sensor noise (``params/ros/synthetic.params.yaml``). Their topics and ``/diagnostics``
statuses stay apart by namespace; add a pack by adding one more include. With
``record:=true`` each pack is recorded to ``<bag_prefix>_<pack>`` (refused if it exists).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

PACKAGE = "dosoc_ros"


def pack(namespace: str, params_file: str, n_cells: int) -> IncludeLaunchDescription:
    """One pipeline in ``namespace`` with a shipped params file and its pack size."""
    return IncludeLaunchDescription(
        PythonLaunchDescriptionSource(
            PathJoinSubstitution([FindPackageShare(PACKAGE), "launch", "pipeline.launch.py"])
        ),
        launch_arguments={
            "namespace": namespace,
            "params_file": PathJoinSubstitution([FindPackageShare(PACKAGE), "params", "ros", params_file]),
            "n_cells": str(n_cells),
            "record": LaunchConfiguration("record"),
            "bag_output": [LaunchConfiguration("bag_prefix"), f"_{namespace}"],
        }.items(),
    )


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument("record", default_value="false", description="record each pack to a bag"),
            DeclareLaunchArgument("bag_prefix", default_value="multi_pack", description="bag folder prefix"),
            pack("pack1", "nasa.params.yaml", 1),
            pack("pack2", "synthetic.params.yaml", 4),
        ]
    )
