"""The cell simulator's source from its settings, without ROS: NASA replay or a synthetic pack."""

from __future__ import annotations

import pytest

from dosoc_ros.data import nasa
from dosoc_ros.data.simulation import NasaSource, SyntheticSource
from dosoc_ros.data.simulation_setup import design_capacity_ah, make_source

SETTINGS = {
    "source": "synthetic",
    "record_gap_s": 3600.0,
    "nasa_cell": "B0005",
    "first_cycle": 1,
    "last_cycle": 2,
    "cell_file": "params/synthetic/cell_reference.yaml",
    "current_source": "drive_cycle",
    "current_file": "",
    "sample_period_s": 1.0,
    "soc0": 0.9,
    "soh": 1.0,
    "n_cells": 3,
    "capacity_spread": 0.02,
    "resistance_spread": 0.05,
    "soc0_spread": 0.01,
    "ambient_c": 25.0,
    "soc_floor": 0.05,
    "seed": 447,
    "voltage_noise_v": 0.002,
    "current_noise_a": 0.01,
    "temperature_noise_c": 0.2,
    "voltage_bias_max_v": 0.003,
    "current_bias_max_a": 0.02,
    "temperature_bias_max_c": 0.5,
}


def test_synthetic_settings_give_a_pack_of_the_profile():
    source = make_source(SETTINGS)
    assert isinstance(source, SyntheticSource)
    assert source.take().n_cells == 3
    assert design_capacity_ah(source) == source.profile.capacity_ah


def test_nasa_settings_replay_the_chosen_cycles():
    source = make_source({**SETTINGS, "source": "nasa", "n_cells": 1})
    assert isinstance(source, NasaSource)
    assert len(source.records) == 2
    assert design_capacity_ah(source) == nasa.NOMINAL_CAPACITY_AH


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"source": "nasa"}, "n_cells=3: a NASA replay is one cell"),
        ({"source": "wind"}, "source must be one of"),
    ],
)
def test_settings_that_do_not_fit_are_refused_naming_them(change, message):
    with pytest.raises(ValueError, match=message):
        make_source({**SETTINGS, **change})
