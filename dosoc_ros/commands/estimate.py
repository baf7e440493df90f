"""``dosoc estimate``: run the DO-EKF(Res) pipeline, or another registered estimator, over a CSV.

Every input row gets an output row. Rows the screen rejects (non-finite values, time not
increasing within a record, voltage, current or temperature outside the plausible window)
leave the filter untouched: their output repeats the last estimate of the record and has an
empty ``innovation_v``; rows before the first accepted sample of a record are empty. Initial
SOC: the record's ``soc0`` column if present, otherwise the OCV of its first accepted sample.
A row without a temperature is read at the last measured one, as ``ekf_node`` reads a message
without one (``--temperature-c`` gives it before any, and for a file with no temperature
column); ``--current-positive charge`` reads a file that counts charging current positive.
Files of any size run in bounded memory (spooled to disk beside the output, records filtered
in chunks of time steps); the output is written to a temporary file and renamed into place.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cell.soh import PLAUSIBLE_SOH, SOH_TEMPERATURE_WINDOW_C
from dosoc_ros.commands.arg_types import finite_float, positive_float
from dosoc_ros.commands.estimate_model import last_line, load_model
from dosoc_ros.commands.estimate_run import RecordChunk, ResidualError, run_records
from dosoc_ros.commands.listing import counted, first_names
from dosoc_ros.commands.read_args import add_read_arguments, read_options
from dosoc_ros.data.csv_header import NO_TEMPERATURE_HINT
from dosoc_ros.data.csv_stream import (
    CutRecords,
    EstimateSpool,
    SpooledTable,
    cut_records,
    spool_table,
    write_output_csv,
)
from dosoc_ros.data.csv_table import AS_WRITTEN, REQUIRED_COLUMNS, ReadOptions
from dosoc_ros.data.current_sign import SignEvidence
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.data.screening import (
    CURRENT_MAX_C,
    CURRENT_OUT_OF_RANGE,
    TEMPERATURE_RANGE_C,
    TIME_NOT_INCREASING,
    VOLTAGE_FLOOR_OF_OCV_MIN,
    ScreenLimits,
    current_limit_a,
)
from dosoc_ros.estimation.capacity import CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.estimator import soc_from_voltage
from dosoc_ros.estimation.pipeline import Pipeline, load_pipeline
from dosoc_ros.estimation.registry import DEFAULT_ESTIMATOR, DESCRIPTIONS, ESTIMATORS
from dosoc_ros.estimation.std_calibration import MISFIT_WARN_V
from dosoc_ros.files import FileFormatError

#: Margin around the OCV table's voltage range, V: wider than ekf_node's ``voltage_margin_v``
#: default (1.6 V) so that a recorded file's deepest dips under load stay in (NASA B0007 reaches
#: 1.74 V, 1.67 V below its OCV table); a unit error (mV) or a pack voltage is still far outside.
VOLTAGE_MARGIN_V = 2.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate",
        help="estimate SOC for a measurement CSV",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "input",
        help="CSV with time_s, current_a (positive on discharge), voltage_v, temperature_c (or a "
        "cycler's names with their units: Test_Time(s), Current (mA), ...)",
    )
    p.add_argument(
        "--online-capacity",
        action="store_true",
        help="follow each record's capacity from partial swings between rests (10 min at C/20 or less); "
        "the SOH then comes from it, and the OCV curve's error learned at the rests is taken out of "
        "the filter",
    )
    p.add_argument("-o", "--output", required=True, help="output CSV (written atomically)")
    p.add_argument("--cell", required=True, help="cell profile YAML")
    p.add_argument("--qr", help="optimised Q/R YAML (default: the paper's theta0)")
    p.add_argument("--residual", help="TorchScript residual model (default: the estimator's SOC only)")
    p.add_argument(
        "--estimator",
        choices=tuple(ESTIMATORS),
        default=DEFAULT_ESTIMATOR,
        help="; ".join(f"{name}: {text}" for name, text in DESCRIPTIONS.items())
        + f" (default {DEFAULT_ESTIMATOR})",
    )
    p.add_argument(
        "--voltage-margin-v",
        type=positive_float,
        default=VOLTAGE_MARGIN_V,
        help="rows whose voltage lies outside the profile's OCV range by more than this, or below "
        f"{100 * VOLTAGE_FLOOR_OF_OCV_MIN:.0f} %% of its lowest OCV, are skipped (default "
        f"{VOLTAGE_MARGIN_V} V; ekf_node's voltage_margin_v, 1.6 V by default, is the same test)",
    )
    p.add_argument(
        "--current-max-abs-a",
        type=positive_float,
        help=f"rows with |current| above this are skipped (default {CURRENT_MAX_C:g} C of the profile)",
    )
    add_read_arguments(p)
    p.add_argument(
        "--temperature-range-c",
        type=finite_float,
        nargs=2,
        metavar=("LOW", "HIGH"),
        default=TEMPERATURE_RANGE_C,
        help="rows with a temperature outside [LOW, HIGH] degC are skipped (default %(default)s)",
    )
    p.set_defaults(func=run)


def screen_limits(profile: CellProfile, args: argparse.Namespace) -> ScreenLimits:
    """The node's plausibility window (the OCV range widened by the margin, the current limit)
    and the temperature window, from the profile and the options."""
    current_max = current_limit_a(args.current_max_abs_a, profile.capacity_ah)
    low, high = args.temperature_range_c
    if not low < high:
        raise FileFormatError(f"--temperature-range-c: LOW must be below HIGH, got {low:g} {high:g}")
    surface = profile.ocv_surface
    return ScreenLimits.around_ocv(
        surface.v_min, surface.v_max, args.voltage_margin_v, current_max, (low, high)
    )


#: Rows skipped as time not increasing from which the warning says what it may mean.
TIME_FALLBACK_ROWS = 10


def time_fallback_hint(rejected: dict[str, int]) -> str:
    """What many rows skipped as time not increasing may mean: stamps coarser than the sampling, or
    a clock that restarted where no record starts (a file with a ``cycle`` column is cut into
    records by that column only)."""
    n = rejected.get(TIME_NOT_INCREASING, 0)
    if n < TIME_FALLBACK_ROWS:
        return ""
    return (
        f"; {n} rows whose time was not after an earlier row's: stamps coarser than the sampling "
        "(whole seconds at 10 Hz) repeat a time, give them their fractions; or did the clock restart "
        "inside a record? A file with a cycle column is cut into records by that column alone: give "
        "each restart its own cycle number, or leave the column out and a restart starts a record"
    )


def describe_limits(limits: ScreenLimits) -> str:
    return (
        f"voltage {limits.voltage_min_v:.3g} to {limits.voltage_max_v:.3g} V, |current| up to "
        f"{limits.current_max_abs_a:g} A, temperature {limits.temperature_min_c:g} to "
        f"{limits.temperature_max_c:g} degC"
    )


def load_estimate_pipeline(args: argparse.Namespace) -> Pipeline:
    """The pipeline of the options; a model or profile unfit for the run is refused in one line."""
    pipeline = load_pipeline(args.cell, args.qr, None, args.estimator)
    if args.residual:
        pipeline.residual = load_model(args.residual)
    if args.online_capacity:
        pipeline.capacity = CapacitySettings()
        try:
            RestCapacityEstimator(pipeline.profile, np.ones(1), pipeline.capacity)
        except ValueError as exc:
            raise FileFormatError(f"cell profile {args.cell}: {exc}") from None
    return pipeline


# --- what the run saw, for the warnings ------------------------------------------------------


#: Share of a file's rows that, rejected, fail the run (exit 1; the output is still written).
MOST_ROWS = 0.5
#: Sample intervals shorter than this (s) are no cell log's: a time in hours.
TINY_DT_S = 1e-3


class RunTally:
    """Tallies over every accepted sample: temperatures beyond the profile's tables, and each
    record's evidence of a negated current."""

    def __init__(self, profile: CellProfile, soc_bounds: tuple[float, float]):
        self.profile = profile
        self.soc_bounds = soc_bounds
        self.n = self.outside = 0
        self.t_min, self.t_max = np.inf, -np.inf
        self.sign: dict[str, SignEvidence] = {}
        self.n_dt = self.tiny_dt = 0
        self.n_innovation, self.innovation_sq_v2 = 0, 0.0

    def add(self, chunk: RecordChunk) -> None:
        time_s, current_a, voltage_v, temperature_c = (chunk.samples[:, j] for j in range(4))
        self._add_temperatures(temperature_c)
        dt = np.diff(time_s)
        self.n_dt += len(dt)
        self.tiny_dt += int(np.sum(dt < TINY_DT_S))
        name = chunk.plan.name
        if name not in self.sign:
            self.sign[name] = SignEvidence(self.profile.capacity_ah, self.soc_bounds)
        self.sign[name].add(time_s, current_a, voltage_v, chunk.soc_ekf)
        innovation = chunk.innovation_v[np.isfinite(chunk.innovation_v)]
        self.n_innovation += len(innovation)
        self.innovation_sq_v2 += float(np.sum(innovation**2))

    def _add_temperatures(self, temperature_c: np.ndarray) -> None:
        self.n += len(temperature_c)
        self.t_min, self.t_max = min(self.t_min, temperature_c.min()), max(self.t_max, temperature_c.max())
        self.outside += int(self.profile.beyond_fit(temperature_c).sum())

    def misfit_note(self, corrects: bool = True, sign_suspect: bool = False) -> str | None:
        """Where the model misses the measured voltage by more than :data:`MISFIT_WARN_V` RMS over
        the run (``ekf_node``'s misfit test), what that means; None otherwise. ``corrects``: the
        estimator corrects its SOC by the voltage (Coulomb counting does not); ``sign_suspect``:
        the current looked inverted, which alone makes such a misfit."""
        if not self.n_innovation:
            return None
        rms = math.sqrt(self.innovation_sq_v2 / self.n_innovation)
        if not rms > MISFIT_WARN_V:
            return None
        effect = (
            "where its voltage corrections act they move the SOC by the model's error, and soc_std may "
            "be too narrow"
            if corrects
            else "counting makes no voltage corrections, but its start from the OCV reads through the model"
        )
        cause = (
            "the inverted current warned of above would do this; fix the sign first"
            if sign_suspect
            else "dosoc identify fits a profile from records like this run's"
        )
        return (
            f"the cell model misses the measured voltage by {1000 * rms:.0f} mV RMS over the run (above "
            f"{1000 * MISFIT_WARN_V:.0f} mV; a profile that fits its cell reads 10 to 30 mV): the profile "
            "does not describe this run (another cell, or temperatures and loads its fit does not "
            f"follow): {effect}; {cause}"
        )

    def temperature_note(self) -> str | None:
        """What was assumed where the data lie beyond the temperatures the profile was fitted on, or None."""
        covered = self.profile.covered_temperature_c
        if covered is None or not self.outside:
            return None
        return (
            f"{100 * self.outside / self.n:.1f} % of the samples ({self.t_min:.1f} to {self.t_max:.1f} degC) "
            f"lie beyond the temperatures the profile was fitted on ({covered[0]:g} to {covered[1]:g} degC); "
            f"{self.profile.extrapolation()}"
        )

    def time_unit_note(self) -> str | None:
        """Where most sample intervals are under :data:`TINY_DT_S`: time_s is not in seconds."""
        if not self.n_dt or self.tiny_dt <= self.n_dt / 2:
            return None
        return (
            f"{self.tiny_dt} of {self.n_dt} sample intervals are shorter than {1e3 * TINY_DT_S:g} ms: "
            "time_s must be in seconds (a time in hours counts almost no charge)"
        )

    def sign_note(self) -> str | None:
        """The records whose current looks negated, and the first one's evidence, or None."""
        findings = {name: f for name, ev in self.sign.items() if (f := ev.finding()) is not None}
        if not findings:
            return None
        names = list(findings)
        return (
            f"the current sign looks inverted in {len(names)} of {len(self.sign)} record(s) "
            f"({first_names(names)}): in "
            f"{names[0]}, {findings[names[0]].describe()}; current_a must be positive on discharge: "
            "--current-positive charge reads a file that counts it the other way (as Arbin, Neware, "
            "BioLogic and BatteryState do)"
        )


