"""ament_python package definition of dosoc_ros (also installable with plain pip)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "dosoc_ros"
HERE = Path(__file__).parent


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries installing ``folder`` under ``share/dosoc_ros/folder``."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(str(Path("share", PACKAGE, rel.parent)), []).append(str(rel))
    return sorted(entries.items())


NODES = {
    # Filled in as the ROS nodes land: "name": "module:function".
    "cell_sim_node": "dosoc_ros.ros.cell_sim_node:main",
    "ekf_node": "dosoc_ros.ros.ekf_node:main",
    "residual_node": "dosoc_ros.ros.residual_node:main",
    "ekf_lifecycle_node": "dosoc_ros.ros.ekf_lifecycle_node:main",
    "residual_lifecycle_node": "dosoc_ros.ros.residual_lifecycle_node:main",
    "estimator_node": "dosoc_ros.ros.estimator_node:main",
    "estimator_lifecycle_node": "dosoc_ros.ros.estimator_lifecycle_node:main",
    "recorder_node": "dosoc_ros.ros.recorder_node:main",
    "bag_player_node": "dosoc_ros.ros.bag_player_node:main",
    "bringup": "dosoc_ros.ros.bringup:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={
        "dosoc_ros.data": [
            "nasa_pcoe/*.csv.gz",
            "nasa_pcoe/*.csv",
            "nasa_pcoe/*.md",
            "panasonic_18650pf/*.csv.gz",
            "panasonic_18650pf/*.csv",
            "panasonic_18650pf/*.md",
        ]
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "README.md", "LICENSE"]),
        *tree("params"),
        *tree("bags"),
        *tree("launch"),
        (f"share/{PACKAGE}/foxglove", ["docs/foxglove/dosoc_ros.layout.json"]),
    ],
    python_requires=">=3.11",
    install_requires=[
        "numpy",
        "scipy",
        "pyyaml",
        "matplotlib",
        "tqdm",
        "mcap",
        "mcap-ros2-support",
        "zstandard",
        "rosbags",
        "array-api-compat",
    ],
    extras_require={
        "torch": ["torch==2.13.0"],
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        "test": [
            "pytest>=8",
            "pytest-xdist>=3.5",
            "pytest-timeout>=2.3",
            "ruff==0.17.7",
            "import-linter>=2.1",
        ],
    },
    zip_safe=False,
    maintainer="dosoc_ros maintainers",
    maintainer_email="maintainers@dosoc-ros.org",
    description="DO-EKFRes state-of-charge estimation: data-optimised EKF plus BiLSTM residual, ROS 2 nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "dosoc = dosoc_ros.cli:main",
            *(f"{name} = {target}" for name, target in NODES.items()),
        ],
    },
)
