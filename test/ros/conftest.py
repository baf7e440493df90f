"""Fixtures for tests that run real rclpy over real DDS: a ROS domain of their own, loopback only.

A domain id is taken with :func:`dosoc_ros.ros_domain.private_domain` (a lock file per id), so
tests in parallel pytest workers, other test runs and benchmarks on the same machine never share
a domain and never see each other's topics.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from dosoc_ros.ros_domain import private_domain

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "dosoc_ros_logs"))
rclpy = pytest.importorskip("rclpy")


@pytest.fixture
def ros_domain() -> int:
    """A ROS domain id no other running test (or bench) holds."""
    try:
        with private_domain() as domain:
            yield domain
    except RuntimeError as exc:
        pytest.fail(str(exc))


@pytest.fixture
def ros_context(ros_domain):
    """An initialised rclpy context on the test's own domain, shut down afterwards."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)