# --- the run ---------------------------------------------------------------------------------


def estimate_file(
    pipeline: Pipeline,
    input_path: str,
    output_path: str,
    limits: ScreenLimits,
    residual_path: str | None,
    options: ReadOptions = AS_WRITTEN,
) -> tuple[CutRecords, RunTally, int, int]:
    """Estimate every row of ``input_path`` into ``output_path``; what was cut, the tallies, the
    number of rows and of temperatures filled in (``options``). Spools live beside the output
    until the output is in place."""
    directory = Path(output_path).parent
    try:
        directory.mkdir(parents=True, exist_ok=True)
        spool_dir = tempfile.TemporaryDirectory(dir=directory, prefix=f".{Path(output_path).name}.spool.")
    except OSError as exc:
        raise FileFormatError(f"output {output_path}: cannot write there ({exc.strerror or exc})") from exc
    with spool_dir as tmp:
        table = spool_table(input_path, Path(tmp), options=options)
        read_soc = functools.partial(soc_from_voltage, pipeline.profile)
        cut = cut_records(table, pipeline.profile.capacity_ah, limits, Path(tmp), read_soc)
        if not cut.records:
            cell_v = float(np.mean(pipeline.profile.ocv_v))
            raise no_rows_error(table, cut, input_path, limits, cell_v)
        check_current_unit(cut, table.n_rows, limits, input_path)
        estimates = EstimateSpool(Path(tmp), table.n_rows)
        tally = RunTally(pipeline.profile, pipeline.config.soc_bounds)
        try:
            run_records(pipeline, cut, _sink(estimates, tally))
        except ResidualError as exc:
            raise FileFormatError(
                f"residual model {residual_path}: failed on the feature windows of {exc.record}: "
                f"{last_line(exc.cause)}"
            ) from None
        try:
            write_output_csv(output_path, table, estimates)
        except OSError as exc:
            raise FileFormatError(f"output {output_path}: cannot write ({exc.strerror or exc})") from exc
        for spool in (table.rows, cut.kept, estimates.rows):
            spool.close()
    return cut, tally, table.n_rows, table.temperatures_filled


