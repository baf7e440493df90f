"""Panasonic 18650PF drive cycles, HPPC and C/20 OCV tests at five ambient temperatures.

Data: P. Kollmeyer, "Panasonic 18650PF Li-ion Battery Data", Mendeley Data, V1,
doi:10.17632/wykht8y7tg.1 (CC BY 4.0). The project ships its development part in
``dosoc_ros/data/panasonic_18650pf/`` (see its ``SOURCE.md``): one 2.9 Ah NCA cell, 1 s bins.

- Current is positive on discharge in the files already, as in the core.
- Reference SOC: the file's ``soc_true = 1 + ah / 2.9``, the tester's amp-hour counter
  against the nominal 2.9 Ah, the convention of the published results on this set.
- SOH: 1.0 for every record, and marked measured: the reference counts against the
  nominal 2.9 Ah, so ``Q_eff = 2.9 Ah`` is the scale the reference SOC is on. It is not a
  placeholder that a profile's ``soh_prior`` should replace.
- Known initial SOC (``start="full"``): every test follows a 1C CC-CV charge to 4.2 V, so
  a record of a whole file carries ``soc0 = 1``. The mid start (``start="mid"``) cuts the
  record at 20 % of its rows and gives no SOC hint (``soc0`` unknown, ``None``; NaN in a
  batch), so the filter must find its SOC from the OCV of the first sample; ``soc_true``
  is kept.
- Rest before a record: unknown (``None``). Each file is a test of its own; the set holds
  neither their order nor the time between them.
- Cool-down rests: seven drive files (0 degC NN, -10 degC HWFET and US06, -20 degC HWFET
  and NN, 10 degC HWFET and NN) begin with one or two hours at rest logged every 60 s,
  while the chamber cools the charged cell. Their time stamps are kept as they are: the
  rest is part of the record, at ``soc_true = 1``, and a filter integrates each 60 s step
  (longer gaps, as between the HPPC pulse trains, are clipped to 60 s by the core). The
  HPPC files' SOC-step discharges fall inside those gaps, so their ``current_a`` counts only
  part of the charge ``soc_true`` moves (SOURCE.md): use them for OCV rests and pulses,
  not for a capacity.
- Rows whose time stamp does not increase (one or two in nine files, left by the
  binning) are dropped, the rule ``dosoc estimate``'s screen applies, so a record and the
  CSV export of it hold the same samples.
- Benchmark protocol (:data:`FIT_PROFILES`, :data:`TEST_PROFILES`, :data:`STARTS`;
  :func:`fit_files`, :func:`evaluation_files`): fit on Cycle 1-4 and NN at all five
  temperatures; test on US06 and HWFET at each temperature (at 25 degC both HWFET runs),
  each from a full and from a mid start.
"""

from __future__ import annotations

import csv
import gzip
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

from dosoc_ros.data.records import Record

FOLDER = "panasonic_18650pf"
NOMINAL_CAPACITY_AH = 2.9
#: Ambient temperatures of the set, degC, in the order the tests were run.
TEMPERATURES_C = (25.0, 10.0, 0.0, -10.0, -20.0)
#: Every test follows a completed CC-CV charge: a whole file starts full.
FULL_SOC = 1.0
START_FULL = "full"
START_MID = "mid"
STARTS = (START_FULL, START_MID)
#: A mid-start record begins at this fraction of the file's rows.
MID_START_FRACTION = 0.2
FIT_PROFILES = ("Cycle_1", "Cycle_2", "Cycle_3", "Cycle_4", "NN")
TEST_PROFILES = ("US06", "HWFET")
KINDS = ("drive", "hppc", "ocv")
_COLUMNS = ("time_s", "current_a", "voltage_v", "temperature_c", "ah", "soc_true")
_PREFIX = "pan18650pf_"
_SUFFIX = ".csv.gz"


@dataclass(frozen=True)
class DataFile:
    """One shipped file, as ``index.csv`` lists it; ``profile`` is named after the file."""

    file: str
    ambient_c: float
    profile: str
    kind: str
    rows: int
    duration_s: float
    ah_end: float

    @property
    def name(self) -> str:
        """The file name without ``.csv.gz``, e.g. ``pan18650pf_m10C_US06``."""
        return self.file.removesuffix(_SUFFIX)

    def is_profile(self, profile: str) -> bool:
        """Whether this file runs ``profile``; ``HWFET`` also names the 25 degC runs ``HWFET_a/_b``."""
        return self.profile in (profile, f"{profile}_a", f"{profile}_b")


def data_file(name: str):
    """Path-like handle of a shipped Panasonic file."""
    return resources.files("dosoc_ros.data").joinpath(FOLDER, name)


def _profile_of(file: str) -> str:
    """``pan18650pf_25C_HWFET_a.csv.gz`` -> ``HWFET_a`` (the index spells it ``HWFTa``)."""
    return file.removeprefix(_PREFIX).removesuffix(_SUFFIX).split("_", 1)[1]


