"""How well an identified profile fits, on its training records and on held-out ones, and when
to distrust it.

:func:`voltage_fit_table` scores the fit's voltage model (:func:`~dosoc_ros.training.identify.model_voltage`)
on the same samples the fit uses, per file and per temperature, for the training and the
validation records. :func:`fit_warnings` turns what no lithium-ion cell does into one line
each, naming what data would fix it: a voltage error that the one-RC model cannot explain, a
parameter left on a bound of its search, or a temperature coefficient beyond what a cell's
open-circuit voltage and resistance can give.

Why these limits. The entropic OCV coefficient of lithium-ion cells lies within about
+-0.5 mV/degC; the fit's single coefficient also takes up the resistance's fall with
temperature under load (a 50 mOhm cell at 2 A, about 2 %/degC: 2 mV/degC), so more than
:data:`MAX_TEMP_COEFF_V_PER_C` is not a property of the cell but of what the records confound
(temperature rising with depth of discharge, or one temperature per SOC range). The NASA
profiles fit to 27-28 mV and their DO-EKF reaches 0.27 % SOC RMSE, so :data:`MAX_FIT_RMSE_V`
leaves them alone and flags fits several times worse.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import GAS_CONSTANT_J_PER_MOL_K, CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.training.identify import (
    IdentifyResult,
    bounds_hit,
    fit_mask,
    model_voltage,
    resistance_bounds_ohm,
    rest_current_a,
)

#: Voltage fit RMSE (training or validation) above which the profile is called poor.
MAX_FIT_RMSE_V = 0.040
#: Largest |temperature coefficient| a cell's voltage plausibly has (see the module docstring).
MAX_TEMP_COEFF_V_PER_C = 0.002
#: Validation RMSE this many times the training RMSE (and above :data:`MIN_FLAGGED_RMSE_V`)
#: means the profile does not carry over to the validation files.
MAX_VALIDATION_RATIO = 2.0
#: Below this a validation RMSE is not flagged, however it compares with training's (sensor noise).
MIN_FLAGGED_RMSE_V = 0.010
#: Width of the temperature bins of the table (degC): records are grouped by their median.
TEMPERATURE_BIN_C = 5.0
#: OCV segments inside [0.05, 0.95] left flat by the fit (its monotonic bound) before a warning.
MAX_FLAT_OCV_SEGMENTS = 2

_OCV_TEST = "an OCV test (a C/20 discharge, or rests of an hour at SOC steps)"
_HPPC = "HPPC pulses (current steps with rests after them)"
_TEMPERATURES = "records at more temperatures, each over the same SOC range"


@dataclass(frozen=True)
class RecordErrors:
    """Sum of squared voltage errors and sample count of each record, with its file and temperature."""

    sse_v2: np.ndarray
    count: np.ndarray
    files: list[str]
    temperatures_c: np.ndarray

    def rmse_v(self, pick: np.ndarray | None = None) -> float:
        """Pooled RMSE over the picked records (all by default); NaN where nothing is picked."""
        pick = np.ones(len(self.count), bool) if pick is None else pick
        n = self.count[pick].sum()
        return float(np.sqrt(self.sse_v2[pick].sum() / n)) if n else float("nan")


def record_file(record: Record) -> str:
    """The file a record came from (its cell for the built-in data), for grouping."""
    source = record.meta.get("source") or record.meta.get("cell")
    return Path(str(source)).name if source else record.name


def record_errors(profile: CellProfile, records: list[Record]) -> RecordErrors:
    """Voltage errors of the fit's model on the fit's samples of each record."""
    batch = SequenceBatch.from_records(records)
    mask = fit_mask(batch, rest_current_a(profile.capacity_ah))
    error = np.where(mask, batch.voltage_v - model_voltage(profile, batch), 0.0)
    temperature = np.where(mask, batch.temperature_c, np.nan)
    with np.errstate(all="ignore"):
        median_c = np.nanmedian(np.where(mask.any(axis=1)[:, None], temperature, 0.0), axis=1)
    return RecordErrors(
        sse_v2=(error**2).sum(axis=1),
        count=mask.sum(axis=1),
        files=[record_file(r) for r in records],
        temperatures_c=TEMPERATURE_BIN_C * np.round(median_c / TEMPERATURE_BIN_C),
    )


@dataclass(frozen=True)
class FitRow:
    """One row of the table: a file or a temperature, training and validation RMSE (NaN: none)."""

    label: str
    train_rmse_v: float
    val_rmse_v: float


@dataclass(frozen=True)
class VoltageFitTable:
    """Voltage fit RMSE by file, by temperature and over all records."""

    by_file: list[FitRow]
    by_temperature: list[FitRow]
    total: FitRow

    def lines(self) -> list[str]:
        """The table as text, millivolts, ``-`` where a split has no records."""
        rows = [*self.by_file, *self.by_temperature, self.total]
        width = max(len(r.label) for r in rows)

        def mv(value: float) -> str:
            return f"{1000 * value:10.1f}" if np.isfinite(value) else f"{'-':>10}"

        out = [f"voltage fit RMSE (mV)  {'':{width}}  training  validation"]
        out += [f"  {r.label:{width + 20}}{mv(r.train_rmse_v)}  {mv(r.val_rmse_v)}" for r in rows]
        return out


def voltage_fit_table(profile: CellProfile, train: list[Record], val: list[Record]) -> VoltageFitTable:
    """Score ``profile`` on the training and validation records (``val`` may be empty)."""
    sets = [record_errors(profile, train), record_errors(profile, val) if val else None]

    def row(label: str, file: str | None = None, temperature_c: float | None = None) -> FitRow:
        values = []
        for errors in sets:
            if errors is None:
                values.append(float("nan"))
                continue
            pick = np.ones(len(errors.count), bool)
            if file is not None:
                pick &= np.array([f == file for f in errors.files], bool)
            if temperature_c is not None:
                pick &= errors.temperatures_c == temperature_c
            values.append(errors.rmse_v(pick))
        return FitRow(label, *values)

    present = [e for e in sets if e is not None]
    files = list(dict.fromkeys(f for e in present for f in e.files))
    temperatures = sorted({float(t) for e in present for t in e.temperatures_c})
    return VoltageFitTable(
        by_file=[row(f"file {name}", file=name) for name in files],
        by_temperature=[row(f"{t:g} degC", temperature_c=t) for t in temperatures],
        total=row("all records"),
    )


def fit_warnings(result: IdentifyResult, table: VoltageFitTable) -> list[str]:
    """One line per implausible feature of the fit, each naming the data that would fix it."""
    profile = result.profile
    out = error_warnings(table)
    kt = profile.temp_coeff_v_per_c
    if "temp_coeff_v_per_c" in result.at_bounds or abs(kt) > MAX_TEMP_COEFF_V_PER_C:
        bound = " (at the bound of its search)" if "temp_coeff_v_per_c" in result.at_bounds else ""
        out.append(
            f"temperature coefficient {1000 * kt:+.2f} mV/degC{bound} is outside the +-"
            f"{1000 * MAX_TEMP_COEFF_V_PER_C:g} mV/degC a cell has: it stands for a resistance that "
            "changes with temperature, which the fit does not model, or for SOC or load confounded with "
            f"temperature in these records; add {_TEMPERATURES}, or fit one profile per temperature"
        )
    out += _bound_lines(result.at_bounds, profile.r0_ohm, profile.r1_ohm, result.tau_s)
    flat = _flat_ocv_segments(profile)
    if flat > MAX_FLAT_OCV_SEGMENTS:
        out.append(
            f"the OCV is flat over {flat} segments between 5 % and 95 % SOC (the fit wanted it to fall "
            f"with SOC): the records do not pin the OCV down; add {_OCV_TEST}"
        )
    return out


#: Steepest mean OCV slope (V per unit SOC) over a partial SOC range outside the knee: a
#: lithium-ion cell's OCV falls about 1 to 1.5 V from full to empty, its knee below 15 % SOC
#: faster. A steeper one over what the records cover says their reference SOC moved too little:
#: a capacity too large (or a current too small) for the cell.
MAX_OCV_SLOPE_V_PER_SOC = 3.0
#: The partial coverage that test looks at (a full one pins the capacity by itself).
PARTIAL_COVERAGE = 0.5
#: SOC above which a steep OCV is no knee.
KNEE_TOP_SOC = 0.15


def capacity_slope_warning(profile: CellProfile, records: list[Record]) -> str | None:
    """Where the fitted OCV falls too steeply over the reference SOC the records cover, what that
    says of the capacity and what the cell delivered; None otherwise."""
    soc = np.concatenate([r.soc_true for r in records])
    low, high = float(np.nanmin(soc)), float(np.nanmax(soc))
    if not (0.0 < high - low < PARTIAL_COVERAGE) or low < KNEE_TOP_SOC:
        return None
    fall = float(profile.ocv.value(high) - profile.ocv.value(low))
    slope = fall / (high - low)
    if slope <= MAX_OCV_SLOPE_V_PER_SOC:
        return None
    delivered = (high - low) * profile.capacity_ah
    return (
        f"the OCV falls {fall:.2f} V over the reference SOC {low:.2f}-{high:.2f} the records cover "
        f"({slope:.1f} V per unit SOC, where a lithium-ion cell's falls about 1 to 1.5 V from full to "
        f"empty): capacity_ah {profile.capacity_ah:g} Ah is likely too large for this cell; if the "
        f"records discharge it to its cut-off, it delivered about {delivered:.2f} Ah (--capacity-ah "
        "auto measures it from such records)"
    )


def law_line(result: IdentifyResult) -> str:
    """The resistances' temperature law and where its B came from, in a few words."""
    b = result.profile.resistance_activation_k
    if not b:
        return "resistances constant with temperature" + beyond_fit_words(result.profile)
    source = result.activation_source
    return f"resistances Arrhenius with B {b:.0f} K (E_a {_kj_per_mol(b):.0f} kJ/mol, {source})"


