"""Cells that share an OCV table but not their other parameters, filtered as one vectorised group.

A pack whose cells each have their own capacity or resistance (a cell-to-cell spread) would
otherwise need one filter step per distinct profile (measured: about 0.2 ms per profile per
sample, 17.5 ms for 96 distinct cells). :class:`StackedProfile` holds every scalar field of
the cells' profiles as an array with one entry per cell and uses :class:`CellProfile`'s own
``effective``, ``terminal_voltage`` and ``soc_at_voltage``, whose elementwise formulas
broadcast over those arrays, so :class:`~dosoc_ros.estimation.ekf.BatchEkf` filters all the
cells in one step with each cell's own parameters. Only the OCV and temperature tables must be
shared.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from dosoc_ros.cell.profile import CellProfile

_TABLE_FIELDS = tuple(f.name for f in fields(CellProfile) if f.type.startswith("tuple"))
_TEXT_FIELDS = ("name", "description")
SCALAR_FIELDS = tuple(f.name for f in fields(CellProfile) if f.name not in (*_TABLE_FIELDS, *_TEXT_FIELDS))


class StackedProfile:
    """The profiles of several cells as per-cell arrays, for cells whose OCV tables are equal."""

    effective = CellProfile.effective
    forecast_soh = CellProfile.forecast_soh
    terminal_voltage = CellProfile.terminal_voltage
    soc_at_voltage = CellProfile.soc_at_voltage
    ocv = CellProfile.ocv
    ocv_surface = CellProfile.ocv_surface

    def __init__(self, profiles: list[CellProfile]):
        first = profiles[0]
        if any(_tables(p) != _tables(first) for p in profiles):
            raise ValueError("a stacked profile needs cells with the same OCV and temperature tables")
        self._ocv, self._surface = first.ocv, first.ocv_surface
        for name in _TABLE_FIELDS:
            setattr(self, name, getattr(first, name))
        self.name = first.name
        for name in SCALAR_FIELDS:
            setattr(self, name, np.array([getattr(p, name) for p in profiles], dtype=np.float64))


def profile_groups(profiles: list[CellProfile]) -> list[tuple[CellProfile | StackedProfile, np.ndarray]]:
    """Cells grouped by OCV table, as ``(profile, cell indices)``: one group per table.

    A group of identical cells keeps its :class:`CellProfile` (exactly the offline filter);
    a group of different cells gets a :class:`StackedProfile`.
    """
    by_table: dict[tuple, list[int]] = {}
    for index, profile in enumerate(profiles):
        by_table.setdefault(_tables(profile), []).append(index)
    groups = []
    for idx in by_table.values():
        members = [profiles[i] for i in idx]
        same = all(p == members[0] for p in members)
        groups.append((members[0] if same else StackedProfile(members), np.array(idx, dtype=np.int64)))
    return groups


def _tables(profile: CellProfile) -> tuple:
    """What cells of one vectorised group must share: the OCV and temperature tables."""
    return tuple(getattr(profile, name) for name in _TABLE_FIELDS)
