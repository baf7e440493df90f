"""The params files under params/ros/ name only declared parameters, with values the nodes accept."""

from __future__ import annotations

import pytest
from node_helpers import REPO, node_parameters

from dosoc_ros.ros.node_parameters import BY_NODE

SPECS = {node: BY_NODE[node] for node in ("cell_sim_node", "ekf_node", "residual_node")}


@pytest.mark.parametrize("params_file", ["nasa.params.yaml", "synthetic.params.yaml"])
@pytest.mark.parametrize("node", sorted(SPECS))
def test_params_file_sections_are_valid(params_file, node):
    values = node_parameters(REPO / "params" / "ros" / params_file, node)
    specs = {s.name: s for s in SPECS[node]}
    assert values, f"{params_file} has no {node} section"
    for name, value in values.items():
        assert name in specs, f"{params_file}: {node} has no parameter {name}"
        spec = specs[name]
        assert type(value) is type(spec.default), f"{params_file}: {node}.{name} has type {type(value)}"
        assert spec.problem(value) is None
        if spec.low is not None:
            assert spec.low <= value <= spec.high, f"{params_file}: {node}.{name}={value} out of range"
