"""A private ROS domain id, so concurrent test runs and benchmarks never see each other's topics.

The id is taken by locking ``<tmp>/dosoc_ros_domains/<id>.lock`` (released when the block ends
or the process dies). The ROS tests and ``dosoc bench`` both use it. No rclpy import.

Ids are handed out least recently used first. A participant that was killed (or has not yet
announced its exit) stays in DDS discovery until its lease expires, so a domain reused at once
can show the last user's publishers to the next; cycling through every free id first keeps
that from happening.
"""

from __future__ import annotations

import fcntl
import os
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
    for domain in sorted(DOMAIN_IDS, key=lambda d: _last_taken_ns(folder / f"{d}.lock")):
        lock = folder / f"{domain}.lock"
        handle = lock.open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        os.utime(lock)
        try:
            yield domain
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
            handle.close()
        return
    raise RuntimeError(f"all ROS domain ids {DOMAIN_IDS.start}-{DOMAIN_IDS.stop - 1} are taken")


def _last_taken_ns(lock: Path) -> int:
    """When the id was last taken (its lock file's mtime); 0 if never."""
    try:
        return lock.stat().st_mtime_ns
    except FileNotFoundError:
        return 0
