"""Read a node's section of a ROS params file without ROS, for the offline tools.

The same file serves ``--ros-args --params-file`` and, through :func:`node_parameters`,
scripts and tools that want the values a node would get (for example the EKF node's
``cell_file`` and ``qr_file``). Sections are keyed by node name or ``/**``; a node-name
section wins over ``/**``, as in rcl.
"""

from __future__ import annotations

from pathlib import Path

from dosoc_ros.files import FileFormatError, load_yaml_mapping

WILDCARD = "/**"


def node_parameters(path: str | Path, node_name: str) -> dict:
    """The ``ros__parameters`` of ``node_name`` (and of ``/**``) in a params file."""
    data = load_yaml_mapping(path, "params file")
    values: dict = {}
    for key in (WILDCARD, node_name, f"/{node_name}"):
        section = data.get(key)
        if section is None:
            continue
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
            raise FileFormatError(f"params file {path}: section {key!r} has no ros__parameters mapping")
        values.update(section["ros__parameters"])
    return values
