"""package.xml: valid format 3, every imported ROS package declared, only rosdep keys that exist, LICENSE."""

from __future__ import annotations

import ast
import hashlib
import sys
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE_XML = REPO / "package.xml"

#: Top-level modules of ROS 2 packages (from rclpy and the message packages, not PyPI) and the
#: package that provides each: an import of one of these needs an exec_depend on it.
ROS_PACKAGES = {
    "rclpy": "rclpy",
    "std_msgs": "std_msgs",
    "sensor_msgs": "sensor_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "builtin_interfaces": "builtin_interfaces",
    "rcl_interfaces": "rcl_interfaces",
    "lifecycle_msgs": "lifecycle_msgs",
    "geometry_msgs": "geometry_msgs",
    "rosgraph_msgs": "rosgraph_msgs",
    "ament_index_python": "ament_index_python",
    "rosidl_runtime_py": "rosidl_runtime_py",
    "rosbag2_py": "rosbag2_py",
    "launch": "launch",
    "launch_ros": "launch_ros",
    "message_filters": "message_filters",
    "diagnostic_updater": "diagnostic_updater",
}
#: Keys that rosdep cannot resolve: never defined in rosdistro's rosdep database, or an
#: end-of-life alias of the key named with it.
BAD_KEYS = {
    "python3-mcap-pip": "not a rosdep key",
    "python3-array-api-compat-pip": "not a rosdep key",
    "python3-pytorch-pip": "end-of-life alias; use python3-torch",
    "python-pytorch-pip": "Python 2 era; use python3-torch",
    "python3-pytorch": "not a rosdep key; use python3-torch",
    "python3-pyyaml": "not a rosdep key; use python3-yaml",
    "python3-pillow": "not a rosdep key; use python3-pil",
    "python3-imaging": "not a rosdep key; use python3-pil",
}
DEPEND_TAGS = (
    "depend",
    "build_depend",
    "build_export_depend",
    "buildtool_depend",
    "buildtool_export_depend",
    "exec_depend",
    "test_depend",
    "doc_depend",
)
#: SHA-256 of the Apache License 2.0 text as the Apache Software Foundation publishes it
#: (https://www.apache.org/licenses/LICENSE-2.0.txt).
APACHE_2_0_SHA256 = "cfc7749b96f63bd31c3c42b5c471bf756814053e847c10f3eb003417bc523d30"


@pytest.fixture(scope="module")
def root() -> ET.Element:
    return ET.parse(PACKAGE_XML).getroot()


def _depends(root: ET.Element, *tags: str) -> list[str]:
    return [e.text.strip() for tag in tags for e in root.iter(tag)]


def _imported_top_level_modules() -> dict[str, set[str]]:
    """Top-level module of every import under dosoc_ros/ and in launch/ -> the files importing it."""
    found: dict[str, set[str]] = {}
    for path in sorted([*(REPO / "dosoc_ros").rglob("*.py"), *(REPO / "launch").glob("*.py")]):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return found


def test_package_xml_is_format_3_and_valid():
    catkin_pkg = pytest.importorskip("catkin_pkg.package", reason="catkin_pkg comes with colcon")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # catkin_pkg only warns about what colcon then ignores
        package = catkin_pkg.parse_package(str(PACKAGE_XML))
        package.validate()
    assert package.package_format == 3 and package.name == "dosoc_ros"
    assert package.get_build_type() == "ament_python"


def test_format_3_elements_by_hand(root):
    assert root.tag == "package" and root.get("format") == "3"
    for tag in ("name", "version", "description", "maintainer", "license"):
        assert root.find(tag) is not None and root.find(tag).text.strip(), tag
    assert "@" in root.find("maintainer").get("email", "")
    assert root.find("export/build_type").text == "ament_python"


def test_every_imported_ros_package_is_an_exec_depend(root):
    declared = set(_depends(root, "exec_depend", "depend"))
    imported = _imported_top_level_modules()
    missing = {
        ROS_PACKAGES[module]: sorted(files)
        for module, files in imported.items()
        if module in ROS_PACKAGES and ROS_PACKAGES[module] not in declared
    }
    assert not missing, f"imported but not declared in package.xml: {missing}"
    assert {"rclpy", "sensor_msgs", "diagnostic_msgs"} <= declared  # the nodes' own imports


def test_no_ros_package_is_declared_that_nothing_imports(root):
    imported = set(_imported_top_level_modules())
    unused = {key for key in _depends(root, "exec_depend", "depend") if key in ROS_PACKAGES.values()} - {
        ROS_PACKAGES[m] for m in imported if m in ROS_PACKAGES
    }
    assert not unused, f"declared but never imported: {sorted(unused)}"


def test_the_ros_import_scan_sees_the_nodes():
    imported = _imported_top_level_modules()
    assert "rclpy" in imported and "sensor_msgs" in imported
    assert "rclpy" not in sys.stdlib_module_names


def test_no_known_bad_rosdep_key(root):
    keys = _depends(root, *DEPEND_TAGS)
    bad = {key: BAD_KEYS[key] for key in keys if key in BAD_KEYS}
    assert not bad, bad
    assert len(keys) == len(set(keys)), "a key is declared twice"


def test_license_file_exists_and_is_the_apache_2_0_text(root):
    (license_element,) = root.findall("license")
    assert license_element.text.strip() == "Apache-2.0"
    license_file = REPO / license_element.get("file", "LICENSE")
    assert license_file == REPO / "LICENSE" and license_file.is_file()
    text = license_file.read_bytes()
    assert b"Apache License\n                           Version 2.0, January 2004" in text
    assert hashlib.sha256(text).hexdigest() == APACHE_2_0_SHA256
