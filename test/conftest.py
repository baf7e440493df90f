"""Shared fixtures: small data sets built once per session."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def synthetic_split():
    from dosoc_ros.data.synthetic import make_split

    return make_split()
