"""private_domain: ids held are never shared, and a released id is not handed out again at once."""

from __future__ import annotations

import tempfile

import pytest

from dosoc_ros import ros_domain
from dosoc_ros.ros_domain import private_domain


@pytest.fixture(autouse=True)
def own_lock_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))


def test_held_ids_differ():
    with private_domain() as a, private_domain() as b:
        assert a != b


def test_a_released_id_waits_until_every_other_id_was_used():
    taken = []
    for _ in range(len(ros_domain.DOMAIN_IDS) + 1):
        with private_domain() as domain:
            taken.append(domain)
    assert sorted(taken[:-1]) == list(ros_domain.DOMAIN_IDS)
    assert taken[-1] == taken[0]


def test_all_taken_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(ros_domain, "DOMAIN_IDS", range(1, 2))
    with (
        private_domain(),
        pytest.raises(RuntimeError, match="all ROS domain ids 1-1 are taken"),
        private_domain(),
    ):
        pass
