"""The Foxglove layout (docs/foxglove/dosoc_ros.layout.json, issue 10 item 11) is valid JSON, is what
scripts/foxglove_layout.py writes, and names only topics the nodes publish and fields those
topics' messages have; its user scripts label the per-cell tables by the columns the nodes use.

Topics are checked against the nodes' own publisher calls (read from their source), fields
against the ROS message definitions, and the scripts' column fields against
``dosoc_ros.ros.messages``; the scripts' mapping by label is run here in Python on real messages.
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import REPO
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float64MultiArray

from dosoc_ros.ros import messages, topics
from dosoc_ros.ros.bringup import ESTIMATORS, THETA0_NAMESPACE

pytestmark = pytest.mark.ros
LAYOUT = REPO / "docs" / "foxglove" / "dosoc_ros.layout.json"
MESSAGE_TYPES = {
    "BatteryState": BatteryState,
    "Float64MultiArray": Float64MultiArray,
    "DiagnosticArray": DiagnosticArray,
}
#: The per-cell tables: topic -> the columns its publisher labels.
TABLES = {f"/{topics.EKF_OUTPUT}": messages.EKF_COLUMNS, f"/{topics.CELL_SOC}": messages.CELL_SOC_COLUMNS}


@pytest.fixture(scope="module")
def layout() -> dict:
    return json.loads(LAYOUT.read_text())


def published() -> dict[str, type]:
    """Every topic a node publishes (from its ``create_publisher``/``make_publisher`` calls), as
    an absolute name in the root namespace and, for the EKF, in the bringup's theta0 namespace."""
    call = re.compile(r"(?:create_publisher|make_publisher)\(\s*(?:\w+\.)?(\w+),\s*topics\.([A-Z_]+)")
    found: dict[str, type] = {}
    for source in (REPO / "dosoc_ros" / "ros").glob("*.py"):
        for type_name, constant in call.findall(source.read_text()):
            name = getattr(topics, constant)
            found[name if name.startswith("/") else f"/{name}"] = MESSAGE_TYPES[type_name]
    found[f"{THETA0_NAMESPACE}/{topics.EKF_STATE}"] = BatteryState
    return found


def scripts(layout: dict) -> dict[str, dict]:
    """Each user script's output topic -> its input topic and the fields its ``Cell`` type declares."""
    out = {}
    for node in layout["userNodes"].values():
        src = node["sourceCode"]
        (inputs,) = re.findall(r"export const inputs = \[(.*?)\];", src)
        (output,) = re.findall(r'export const output = "(.*?)";', src)
        (cell_type,) = re.findall(r"type Cell = \{(.*?)\};", src, flags=re.S)
        fields = re.findall(r"(\w+): number;", cell_type)
        out[output] = {"inputs": json.loads(f"[{inputs}]"), "fields": fields}
    return out


def panel_topics_and_paths(layout: dict) -> list[tuple[str, str]]:
    """``(panel id, message path)`` of every path or topic a panel names."""
    found = []
    for panel, config in layout["configById"].items():
        found += [(panel, p["value"]) for p in config.get("paths", [])]
        if "topicToRender" in config:
            found.append((panel, config["topicToRender"]))
    return found


def split_path(path: str, known: set[str]) -> tuple[str, list[str]]:
    """A message path's topic (the longest known topic it starts with) and its field names."""
    topic = max((t for t in known if path == t or path.startswith(t + ".")), key=len, default=None)
    assert topic is not None, f"{path}: not a topic the nodes publish or a script writes"
    rest = path[len(topic) :]
    rest = re.sub(r"\[[^\]]*\]|\{[^}]*\}", "", rest)
    return topic, [f for f in rest.split(".") if f]


def test_the_layout_is_valid_json_with_the_parts_foxglove_reads(layout):
    assert {"configById", "layout", "userNodes", "globalVariables"} <= set(layout)

    def leaves(node) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(layout["configById"])


def test_the_layout_is_what_the_script_writes(layout):
    spec = importlib.util.spec_from_file_location("foxglove_layout", REPO / "scripts" / "foxglove_layout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert LAYOUT.read_text() == module.layout_text(), "run scripts/foxglove_layout.py"


def test_every_topic_and_field_is_one_the_nodes_publish(layout):
    topics_published = published()
    script_outputs = scripts(layout)
    known = set(topics_published) | set(script_outputs)
    for panel, path in panel_topics_and_paths(layout):
        topic, fields = split_path(path, known)
        if topic in script_outputs:
            assert fields[0] == "cells", path
            assert fields[1] in script_outputs[topic]["fields"], path
        elif fields:
            assert fields[0] in topics_published[topic].get_fields_and_field_types(), path
        else:
            assert panel.startswith("Diagnostic") and topics_published[topic] is DiagnosticArray, path


def test_every_estimator_of_the_bringup_is_plotted(layout):
    plotted = {p["value"] for c in layout["configById"].values() for p in c.get("paths", [])}
    assert {f"{t}.percentage" for t in ESTIMATORS.values()} <= plotted


def test_the_scripts_read_the_tables_the_nodes_label_and_declare_their_columns(layout):
    topics_published = published()
    for output, script in scripts(layout).items():
        assert output.startswith("/studio_script/")
        (source,) = script["inputs"]
        assert topics_published[source] is Float64MultiArray
        assert script["fields"] == ["cell", *TABLES[source]]


def test_variables_in_paths_are_defined(layout):
    used = {v for _, path in panel_topics_and_paths(layout) for v in re.findall(r"\$(\w+)", path)}
    assert used <= set(layout["globalVariables"])


@pytest.mark.parametrize("topic", list(TABLES))
def test_the_tables_carry_the_labels_the_scripts_map_by_name(topic):
    """What the scripts do, in Python, on the nodes' own messages: ``dim[0]`` is ``cell``, the
    columns are ``dim[1].label`` split at commas, and row i, column j is ``data[offset + i*size + j]``."""
    names = TABLES[topic]
    columns = {name: np.array([10.0 * j, 10.0 * j + 1.0, 10.0 * j + 2.0]) for j, name in enumerate(names)}
    msg = messages.table_msg(columns, names)
    dim = msg.layout.dim
    assert dim[0].label == "cell" and dim[0].size == 3
    labels = dim[1].label.split(",")
    assert tuple(labels) == names
    for cell in range(dim[0].size):
        row = {
            name: msg.data[msg.layout.data_offset + cell * dim[1].size + j] for j, name in enumerate(labels)
        }
        assert row == {name: columns[name][cell] for name in names}


def test_the_layout_is_installed_in_the_package_share():
    import distutils.core  # setuptools' copy (imported first): run_setup reads setup() without running it

    import setuptools  # noqa: F401

    dist = distutils.core.run_setup(str(REPO / "setup.py"), stop_after="init")
    installed = {f"{folder}/{Path(f).name}": f for folder, files in dist.data_files for f in files}
    assert installed["share/dosoc_ros/foxglove/dosoc_ros.layout.json"] == str(LAYOUT.relative_to(REPO))
