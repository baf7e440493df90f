"""The core (cell, data, estimation, training, CLI) never imports rclpy."""

from __future__ import annotations

import subprocess
import sys

CORE_MODULES = [
    "dosoc_ros.cell.profile",
    "dosoc_ros.data.synthetic",
    "dosoc_ros.data.nasa",
    "dosoc_ros.data.csv_table",
    "dosoc_ros.estimation.pipeline",
    "dosoc_ros.estimation.features",
    "dosoc_ros.training.optimise_qr",
    "dosoc_ros.training.identify",
    "dosoc_ros.cli",
]


def test_core_imports_no_rclpy():
    code = (
        "import sys\n"
        f"for m in {CORE_MODULES!r}: __import__(m)\n"
        "import dosoc_ros.cli as c; c.build_parser()\n"
        "ros = ('rclpy', 'rosidl_runtime_py', 'sensor_msgs')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ros)\n"
        "assert not bad, bad\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