def no_rows_error(
    table: SpooledTable, cut: CutRecords, input_path: str, limits: ScreenLimits, cell_v: float
) -> FileFormatError:
    """Why no row was usable: the columns empty in every row by name, else the screen's counts,
    with what the voltages look like where they all lie outside the window."""
    empty = table.empty_columns(REQUIRED_COLUMNS)
    if not empty:
        return FileFormatError(
            f"input {input_path}: no usable rows ({cut.screen.summary()} rejected; plausible: "
            f"{describe_limits(limits)}){voltage_hint(table, limits, cell_v)}"
        )
    hint = f" ({NO_TEMPERATURE_HINT})" if "temperature_c" in empty else ""
    return FileFormatError(f"input {input_path}: no usable rows: {', '.join(empty)} empty in every row{hint}")


#: How many rows the voltage hint reads: the file's start tells a unit or a series voltage.
HINT_ROWS = 10_000


def voltage_hint(table: SpooledTable, limits: ScreenLimits, cell_v: float) -> str:
    """What the file's voltages say where their median lies above the window: millivolts (about a
    thousand times ``cell_v``, a cell's typical voltage), or cells in series (a few to a few
    hundred times); else nothing."""
    voltage = table.rows.read(0, min(table.n_rows, HINT_ROWS))[:, table.index("voltage_v")]
    voltage = voltage[np.isfinite(voltage)]
    if not len(voltage) or limits.voltage_max_v is None or not np.median(voltage) > limits.voltage_max_v:
        return ""
    median = float(np.median(voltage))
    ratio = median / cell_v
    if 300.0 < ratio < 3000.0:
        return f"; the voltages (median {median:g}) look like millivolts: voltage_v must be in volts"
    return (
        f"; the voltages (median {median:.4g} V) are about {ratio:.0f} times one cell's: a series "
        "string's voltage? dosoc estimate reads one cell's (the nodes take a pack's cells one by one)"
    )


