"""Which sample source the cell simulator runs, from its settings (the node's parameter values).

``source: nasa`` replays NASA cycles of one cell; ``source: synthetic`` steps a cell profile
(or a series pack of ``n_cells`` with a seeded spread) with sensor noise and bias
(:mod:`dosoc_ros.data.simulation`). Relative files resolve like every file parameter
(:func:`dosoc_ros.paths.resolve`). A setting that does not fit raises ``ValueError``
naming it.
"""

from __future__ import annotations

from collections.abc import Mapping

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.simulation import CellSpread, NasaSource, SensorErrors, SyntheticSource
from dosoc_ros.paths import resolve

SOURCES = ("nasa", "synthetic")


def make_source(settings: Mapping[str, object]) -> NasaSource | SyntheticSource:
    """The source ``settings`` describe; keys are the cell simulator's parameter names."""
    s = settings
    if s["source"] == "nasa":
        if s["n_cells"] != 1:
            raise ValueError(f"n_cells={s['n_cells']}: a NASA replay is one cell; packs are synthetic")
        return NasaSource(s["nasa_cell"], s["first_cycle"], s["last_cycle"], s["record_gap_s"])
    if s["source"] != "synthetic":
        raise ValueError(f"source must be one of {list(SOURCES)}, got {s['source']!r}")
    errors = SensorErrors(
        s["voltage_noise_v"],
        s["current_noise_a"],
        s["temperature_noise_c"],
        s["voltage_bias_max_v"],
        s["current_bias_max_a"],
        s["temperature_bias_max_c"],
    )
    return SyntheticSource(
        CellProfile.load(resolve(s["cell_file"])),
        soc0=s["soc0"],
        soh=s["soh"],
        ambient_c=s["ambient_c"],
        sample_period_s=s["sample_period_s"],
        seed=s["seed"],
        errors=errors,
        current_source=s["current_source"],
        current_file=str(resolve(s["current_file"])) if s["current_file"] else "",
        soc_floor=s["soc_floor"],
        record_gap_s=s["record_gap_s"],
        n_cells=s["n_cells"],
        spread=CellSpread(s["capacity_spread"], s["resistance_spread"], s["soc0_spread"]),
    )


def design_capacity_ah(source: NasaSource | SyntheticSource) -> float:
    """The capacity a truth message reports as design capacity: the profile's, or NASA's nominal."""
    if isinstance(source, SyntheticSource):
        return source.profile.capacity_ah
    return nasa.NOMINAL_CAPACITY_AH
