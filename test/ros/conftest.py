"""Fixtures for tests that run real rclpy over real DDS: a ROS domain of their own, loopback only.

A domain id is taken by locking ``<tmp>/dosoc_ros_domains/<id>.lock`` (released when the test
ends or its process dies), so tests in parallel pytest workers, and in other test runs on the
same machine, never share a domain and never see each other's topics.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "dosoc_ros_logs"))
rclpy = pytest.importorskip("rclpy")

#: Domain ids tests may take (Fast DDS on Linux: ids above 101 can collide with ephemeral ports).
DOMAIN_IDS = range(1, 101)


@pytest.fixture
def ros_domain() -> int:
    """A ROS domain id no other running test holds."""
    folder = Path(tempfile.gettempdir()) / "dosoc_ros_domains"
    folder.mkdir(exist_ok=True)
    for domain in DOMAIN_IDS:
        handle = (folder / f"{domain}.lock").open("w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    pytest.fail(f"all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are taken")


@pytest.fixture
def ros_context(ros_domain):
    """An initialised rclpy context on the test's own domain, shut down afterwards."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    rclpy.try_shutdown(context=ctx)