def check_current_unit(cut: CutRecords, n_rows: int, limits: ScreenLimits, input_path: str) -> None:
    """Refuse a file most of whose rows exceed the current limit: its current is not in amperes
    (a current in mA passes only at rest, and those rows alone would give a wrong SOC)."""
    too_high = cut.screen.rejected[CURRENT_OUT_OF_RANGE]
    if too_high > n_rows / 2:
        raise FileFormatError(
            f"input {input_path}: {too_high} of {n_rows} rows have |current_a| above "
            f"{limits.current_max_abs_a:g} A: current_a must be in amperes (a current in mA: divide by "
            "1000), or raise --current-max-abs-a for a larger cell or a pack"
        )


def gap_note(cut: CutRecords) -> str:
    """The clipped gaps, with a unit hint where they are most of the sample intervals (time in ms)."""
    note = (
        f"{cut.gaps_clipped} gap(s) longer than {MAX_DT_S:.0f} s were clipped to {MAX_DT_S:.0f} s "
        "(the SOC uncertainty grows by the charge the rest of each may have moved)"
    )
    if cut.gaps_clipped > cut.screen.accepted / 2:
        note += (
            "; that is most sample intervals: time_s must be in seconds (a time in ms: divide by 1000), "
            f"and a file logged more slowly than every {MAX_DT_S:.0f} s loses the charge beyond that in "
            "each interval (log or resample it faster)"
        )
    return note


def soh_note(names: list[str]) -> str:
    """The records whose previous cycle delivered no plausible capacity, so took the SOH prior."""
    low, high = PLAUSIBLE_SOH
    return (
        f"{counted(names, 'record')} took the profile's SOH prior: the charge the cycle before "
        f"each delivered is no capacity (it did not run from full to empty, or its SOH would lie "
        f"outside {low:g}-{high:g}: a partial discharge; or it ran more than "
        f"{SOH_TEMPERATURE_WINDOW_C:g} degC away: another test temperature); give an soh column"
    )