def beyond_fit_words(profile: CellProfile) -> str:
    """`` within the fitted ... beyond`` where the profile continues its resistances past its
    fitted temperatures (a tail of :func:`law_line`), else nothing."""
    if not profile.extrapolates_resistances:
        return ""
    low, high = profile.fit_temperature_c
    b = profile.extrapolation_activation_k
    return f" within the fitted {low:g} to {high:g} degC, Arrhenius with B {b:.0f} K beyond"


def assumed_law_warning(result: IdentifyResult) -> str | None:
    """What was assumed for the resistances' temperature law where the records do not measure it."""
    profile = result.profile
    if result.activation_source != "assumed" or not profile.fit_temperature_c:
        return None
    low, high = profile.fit_temperature_c
    b = profile.resistance_activation_k
    cold = profile.effective(0.0, 1.0).r0_ohm / profile.effective(25.0, 1.0).r0_ohm
    return (
        f"the records lie at {low:g} to {high:g} degC and {result.activation_reason}: how the "
        f"resistances change with temperature is not measured; assumed an Arrhenius law with B {b:.0f} K "
        f"(E_a {_kj_per_mol(b):.0f} kJ/mol, what a fit over five temperatures of the shared Panasonic "
        f"cell finds: R0 and R1 at 0 degC {cold:.2f} times their 25 degC value); add {_TEMPERATURES} "
        "to fit it (--activation-k sets it, 0 holds the resistances constant)"
    )


