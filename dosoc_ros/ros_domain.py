"""A private ROS domain id, so concurrent test runs and benchmarks never see each other's topics.

The id is taken by locking ``<tmp>/dosoc_ros_domains/<id>.lock`` (released when the block ends
or the process dies). The ROS tests and ``dosoc bench`` both use it. No rclpy import.
"""

from __future__ import annotations

import fcntl
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: Ids to take from (Fast DDS on Linux: ids above 101 can collide with ephemeral ports).
DOMAIN_IDS = range(1, 101)


@contextmanager
def private_domain() -> Iterator[int]:
    """Hold a ROS domain id no other test or bench holds, until the block ends."""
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
    raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are taken")