def _sink(estimates: EstimateSpool, tally: RunTally) -> Callable[[RecordChunk], None]:
    """Each chunk's estimates to the rows of its record, and into the tallies."""

    def take(chunk: RecordChunk) -> None:
        values = np.column_stack([chunk.soc_ekf, chunk.soc, chunk.soc_std, chunk.innovation_v])
        estimates.write_samples(chunk.plan, chunk.samples[:, 4].astype(np.int64), chunk.next_row, values)
        tally.add(chunk)

    return take


#: Causal SOHs this far from 1 are worth a note: a cell that aged, or tests the rule does not fit.
SOH_NOTE_DEVIATION = 0.05


def causal_soh_note(records: list[tuple[str, float]]) -> str | None:
    """Which records took an SOH far from 1 from the cycle before, and when that is right; None if none."""
    far = [(name, soh) for name, soh in records if abs(soh - 1.0) > SOH_NOTE_DEVIATION]
    if not far:
        return None
    values = [soh for _, soh in far]
    records = counted([name for name, _ in far], "record")
    return (
        f"{records} took an SOH of {min(values):.3f} to {max(values):.3f} from the charge the cycle before "
        "delivered (the paper's causal rule: right for repeated full discharges of an aging cell at one "
        "temperature and load; if the cell had not aged, e.g. tests at one cold temperature or another "
        "load, give an soh column)"
    )


def no_qr_note(args: argparse.Namespace) -> str:
    """For the run's summary line: that the DO-EKF without ``--qr`` is the plain EKF, and where a
    Q/R file beside the profile is; empty where a Q/R was given or another estimator asked for."""
    if args.qr is not None or args.estimator != DEFAULT_ESTIMATOR:
        return ""
    beside = Path(args.cell).with_name("qr.yaml")
    hint = f" (one lies beside the profile: --qr {beside})" if beside.is_file() else ""
    return (
        f"; no --qr, so {DEFAULT_ESTIMATOR} ran as the plain EKF (default settings, the paper's starting "
        f"noise theta0): the Q/R file fitted for the cell (dosoc train qr) gives the DO-EKF{hint}"
    )


def warn(text: str) -> None:
    print(f"dosoc estimate: warning: {text}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    pipeline = load_estimate_pipeline(args)
    limits = screen_limits(pipeline.profile, args)
    options = read_options(args)
    cut, tally, n_rows, filled = estimate_file(
        pipeline, args.input, args.output, limits, args.residual, options
    )
    if cut.screen.n_rejected:
        warn(
            f"skipped {cut.screen.n_rejected} row(s): {cut.screen.summary()} "
            f"(plausible: {describe_limits(limits)}){time_fallback_hint(cut.screen.rejected)}"
        )
    if filled:
        source = (
            ""
            if args.temperature_c is None
            else f", or --temperature-c {args.temperature_c:g} degC before any"
        )
        print(
            f"dosoc estimate: note: {filled} row(s) gave no temperature and were read at the last measured "
            f"one{source}",
            file=sys.stderr,
        )
    if cut.gaps_clipped:
        warn(gap_note(cut))
    if cut.soh_refused:
        warn(soh_note(cut.soh_refused))
    if note := causal_soh_note(cut.soh_causal):
        print(f"dosoc estimate: note: {note}", file=sys.stderr)
    if note := tally.time_unit_note():
        warn(note)
    if note := tally.temperature_note():
        warn(note)
    sign = tally.sign_note()
    if sign:
        warn(sign)
    if note := tally.misfit_note(args.estimator != "coulomb", sign is not None):
        warn(note)
    if fallbacks := getattr(pipeline.residual, "fallbacks", 0):
        warn(
            f"the residual model gave {fallbacks} non-finite or out-of-bound correction(s); those samples "
            "carry the estimator's SOC"
        )
    print(f"dosoc estimate: {n_rows} rows, {len(cut.records)} record(s) -> {args.output}{no_qr_note(args)}")
    if cut.screen.n_rejected > n_rows * MOST_ROWS:
        print(
            f"dosoc estimate: error: {cut.screen.n_rejected} of {n_rows} rows were rejected "
            f"({cut.screen.summary()}): most of the file does not read as one cell of this profile (a "
            f"series voltage, another unit, a time that runs back); {args.output} holds estimates for the "
            "rest only",
            file=sys.stderr,
        )
        return 1
    return 0