def _kj_per_mol(activation_k: float) -> float:
    """An Arrhenius ``B`` (kelvin) as the activation energy it stands for."""
    return activation_k * GAS_CONSTANT_J_PER_MOL_K / 1e3


def error_warnings(table: VoltageFitTable) -> list[str]:
    """Warnings on the size of the voltage error, over all records and on validation."""
    out = []
    total = table.total.train_rmse_v
    if total > MAX_FIT_RMSE_V:
        bins = [r for r in table.by_temperature if np.isfinite(r.train_rmse_v)]
        worst = max(bins, key=lambda r: r.train_rmse_v) if len(bins) > 1 else None
        where = "" if worst is None else f" ({1000 * worst.train_rmse_v:.1f} mV at {worst.label})"
        out.append(
            f"voltage fit RMSE {1000 * total:.1f} mV{where} is above {1000 * MAX_FIT_RMSE_V:g} mV: the "
            f"one-RC model does not explain these records; add {_OCV_TEST} and {_HPPC}, or fit one "
            "profile per temperature"
        )
    train, val = table.total.train_rmse_v, table.total.val_rmse_v
    if (
        np.isfinite(val)
        and val > MIN_FLAGGED_RMSE_V
        and (val > MAX_VALIDATION_RATIO * train or val > MAX_FIT_RMSE_V)
    ):
        carry = (
            "the profile does not carry over to the validation files"
            if val > MAX_VALIDATION_RATIO * train
            else f"the profile fits the validation files no better than {1000 * MAX_FIT_RMSE_V:g} mV either"
        )
        out.append(
            f"validation voltage RMSE {1000 * val:.1f} mV against {1000 * train:.1f} mV on training: "
            f"{carry}; add training records like them (their temperatures and loads)"
        )
    return out