@lru_cache(maxsize=1)
def index() -> tuple[DataFile, ...]:
    """Every shipped file, from ``index.csv``, coldest-last as the tests were run."""
    with data_file("index.csv").open("r", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    files = [
        DataFile(
            file=row["file"],
            ambient_c=float(row["ambient_c"]),
            profile=_profile_of(row["file"]),
            kind=row["kind"],
            rows=int(row["rows"]),
            duration_s=float(row["duration_s"]),
            ah_end=float(row["ah_end"]),
        )
        for row in rows
    ]
    order = {t: i for i, t in enumerate(TEMPERATURES_C)}
    return tuple(sorted(files, key=lambda f: (order[f.ambient_c], f.kind != "drive", f.profile)))


def select(
    temperature_c: float | None = None, profile: str | None = None, kind: str | None = None
) -> list[DataFile]:
    """Files at an ambient temperature and/or of a profile or kind (``None``: any); none is an error."""
    found = [
        f
        for f in index()
        if (temperature_c is None or f.ambient_c == temperature_c)
        and (profile is None or f.is_profile(profile))
        and (kind is None or f.kind == kind)
    ]
    if not found:
        raise ValueError(
            f"no Panasonic file at temperature {temperature_c}, profile {profile}, kind {kind}; "
            f"temperatures {list(TEMPERATURES_C)}, profiles {profiles()}"
        )
    return found


def profiles() -> list[str]:
    """Every profile name of the shipped files."""
    return sorted({f.profile for f in index()})


def find(name: str) -> DataFile:
    """The file called ``name`` (with or without ``.csv.gz``)."""
    stem = name.removesuffix(_SUFFIX)
    for f in index():
        if f.name == stem:
            return f
    raise ValueError(f"unknown Panasonic file {name!r} (dosoc data panasonic --list names them)")


@lru_cache(maxsize=8)
def _read_table(file: str) -> np.ndarray:
    with data_file(file).open("rb") as raw, gzip.open(raw, "rt") as handle:
        header = handle.readline().strip().split(",")
        if tuple(header) != _COLUMNS:
            raise ValueError(f"Panasonic file {file}: expected columns {_COLUMNS}, got {header}")
        table = np.loadtxt(handle, delimiter=",", dtype=np.float64, ndmin=2)
    return table[_increasing_time(table[:, 0])]


def _increasing_time(time_s: np.ndarray) -> np.ndarray:
    """Rows whose time exceeds that of every earlier row (a repeated stamp is dropped)."""
    earlier_max = np.maximum.accumulate(np.r_[-np.inf, time_s[:-1]])
    return time_s > earlier_max


def load_file(
    file: DataFile | str, start: str = START_FULL, mid_fraction: float = MID_START_FRACTION
) -> Record:
    """One file as a record, from a full start (``soc0 = 1``) or a mid start (no SOC hint) at
    ``mid_fraction`` of its rows."""
    entry = file if isinstance(file, DataFile) else find(file)
    table = _read_table(entry.file)
    record = Record(
        name=entry.name,
        time_s=table[:, 0].copy(),
        current_a=table[:, 1].copy(),
        voltage_v=table[:, 2].copy(),
        temperature_c=table[:, 3].copy(),
        soh=1.0,
        soc_true=table[:, 5].copy(),
        meta={
            "file": entry.file,
            "ambient_c": entry.ambient_c,
            "profile": entry.profile,
            "kind": entry.kind,
            "start": START_FULL,
            "first_row": 0,
        },
        soc0=FULL_SOC,
        rest_before_s=None,
        soh_measured=True,
    )
    if start == START_FULL:
        return record
    if start == START_MID:
        return mid_start(record, mid_fraction)
    raise ValueError(f"start must be one of {STARTS}, got {start!r}")


def mid_start(record: Record, fraction: float = MID_START_FRACTION) -> Record:
    """The record from ``fraction`` of its rows on, with its initial SOC unknown.

    The benchmark's fraction names it ``<name>_mid``, any other ``<name>_mid<percent>``.
    """
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"a mid start's fraction of the rows must lie between 0 and 1, got {fraction:g}")
    first = int(fraction * len(record))
    suffix = "_mid" if fraction == MID_START_FRACTION else f"_mid{100 * fraction:g}"
    meta = {**record.meta, "start": START_MID, "first_row": record.meta.get("first_row", 0) + first}
    return record.from_sample(first, f"{record.name}{suffix}", meta)


def fit_files() -> list[DataFile]:
    """The benchmark's fitting files: Cycle 1-4 and NN at all five temperatures."""
    return [f for f in index() if f.kind == "drive" and any(f.is_profile(p) for p in FIT_PROFILES)]


def evaluation_files() -> list[DataFile]:
    """The benchmark's test set: US06 and HWFET at each temperature (25 degC: both HWFET runs)."""
    return [f for f in index() if f.kind == "drive" and any(f.is_profile(p) for p in TEST_PROFILES)]


def fit_records() -> list[Record]:
    """The fitting files as full-start records."""
    return [load_file(f) for f in fit_files()]


def evaluation_records(start: str = START_FULL) -> list[Record]:
    """The test set as records from the given start."""
    return [load_file(f, start) for f in evaluation_files()]
