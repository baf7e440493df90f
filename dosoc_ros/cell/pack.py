"""Per-cell parameters of a pack (profile, SOH, initial SOC) from a YAML pack file, free of ROS.

A pack file lists every cell of the pack in measurement order (``cell_voltage[i]`` is
``cells[i]``)::

    cell_file: params/nasa/cell.yaml   # optional: default profile (else the node's cell_file)
    cells:
      - id: c00                        # optional name (default cell<i>), for diagnostics
        cell_file: params/nasa/cell.yaml   # optional: this cell's profile file
        profile: {capacity_ah: 2.05, r0_ohm: 0.09}   # optional: fields of the profile replaced
        soh: 0.97                      # optional: fixed SOH (else the node's SOH rule)
        soc0: 0.80                     # optional: known SOC at the start of the first record

A cell without ``soc0`` starts from the OCV of its first sample (or full, when the sample
reports POWER_SUPPLY_STATUS_FULL); ``soc0`` applies to the first record only, later records
follow the OCV / FULL rule. Every problem is refused with a :class:`FileFormatError` naming
the file and the field (``cells[3].soh``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.files import FileFormatError, load_yaml_mapping
from dosoc_ros.paths import resolve

PACK_KEYS = ("cell_file", "cells")
CELL_KEYS = ("id", "cell_file", "profile", "soh", "soc0")
#: Largest SOH a cell may be given (a cell may exceed its datasheet capacity a little).
SOH_MAX = 2.0


@dataclass(frozen=True)
class CellSpec:
    """One cell of a pack: its profile and what is known of it before the first sample."""

    cell_id: str
    profile: CellProfile
    soh: float | None = None
    soc0: float | None = None


@dataclass(frozen=True)
class PackSpec:
    """The cells of a pack, in measurement order."""

    source: str
    cells: tuple[CellSpec, ...]

    @property
    def n_cells(self) -> int:
        return len(self.cells)

    @classmethod
    def uniform(cls, profile: CellProfile, n_cells: int) -> PackSpec:
        """``n_cells`` identical cells with no SOH or initial SOC given."""
        return cls("uniform", tuple(CellSpec(f"cell{i}", profile) for i in range(n_cells)))

    def fixed_soh(self) -> np.ndarray:
        """Each cell's fixed SOH, NaN where the node's rule decides."""
        return np.array([np.nan if c.soh is None else c.soh for c in self.cells])

    def known_soc0(self) -> np.ndarray:
        """Each cell's known initial SOC, NaN where unknown."""
        return np.array([np.nan if c.soc0 is None else c.soc0 for c in self.cells])


def load_pack_file(path: str | Path, default_cell_file: str = "") -> PackSpec:
    """Read a pack file; ``default_cell_file`` serves cells that name no profile file."""
    data = load_yaml_mapping(path, "pack file")
    where = f"pack file {path}"
    _refuse_unknown(data, PACK_KEYS, where)
    default = data.get("cell_file", default_cell_file)
    if not isinstance(default, str):
        raise FileFormatError(f"{where}: field cell_file must be a path, got {default!r}")
    cells = data.get("cells")
    if not isinstance(cells, list) or not cells:
        raise FileFormatError(f"{where}: field cells must be a non-empty list of cells, got {cells!r}")
    profiles: dict[str, CellProfile] = {}
    specs = tuple(_cell_spec(entry, i, default, profiles, where) for i, entry in enumerate(cells))
    ids = [c.cell_id for c in specs]
    if len(set(ids)) != len(ids):
        twice = sorted({i for i in ids if ids.count(i) > 1})
        raise FileFormatError(f"{where}: field cells[].id repeats {twice}")
    return PackSpec(str(path), specs)


def _cell_spec(
    entry: object, index: int, default_file: str, profiles: dict[str, CellProfile], where: str
) -> CellSpec:
    field = f"cells[{index}]"
    if not isinstance(entry, dict):
        raise FileFormatError(f"{where}: field {field} must be a mapping, got {entry!r}")
    _refuse_unknown(entry, CELL_KEYS, f"{where}: {field}")
    cell_id = entry.get("id", f"cell{index}")
    if not isinstance(cell_id, (str, int)) or isinstance(cell_id, bool):
        raise FileFormatError(f"{where}: field {field}.id must be a name, got {cell_id!r}")
    cell_file = entry.get("cell_file", default_file)
    if not isinstance(cell_file, str) or not cell_file:
        raise FileFormatError(f"{where}: field {field}.cell_file must name a cell profile, got {cell_file!r}")
    profile = _profile(cell_file, profiles, f"{where}: field {field}.cell_file")
    overrides = entry.get("profile", {})
    if not isinstance(overrides, dict):
        raise FileFormatError(f"{where}: field {field}.profile must be a mapping of profile fields")
    if overrides:
        try:
            profile = CellProfile.from_dict({**profile.to_dict(), **overrides}, source="profile")
        except FileFormatError as exc:
            raise FileFormatError(f"{where}: field {field}.profile: {exc}") from exc
    soh = _number(entry, "soh", field, where, low=0.0, high=SOH_MAX, low_open=True)
    soc0 = _number(entry, "soc0", field, where, low=0.0, high=1.0, low_open=False)
    return CellSpec(str(cell_id), profile, soh, soc0)


def _profile(cell_file: str, cache: dict[str, CellProfile], what: str) -> CellProfile:
    if cell_file not in cache:
        try:
            cache[cell_file] = CellProfile.load(resolve(cell_file))
        except (FileFormatError, OSError) as exc:
            raise FileFormatError(f"{what} {cell_file!r}: {exc}") from exc
    return cache[cell_file]


def _number(
    entry: dict, key: str, field: str, where: str, low: float, high: float, low_open: bool
) -> float | None:
    if key not in entry or entry[key] is None:
        return None
    value = entry[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
    ok = ok and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise FileFormatError(
            f"{where}: field {field}.{key} must be a number in {bracket}{low:g}, {high:g}], got {value!r}"
        )
    return float(value)


def _refuse_unknown(mapping: dict, known: tuple[str, ...], where: str) -> None:
    unknown = sorted(str(k) for k in set(mapping) - set(known))
    if unknown:
        raise FileFormatError(f"{where}: unknown field(s) {unknown}; known: {list(known)}")