def _flat_ocv_segments(profile: CellProfile) -> int:
    """OCV table segments inside [0.05, 0.95] SOC whose voltage does not rise."""
    soc, ocv = np.asarray(profile.ocv_soc), np.asarray(profile.ocv_v)
    inside = (soc[:-1] >= 0.05) & (soc[1:] <= 0.95)
    return int(np.sum(inside & (np.diff(ocv) <= 1e-6)))


#: Reference SOC range the training records should span; outside what they cover the OCV is extrapolated.
SOC_COVERAGE = (0.1, 0.9)
#: A current step this large (in C) between two samples separates R0 from the OCV.
STEP_C_RATE = 0.1
#: Fewest samples a fit takes: below this the OCV knots and resistances outnumber the data.
MIN_FIT_SAMPLES = 100


def data_warnings(records: list[Record], capacity_ah: float) -> list[str]:
    """What the training records leave out, one line each: the SOC range they do not reach, and a
    current that never steps (one constant current cannot tell R0 and R1 from an OCV offset)."""
    warnings = []
    soc = np.concatenate([r.soc_true for r in records])
    low, high = float(np.nanmin(soc)), float(np.nanmax(soc))
    missing = [
        end for end, lacks in (("full", high < SOC_COVERAGE[1]), ("empty", low > SOC_COVERAGE[0])) if lacks
    ]
    if missing:
        warnings.append(
            f"the training records cover reference SOC {low:.2f}-{high:.2f} only, so the OCV beyond it is "
            f"extrapolated; add records that reach {' and '.join(missing)} (e.g. {_OCV_TEST})"
        )
    step_a = STEP_C_RATE * capacity_ah
    if not any(np.any(np.abs(np.diff(r.current_a)) >= step_a) for r in records):
        warnings.append(
            f"the training current never steps by {step_a:g} A (C/{1 / STEP_C_RATE:g}) or more, so R0, R1 "
            f"and an offset of the OCV are not told apart; add {_HPPC} or a drive cycle"
        )
    return warnings


def check_fit_samples(records: list[Record], capacity_ah: float) -> None:
    """Raise ``ValueError`` when the records hold fewer than :data:`MIN_FIT_SAMPLES` samples to fit."""
    n = int(fit_mask(SequenceBatch.from_records(records), rest_current_a(capacity_ah)).sum())
    if n < MIN_FIT_SAMPLES:
        raise ValueError(
            f"the training records hold {n} samples to fit, fewer than the {MIN_FIT_SAMPLES} a profile "
            "needs (its OCV knots and resistances would outnumber them)"
        )


def table_bound_warnings(profile: CellProfile, taus_s: np.ndarray) -> list[str]:
    """Per table temperature, a resistance at a bound of the fit's search or a time constant at the
    edge of ``taus_s``: the lines :func:`fit_warnings` gives a one-temperature fit."""
    low, high = resistance_bounds_ohm(profile.capacity_ah)
    lower, upper = np.array([low, low, np.min(taus_s)]), np.array([high, high, np.max(taus_s)])
    out = []
    for k, t in enumerate(profile.table_temperature_c):
        r0, r1 = profile.r0_ohm_at_t[k], profile.r1_ohm_at_t[k]
        tau = r1 * profile.c1_farad_at_t[k]
        hit = bounds_hit(np.array([r0, r1, tau]), lower, upper, list(_BOUNDED))
        out += [f"at {t:g} degC: {line}" for line in _bound_lines(hit, r0, r1, tau)]
    return out


#: The fitted values whose place on a bound of their search :func:`_bound_lines` words.
_BOUNDED = ("r0_ohm", "r1_ohm", "rc_time_constant_s")


def _bound_lines(at_bounds, r0_ohm: float, r1_ohm: float, tau_s: float) -> list[str]:
    """One line for R0, R1 and the RC time constant each where ``at_bounds`` names it."""
    out = [
        f"{what} = {1000 * value:.4g} mOhm is at a bound of its search: the records do not separate it "
        f"from the OCV; add {_HPPC}"
        for name, what, value in (("r0_ohm", "R0", r0_ohm), ("r1_ohm", "R1", r1_ohm))
        if name in at_bounds
    ]
    if "rc_time_constant_s" in at_bounds:
        out.append(
            f"RC time constant {tau_s:.4g} s is at the edge of the searched range: the records do not "
            f"show the relaxation; add {_HPPC}"
        )
    return out
