"""Sample sources of the cell simulator node, free of ROS so they are tested on their own.

A source hands out samples in order. Each sample has two times: ``stamp_offset_ns``, the
sample time after the start (the message stamp is the start stamp plus this), and
``play_time_s``, when the sample is due on the playback axis before the rate factor. They
differ only between records: the rest between two discharge records appears in the stamps
(so the EKF node sees a gap and starts a new record) but playback does not wait for it.

- :class:`NasaSource`: the NASA PCoE discharge cycles of one cell (:mod:`dosoc_ros.data.nasa`);
  the truth is the reference SOC of Appendix D. Every cycle follows a completed charge, so
  its rest samples before the discharge current starts report full
  (:func:`~dosoc_ros.data.charge_status.full_rest_mask`).
- :class:`SyntheticSource`: the synthetic benchmark's true ECM
  (:func:`dosoc_ros.data.synthetic.step_cell`) stepped live from a cell profile, with
  seeded sensor noise and bias; current from the benchmark's drive-cycle generator, a CSV
  profile, or the latest value of a command. A pack (``n_cells`` > 1) is a series string:
  one current, cells with a seeded spread of capacity, resistance and initial SOC, and
  their own voltage and temperature sensors. When the (lowest) SOC falls below
  ``soc_floor`` the cells are recharged to their ``soc0`` and rest ``record_gap_s`` before
  the next record.

Samples hold one entry per cell in their per-cell fields (one entry for a single cell).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.charge_status import full_rest_mask
from dosoc_ros.data.csv_table import read_table
from dosoc_ros.files import FileFormatError
from dosoc_ros.units import NS_PER_S

CURRENT_SOURCES = ("drive_cycle", "csv", "command")
#: Cell-to-cell factors are kept within this range of nominal (a spread, not a fault).
SPREAD_FACTOR_RANGE = (0.5, 1.5)


@dataclass(frozen=True)
class SimSample:
    """One measured sample and its truth; current positive on discharge, shared by all cells.

    ``voltage_v``, ``temperature_c``, ``soc_true``, ``true_voltage_v``, ``true_temperature_c``
    and ``capacity_ah`` hold one entry per cell. ``full``: the source knows the cells are full
    (rest after a completed charge).
    """

    stamp_offset_ns: int
    play_time_s: float
    record_index: int
    current_a: float
    voltage_v: np.ndarray
    temperature_c: np.ndarray
    soc_true: np.ndarray
    true_current_a: float
    true_voltage_v: np.ndarray
    true_temperature_c: np.ndarray
    capacity_ah: np.ndarray
    full: bool = False

    @property
    def n_cells(self) -> int:
        return len(self.voltage_v)


class NasaSource:
    """Playback of NASA discharge cycles ``first_cycle..last_cycle`` of one cell (1-based, inclusive)."""

    def __init__(self, cell: str, first_cycle: int, last_cycle: int, record_gap_s: float):
        records = nasa.load_cell(cell)
        last = len(records) if last_cycle <= 0 else last_cycle
        if not 1 <= first_cycle <= last <= len(records):
            raise ValueError(
                f"NASA cell {cell} has discharge cycles 1..{len(records)}; "
                f"got first_cycle={first_cycle}, last_cycle={last_cycle}"
            )
        self.records = records[first_cycle - 1 : last]
        self.samples = self._schedule(record_gap_s)
        self.position = 0

    def _schedule(self, record_gap_s: float) -> list[SimSample]:
        samples: list[SimSample] = []
        stamp_start_s, play_start_s = 0.0, 0.0
        for index, rec in enumerate(self.records):
            t = rec.time_s - rec.time_s[0]
            step_s = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
            full = full_rest_mask(rec.current_a, rec.soc0)
            capacity = np.array([float(rec.meta["capacity_ah"])])
            for k in range(len(rec)):
                voltage = np.array([rec.voltage_v[k]])
                temperature = np.array([rec.temperature_c[k]])
                samples.append(
                    SimSample(
                        stamp_offset_ns=round((stamp_start_s + t[k]) * NS_PER_S),
                        play_time_s=play_start_s + t[k],
                        record_index=index,
                        current_a=float(rec.current_a[k]),
                        voltage_v=voltage,
                        temperature_c=temperature,
                        soc_true=np.array([rec.soc_true[k]]),
                        true_current_a=float(rec.current_a[k]),
                        true_voltage_v=voltage,
                        true_temperature_c=temperature,
                        capacity_ah=capacity,
                        full=bool(full[k]),
                    )
                )
            stamp_start_s += float(t[-1]) + record_gap_s
            play_start_s += float(t[-1]) + step_s
        return samples

    def __len__(self) -> int:
        return len(self.samples)

    def next_play_time_s(self) -> float | None:
        """When the next sample is due (playback axis), or ``None`` at the end."""
        return self.samples[self.position].play_time_s if self.position < len(self.samples) else None

    def take(self) -> SimSample:
        sample = self.samples[self.position]
        self.position += 1
        return sample


@dataclass(frozen=True)
class SensorErrors:
    """White-noise standard deviations and bias half-ranges of the simulated sensors."""

    voltage_noise_v: float = 0.002
    current_noise_a: float = 0.010
    temperature_noise_c: float = 0.2
    voltage_bias_max_v: float = 0.003
    current_bias_max_a: float = 0.020
    temperature_bias_max_c: float = 0.5


class CsvCurrent:
    """A current profile from a CSV with ``time_s`` and ``current_a`` (positive on discharge), looped."""

    def __init__(self, path: str | Path):
        table = read_table(path, required=("time_s", "current_a"))
        time_s, current = table.columns["time_s"], table.columns["current_a"]
        if not (np.all(np.isfinite(time_s)) and np.all(np.isfinite(current))):
            raise FileFormatError(f"current profile {path}: empty or non-numeric fields")
        if len(time_s) < 2 or np.any(np.diff(time_s) <= 0):
            raise FileFormatError(f"current profile {path}: time_s must increase, with at least two rows")
        self.time_s = time_s - time_s[0]
        self.current_a = current
        self.period_s = float(self.time_s[-1] + np.median(np.diff(self.time_s)))

    def at(self, time_s: float) -> float:
        """The current of the last row at or before ``time_s`` (the profile repeats)."""
        k = int(np.searchsorted(self.time_s, time_s % self.period_s, side="right")) - 1
        return float(self.current_a[max(k, 0)])


class DriveCycleCurrent:
    """The benchmark's drive-like current: a new seeded 900 s drive cycle every 900 s."""

    def __init__(self, rng: np.random.Generator, capacity_ah: float):
        self.rng = rng
        self.capacity_ah = capacity_ah
        self.block = -1
        self.values = np.zeros(synthetic.N_SAMPLES)

    def at(self, time_s: float) -> float:
        k = int(time_s // synthetic.DT_S)
        block, index = divmod(k, synthetic.N_SAMPLES)
        while self.block < block:
            self.values = synthetic.drive_cycle_current(self.rng, self.capacity_ah)
            self.block += 1
        return float(self.values[index])


@dataclass(frozen=True)
class CellSpread:
    """Seeded cell-to-cell spread of a simulated pack: relative std of capacity and resistances, SOC std."""

    capacity_rel: float = 0.0
    resistance_rel: float = 0.0
    soc0_abs: float = 0.0

    def draw(self, profile: CellProfile, soc0: float, n_cells: int, seed: int) -> tuple[list, np.ndarray]:
        """``n_cells`` true cell profiles and initial SOCs around ``profile`` and ``soc0``."""
        rng = np.random.default_rng([seed, 2])
        z = rng.standard_normal((4, n_cells))
        low, high = SPREAD_FACTOR_RANGE
        cap = np.clip(1.0 + self.capacity_rel * z[0], low, high)
        r0 = np.clip(1.0 + self.resistance_rel * z[1], low, high)
        r1 = np.clip(1.0 + self.resistance_rel * z[2], low, high)
        if self.capacity_rel == 0.0 and self.resistance_rel == 0.0:
            profiles = [profile] * n_cells
        else:
            profiles = [
                profile.replace(
                    capacity_ah=profile.capacity_ah * c, r0_ohm=profile.r0_ohm * a, r1_ohm=profile.r1_ohm * b
                )
                for c, a, b in zip(cap, r0, r1, strict=True)
            ]
        return profiles, np.clip(soc0 + self.soc0_abs * z[3], 0.0, 1.0)


class SyntheticSource:
    """The true ECM of ``n_cells`` series cells, stepped every ``sample_period_s``, seeded noise and bias."""

    def __init__(
        self,
        profile: CellProfile,
        *,
        soc0: float,
        soh: float,
        ambient_c: float,
        sample_period_s: float,
        seed: int,
        errors: SensorErrors,
        current_source: str,
        current_file: str = "",
        soc_floor: float = 0.05,
        record_gap_s: float = 3600.0,
        n_cells: int = 1,
        spread: CellSpread | None = None,
    ):
        if current_source not in CURRENT_SOURCES:
            raise ValueError(f"current_source must be one of {CURRENT_SOURCES}, got {current_source!r}")
        if n_cells < 1:
            raise ValueError(f"n_cells must be >= 1, got {n_cells}")
        self.profile = profile
        self.n_cells = n_cells
        self.cell_profiles, self.cell_soc0 = (spread or CellSpread()).draw(profile, soc0, n_cells, seed)
        self.soc0, self.soh, self.ambient_c = soc0, soh, ambient_c
        self.period_s = sample_period_s
        self.errors = errors
        self.rng = np.random.default_rng(seed)
        self.bias = {
            "voltage_v": self.rng.uniform(-errors.voltage_bias_max_v, errors.voltage_bias_max_v, n_cells),
            "current_a": self.rng.uniform(-errors.current_bias_max_a, errors.current_bias_max_a),
            "temperature_c": self.rng.uniform(
                -errors.temperature_bias_max_c, errors.temperature_bias_max_c, n_cells
            ),
        }
        self.current_source = current_source
        if current_source == "csv":
            self.profile_current = CsvCurrent(current_file)
        elif current_source == "drive_cycle":
            self.profile_current = DriveCycleCurrent(np.random.default_rng([seed, 1]), profile.capacity_ah)
        self.command_a = 0.0
        self.soc_floor = soc_floor
        self.record_gap_ns = round(record_gap_s * NS_PER_S)
        self.k = 0
        self.record_index = 0
        self.record_k = 0
        self.gap_ns = 0
        self._rest()

    def _rest(self) -> None:
        """Rested cells at their ``soc0`` and ambient temperature (start of a record)."""
        self.soc = self.cell_soc0.copy()
        self.vrc_v = np.zeros(self.n_cells)
        self.hyst = np.zeros(self.n_cells)
        self.temperature_c = np.full(self.n_cells, float(self.ambient_c))

    def set_command(self, current_a: float) -> None:
        """The current a controller asks for (positive on discharge), used from the next sample."""
        self.command_a = float(current_a)

    def next_play_time_s(self) -> float:
        return self.k * self.period_s

    def _true_current(self) -> float:
        if self.current_source == "command":
            return self.command_a
        return self.profile_current.at(self.record_k * self.period_s)

    def _step_cells(self, current: float, dt: float) -> np.ndarray:
        """Advance every cell by ``dt`` with the string current; their terminal voltages."""
        soh = np.full(self.n_cells, float(self.soh))
        ambient = np.full(self.n_cells, float(self.ambient_c))
        amps = np.full(self.n_cells, current)
        if all(p is self.profile for p in self.cell_profiles):
            self.soc, self.vrc_v, self.temperature_c, voltage, self.hyst = synthetic.step_cell(
                self.profile, self.soc, self.vrc_v, self.temperature_c, amps, dt, soh, ambient, self.hyst
            )
            return voltage
        voltage = np.empty(self.n_cells)
        for i, cell in enumerate(self.cell_profiles):
            self.soc[i], self.vrc_v[i], self.temperature_c[i], voltage[i], self.hyst[i] = synthetic.step_cell(
                cell,
                self.soc[i],
                self.vrc_v[i],
                self.temperature_c[i],
                amps[i],
                dt,
                soh[i],
                ambient[i],
                self.hyst[i],
            )
        return voltage

    def _capacities(self) -> np.ndarray:
        soh = np.array(self.soh)
        return np.array(
            [
                float(p.effective(t, soh).q_eff_ah)
                for p, t in zip(self.cell_profiles, self.temperature_c, strict=True)
            ]
        )

    def take(self) -> SimSample:
        """Step the cells by one period (the first sample of a record only reads them)."""
        current = self._true_current()
        if current > 0.0 and float(np.min(self.soc)) <= self.soc_floor and self.record_k > 0:
            if self.current_source == "command":
                current = 0.0  # cut-off: a controller cannot discharge an empty cell
            else:
                self.record_index += 1
                self.record_k = 0
                self.gap_ns += self.record_gap_ns
                self._rest()
                current = self._true_current()
        dt = 0.0 if self.record_k == 0 else self.period_s
        voltage = self._step_cells(current, dt)
        e = self.errors
        n = self.n_cells
        noise = self.rng.normal(0.0, 1.0, 2 * n + 1)
        sample = SimSample(
            stamp_offset_ns=round(self.k * self.period_s * NS_PER_S) + self.gap_ns,
            play_time_s=self.k * self.period_s,
            record_index=self.record_index,
            current_a=current + self.bias["current_a"] + e.current_noise_a * noise[n],
            voltage_v=voltage + self.bias["voltage_v"] + e.voltage_noise_v * noise[:n],
            temperature_c=self.temperature_c
            + self.bias["temperature_c"]
            + e.temperature_noise_c * noise[n + 1 :],
            soc_true=np.array(self.soc),
            true_current_a=current,
            true_voltage_v=np.array(voltage),
            true_temperature_c=np.array(self.temperature_c),
            capacity_ah=self._capacities(),
        )
        self.k += 1
        self.record_k += 1
        return sample
