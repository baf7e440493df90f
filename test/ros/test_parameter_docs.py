"""README's node parameter tables list exactly the parameters each node declares, with its defaults.

The tables are generated from the nodes' ``ParamSpec`` lists (``python test/ros/parameter_docs.py``
rewrites them), so README never drifts from what ``ros2 param describe`` shows.
"""

from __future__ import annotations

import re

import pytest
from parameter_docs import NODES, README, default_text, readme_table, table


@pytest.mark.parametrize("node", sorted(NODES))
def test_readme_table_lists_the_declared_parameters_and_defaults(node):
    shown = readme_table(README.read_text(), node)
    rows = dict(re.findall(r"^\| `([a-z_0-9]+)` \| (.*?) \|", shown, re.MULTILINE))
    assert rows == {s.name: default_text(s) for s in NODES[node]}, (
        f"README's {node} table is out of date: run python test/ros/parameter_docs.py"
    )


@pytest.mark.parametrize("node", sorted(NODES))
def test_readme_table_is_the_generated_one(node):
    assert readme_table(README.read_text(), node) == table(NODES[node]), (
        f"README's {node} table is out of date: run python test/ros/parameter_docs.py"
    )
