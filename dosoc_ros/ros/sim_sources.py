"""Sample sources of the cell simulator node, free of ROS so they are tested on their own.

A source hands out samples in order. Each sample has two times: ``stamp_offset_ns``, the
sample time after the start (the message stamp is the start stamp plus this), and
``play_time_s``, when the sample is due on the playback axis before the rate factor. They
differ only between records: the rest between two discharge records appears in the stamps
(so the EKF node sees a gap and starts a new record) but playback does not wait for it.

- :class:`NasaSource`: the NASA PCoE discharge cycles of one cell (:mod:`dosoc_ros.data.nasa`);
  the truth is the reference SOC of Appendix D.
- :class:`SyntheticSource`: the synthetic benchmark's true ECM
  (:func:`dosoc_ros.data.synthetic.step_cell`) stepped live from a cell profile, with
  seeded sensor noise and bias; current from the benchmark's drive-cycle generator, a CSV
  profile, or the latest value of a command. When the SOC falls below ``soc_floor`` the cell
  is recharged to ``soc0`` and rests ``record_gap_s`` before the next record.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa, synthetic
from dosoc_ros.data.csv_table import read_table
from dosoc_ros.files import FileFormatError

NS_PER_S = 1_000_000_000
CURRENT_SOURCES = ("drive_cycle", "csv", "command")


@dataclass(frozen=True)
class SimSample:
    """One measured sample and its truth; current positive on discharge."""

    stamp_offset_ns: int
    play_time_s: float
    record_index: int
    current_a: float
    voltage_v: float
    temperature_c: float
    soc_true: float
    true_current_a: float
    true_voltage_v: float
    true_temperature_c: float
    capacity_ah: float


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
            for k in range(len(rec)):
                samples.append(
                    SimSample(
                        stamp_offset_ns=round((stamp_start_s + t[k]) * NS_PER_S),
                        play_time_s=play_start_s + t[k],
                        record_index=index,
                        current_a=float(rec.current_a[k]),
                        voltage_v=float(rec.voltage_v[k]),
                        temperature_c=float(rec.temperature_c[k]),
                        soc_true=float(rec.soc_true[k]),
                        true_current_a=float(rec.current_a[k]),
                        true_voltage_v=float(rec.voltage_v[k]),
                        true_temperature_c=float(rec.temperature_c[k]),
                        capacity_ah=float(rec.meta["capacity_ah"]),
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


class SyntheticSource:
    """The true ECM stepped every ``sample_period_s`` with seeded noise and bias."""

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
    ):
        if current_source not in CURRENT_SOURCES:
            raise ValueError(f"current_source must be one of {CURRENT_SOURCES}, got {current_source!r}")
        self.profile = profile
        self.soc0, self.soh, self.ambient_c = soc0, soh, ambient_c
        self.period_s = sample_period_s
        self.errors = errors
        self.rng = np.random.default_rng(seed)
        self.bias = {
            "voltage_v": self.rng.uniform(-errors.voltage_bias_max_v, errors.voltage_bias_max_v),
            "current_a": self.rng.uniform(-errors.current_bias_max_a, errors.current_bias_max_a),
            "temperature_c": self.rng.uniform(-errors.temperature_bias_max_c, errors.temperature_bias_max_c),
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
        """A rested cell at ``soc0`` and ambient temperature (start of a record)."""
        self.soc = np.array(self.soc0)
        self.vrc_v = np.array(0.0)
        self.temperature_c = np.array(self.ambient_c)

    def set_command(self, current_a: float) -> None:
        """The current a controller asks for (positive on discharge), used from the next sample."""
        self.command_a = float(current_a)

    def next_play_time_s(self) -> float:
        return self.k * self.period_s

    def _true_current(self) -> float:
        if self.current_source == "command":
            return self.command_a
        return self.profile_current.at(self.record_k * self.period_s)

    def take(self) -> SimSample:
        """Step the cell by one period (the first sample of a record only reads it)."""
        current = self._true_current()
        if current > 0.0 and float(self.soc) <= self.soc_floor and self.record_k > 0:
            if self.current_source == "command":
                current = 0.0  # cut-off: a controller cannot discharge an empty cell
            else:
                self.record_index += 1
                self.record_k = 0
                self.gap_ns += self.record_gap_ns
                self._rest()
                current = self._true_current()
        dt = 0.0 if self.record_k == 0 else self.period_s
        self.soc, self.vrc_v, self.temperature_c, voltage = synthetic.step_cell(
            self.profile,
            self.soc,
            self.vrc_v,
            self.temperature_c,
            np.array(current),
            dt,
            np.array(self.soh),
            np.array(self.ambient_c),
        )
        e = self.errors
        noise = self.rng.normal(0.0, 1.0, 3) * (e.voltage_noise_v, e.current_noise_a, e.temperature_noise_c)
        sample = SimSample(
            stamp_offset_ns=round(self.k * self.period_s * NS_PER_S) + self.gap_ns,
            play_time_s=self.k * self.period_s,
            record_index=self.record_index,
            current_a=current + self.bias["current_a"] + noise[1],
            voltage_v=float(voltage) + self.bias["voltage_v"] + noise[0],
            temperature_c=float(self.temperature_c) + self.bias["temperature_c"] + noise[2],
            soc_true=float(self.soc),
            true_current_a=current,
            true_voltage_v=float(voltage),
            true_temperature_c=float(self.temperature_c),
            capacity_ah=float(self.profile.effective(self.temperature_c, np.array(self.soh)).q_eff_ah),
        )
        self.k += 1
        self.record_k += 1
        return sample
