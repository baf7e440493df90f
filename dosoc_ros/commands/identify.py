"""``dosoc identify``: fit a cell profile (OCV, R0, R1, C1, k_T, SOH forecast) from training data only.

It prints how well the profile fits, per file and per temperature, on the training records
and on the validation records (``--val``, scored only: they take no part in the fit), and a
warning for each implausible result, naming the data that would fix it. A capacity that the
data contradict is reported in one line; ``--capacity-ah auto`` takes the data's.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from dosoc_ros.cell.profile import DEFAULT_ACTIVATION_K
from dosoc_ros.commands.arg_types import AUTO, activation_k, activation_or_auto, capacity_or_auto
from dosoc_ros.commands.training_args import add_data_arguments, training_data
from dosoc_ros.data.records import MAX_DT_S
from dosoc_ros.files import FileFormatError
from dosoc_ros.provenance import provenance
from dosoc_ros.training.capacity_check import CapacityMeasure, capacity_line, measure_capacity
from dosoc_ros.training.datasets import TrainingData
from dosoc_ros.training.fit_quality import (
    VoltageFitTable,
    assumed_law_warning,
    beyond_fit_words,
    capacity_slope_warning,
    check_fit_samples,
    data_warnings,
    error_warnings,
    fit_warnings,
    law_line,
    table_bound_warnings,
    voltage_fit_table,
)
from dosoc_ros.training.identify import (
    DEFAULT_HYSTERESIS_RATES,
    DEFAULT_TAUS_S,
    MIN_TEMPERATURE_SPREAD_C,
    IdentifyResult,
    extrapolated,
    fit_hysteresis,
    identify_profile,
    rest_current_a,
)
from dosoc_ros.training.identify_rests import RestIdentifyResult, identify_from_rests
from dosoc_ros.training.identify_temperature import TemperatureIdentifyResult, identify_over_temperature

#: Default of ``--capacity-ah``: the rating of the built-in cells.
DEFAULT_CAPACITY_AH = 2.0
#: The ways ``--by-temperature`` fits temperature tables.
BY_TEMPERATURE = ("drive", "rests")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a cell profile from training data",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_data_arguments(p, cell_required=False)
    p.add_argument(
        "--capacity-ah",
        type=capacity_or_auto,
        default=None,
        metavar="AH|auto",
        help=f"nominal capacity of the cell (default {DEFAULT_CAPACITY_AH:g}); auto: what the training "
        "files' first records deliver",
    )
    p.add_argument("--t-ref-c", type=float, default=25.0, help="reference temperature of the profile")
    p.add_argument(
        "--by-temperature",
        choices=BY_TEMPERATURE,
        default=None,
        help="fit temperature tables: drive (one ECM fit per temperature of the records) or rests "
        "(OCV from the ends of long rests, e.g. HPPC or C/20 tests, then resistances with that OCV held)",
    )
    p.add_argument(
        "--hysteresis",
        action="store_true",
        help="also fit one-state hysteresis (half the charge/discharge OCV gap and its rate), for "
        "flat-OCV cells such as LFP; needs records that charge as well as discharge (with "
        "--by-temperature: fitted after the tables, which it then holds)",
    )
    p.add_argument(
        "--activation-k",
        type=activation_or_auto,
        default=AUTO,
        metavar="K|auto",
        help="the resistances' Arrhenius law, B = E_a / R in kelvin (R0 and R1 scale by exp(B (1/T - "
        f"1/T_ref))); auto (default): fitted where the records' temperatures spread over "
        f"{MIN_TEMPERATURE_SPREAD_C:g} degC and are not tied to SOC, else {DEFAULT_ACTIVATION_K:g} K "
        "assumed (a warning says so); 0: resistances held constant. Not with --by-temperature, whose "
        "tables carry the temperature",
    )
    p.add_argument(
        "--extrapolation-k",
        type=activation_k,
        default=DEFAULT_ACTIVATION_K,
        metavar="K",
        help="for a profile without a temperature law of its resistances (--activation-k 0, or "
        "--by-temperature tables): the B they follow beyond the training records' temperatures, "
        "exp(B (1/T - 1/T_end)) from the nearer end of that range, instead of holding that end's values "
        f"(default {DEFAULT_ACTIVATION_K:g} K; 0: held)",
    )
    p.add_argument("--name", default="identified")
    p.add_argument("-o", "--output", required=True, help="cell profile YAML to write")
    p.set_defaults(func=run)


def load_data(args: argparse.Namespace) -> tuple[TrainingData, float]:
    """The records, read with the capacity they are fitted with (measured first for ``auto``)."""
    if args.capacity_ah != AUTO:
        capacity_ah = DEFAULT_CAPACITY_AH if args.capacity_ah is None else args.capacity_ah
        return training_data(args, capacity_ah=capacity_ah, val_required=False), capacity_ah
    if args.dataset is not None:
        raise FileFormatError(
            f"--capacity-ah {AUTO} measures the capacity of CSV training files; the built-in data sets' "
            f"cells are rated {DEFAULT_CAPACITY_AH:g} Ah"
        )
    if args.reference_soc0 is not None:
        raise FileFormatError(
            f"--capacity-ah {AUTO} reads the capacity from the files' reference SOC, and one counted "
            "with --reference-soc0 holds none (it is counted against the capacity): give the capacity in "
            "Ah, e.g. the charge a full discharge from full to the cut-off delivers"
        )
    # The first records' capacity does not depend on the capacity they are read with.
    probe = training_data(args, capacity_ah=DEFAULT_CAPACITY_AH, val_required=False, capacity_known=False)
    if gaps := probe.notes.gaps_clipped:
        raise FileFormatError(
            f"--capacity-ah {AUTO}: {sum(gaps.values())} gap(s) longer than {MAX_DT_S:.0f} s in "
            f"{', '.join(gaps)} hide charge the current does not count, so the capacity the files deliver "
            "would come out short; give it in Ah (or log the tests faster)"
        )
    measure = measure_capacity(probe.train)
    if measure.capacity_ah is None:
        raise FileFormatError(
            f"--capacity-ah {AUTO}: the training files do not measure a capacity ({measure.basis}); "
            "give it in Ah"
        )
    return training_data(args, capacity_ah=measure.capacity_ah, val_required=False), measure.capacity_ah


def run(args: argparse.Namespace) -> int:
    data, capacity_ah = load_data(args)
    try:
        check_fit_samples(data.train, capacity_ah)
    except ValueError as exc:
        raise FileFormatError(f"identify: {exc}") from exc
    if args.by_temperature:
        if args.activation_k != AUTO:
            raise FileFormatError(
                f"identify: --activation-k with --by-temperature {args.by_temperature}: the tables carry "
                "the resistances' temperature dependence; give one or the other"
            )
        return run_tabulated(args, data, capacity_ah)
    rates = DEFAULT_HYSTERESIS_RATES if _fits_hysteresis(args, data, capacity_ah) else None
    result = identify_profile(
        data.train,
        capacity_ah,
        t_ref_c=args.t_ref_c,
        name=args.name,
        hysteresis_rates=rates,
        activation_k=None if args.activation_k == AUTO else args.activation_k,
    )
    result = dataclasses.replace(result, profile=extrapolated(result.profile, args.extrapolation_k))
    table = voltage_fit_table(result.profile, data.train, data.val)
    measure = measure_capacity(data.train)
    warnings = fit_warnings(result, table) + _data_warnings(args, data, capacity_ah, measure)
    warnings += [line] if (line := assumed_law_warning(result)) else []
    warnings += [line] if (line := capacity_slope_warning(result.profile, data.train)) else []
    capacity = capacity_line(
        measure,
        capacity_ah,
        capacity_ah,
        result.soh_prior,
        result.prior_reason,
        auto_allowed=args.dataset is None,
    )
    if args.capacity_ah == AUTO:
        capacity = f"capacity: capacity_ah {capacity_ah:.3f} Ah, what the data deliver ({measure.basis})"
    # With a prior the first records count what they deliver; without one they do not.
    kind = "note" if result.soh_prior is not None or args.capacity_ah == AUTO else "warning"
    result.profile.save(args.output, header=_header(data, result, table, capacity, kind, warnings))
    print(
        f"dosoc identify: {args.output} "
        f"(fit RMSE {1000 * result.rmse_v:.1f} mV over {len(data.train)} records; {result.forecast_note()})"
    )
    print("\n".join([*table.lines(), _parameters(result)]))
    if capacity is not None:
        print(f"dosoc identify: {kind}: {capacity}", file=sys.stderr)
    if not data.val:
        print(
            "dosoc identify: note: no --val files, so the fit is scored on its training records only",
            file=sys.stderr,
        )
    for line in warnings:
        print(f"dosoc identify: warning: {line}", file=sys.stderr)
    return 0


def run_tabulated(args: argparse.Namespace, data: TrainingData, capacity_ah: float) -> int:
    """``--by-temperature``: a profile with temperature tables, scored per file and temperature."""
    drive = args.by_temperature == "drive"
    hysteresis_fitted = _fits_hysteresis(args, data, capacity_ah)
    rates = DEFAULT_HYSTERESIS_RATES if hysteresis_fitted and drive else None
    try:
        if drive:
            result = identify_over_temperature(
                data.train, capacity_ah, t_ref_c=args.t_ref_c, name=args.name, hysteresis_rates=rates
            )
        else:
            result = identify_from_rests(data.train, capacity_ah, t_ref_c=args.t_ref_c, name=args.name)
    except ValueError as exc:
        raise FileFormatError(f"identify --by-temperature {args.by_temperature}: {exc}") from exc
    profile, hysteresis = extrapolated(result.profile, args.extrapolation_k), []
    if hysteresis_fitted and drive:
        hysteresis = [_tabled_hysteresis(profile, result)]
    elif hysteresis_fitted:
        fit = fit_hysteresis(profile, data.train)
        profile = fit.profile
        hysteresis = [
            f"Hysteresis (fitted with the tables held): half-gap {1000 * profile.hysteresis_v:.1f} mV "
            f"at rate {profile.hysteresis_rate:.0f} per unit SOC; fit RMSE "
            f"{1000 * fit.rmse_before_v:.1f} -> {1000 * fit.rmse_after_v:.1f} mV"
        ]
    table = voltage_fit_table(profile, data.train, data.val)
    per_row = _row_warnings(result, table) if drive else table_bound_warnings(profile, DEFAULT_TAUS_S)
    warnings = list(dict.fromkeys(error_warnings(table) + per_row))
    warnings += _data_warnings(args, data, capacity_ah, measure_capacity(data.train))
    warnings += [line] if (line := capacity_slope_warning(profile, data.train)) else []
    prov = provenance()
    rows = _table_rows(result) + hysteresis
    if profile.extrapolates_resistances:
        rows.append(f"Resistances: the tables{beyond_fit_words(profile)}")
    header = "\n".join(
        [
            f"Written by: {prov['command']}",
            f"Revision: {prov['git_revision']}  ({prov['created_utc']})",
            f"Fitted on: {data.description}",
            *rows,
            *([f"Validation voltage RMSE: {1000 * table.total.val_rmse_v:.1f} mV"] if data.val else []),
            *[f"Warning: {w}" for w in warnings],
        ]
    )
    profile.save(args.output, header=header)
    temps = ", ".join(f"{t:g}" for t in profile.table_temperature_c)
    print(f"dosoc identify: {args.output} (tables at {temps} degC; worst row {1000 * result.rmse_v:.1f} mV)")
    print("\n".join([*table.lines(), *rows]))
    for line in warnings:
        print(f"dosoc identify: warning: {line}", file=sys.stderr)
    return 0


def _tabled_hysteresis(profile, result: TemperatureIdentifyResult) -> str:
    """One line on the hysteresis each temperature's fit found and what the profile took."""
    each = ", ".join(
        f"{fit.temperature_c:g} degC {1000 * fit.result.profile.hysteresis_v:.1f} mV" for fit in result.fits
    )
    return (
        f"Hysteresis: half-gap per temperature {each}, at rate {profile.hysteresis_rate:.0f} per unit SOC "
        "(the median of the temperatures that found one)"
    )


def _table_rows(result: TemperatureIdentifyResult | RestIdentifyResult) -> list[str]:
    """One line per table temperature: its parameters and its own fit error."""
    p = result.profile
    lines = []
    for k, t in enumerate(p.table_temperature_c):
        tau = p.r1_ohm_at_t[k] * p.c1_farad_at_t[k]
        lines.append(
            f"{t:7.2f} degC: R0 {1000 * p.r0_ohm_at_t[k]:.1f} mOhm, R1 {1000 * p.r1_ohm_at_t[k]:.1f} mOhm, "
            f"RC time constant {tau:.1f} s, OCV {p.ocv_v_at_t[k][0]:.3f}-{p.ocv_v_at_t[k][-1]:.3f} V, "
            f"fit RMSE {1000 * result.row_rmse_v[k]:.1f} mV"
        )
    return lines


def _row_warnings(result, table: VoltageFitTable) -> list[str]:
    """The per-temperature fits' own warnings (drive-cycle fits), each with its temperature."""
    shared = set(error_warnings(table))
    out = []
    for fit in getattr(result, "fits", ()):
        out += [
            f"at {fit.temperature_c:g} degC: {w}" for w in fit_warnings(fit.result, table) if w not in shared
        ]
    return out


def _data_warnings(
    args: argparse.Namespace, data: TrainingData, capacity_ah: float, measure: CapacityMeasure
) -> list[str]:
    """What the training data leave out (:func:`data_warnings`, hysteresis), and a default capacity
    that nothing in them measured."""
    out = data_warnings(data.train, capacity_ah) + _hysteresis_warnings(args, data, capacity_ah)
    if args.capacity_ah is None and args.dataset is None and measure.capacity_ah is None:
        out.append(
            f"capacity_ah is the default {DEFAULT_CAPACITY_AH:g} Ah (the built-in cells' rating), and the "
            "training files do not measure one (no first record discharges most of its SOC): give the "
            "cell's capacity with --capacity-ah"
        )
    return out


def _fits_hysteresis(args: argparse.Namespace, data: TrainingData, capacity_ah: float) -> bool:
    """``--hysteresis``, on records of which one charges at least (else the branches cannot be told
    apart, and a half-gap fitted anyway takes up other misfit: it is left at 0)."""
    rest_a = rest_current_a(capacity_ah)
    return args.hysteresis and any(np.any(r.current_a <= -rest_a) for r in data.train)


def _hysteresis_warnings(args: argparse.Namespace, data: TrainingData, capacity_ah: float) -> list[str]:
    """Hysteresis asked for on records that never charge: the branches cannot be told apart."""
    if not args.hysteresis or _fits_hysteresis(args, data, capacity_ah):
        return []
    return [
        "--hysteresis: no training record charges (negative current), so the charge branch is not "
        "seen and the half-gap is not identifiable: it is left at 0; add a C/20 charge or a drive cycle "
        "with charging"
    ]


def _parameters(result: IdentifyResult) -> str:
    """The fitted values a reader checks first, in the units a datasheet gives."""
    p = result.profile
    kt = f"{1000 * p.temp_coeff_v_per_c:+.2f} mV/degC" if result.fitted_temp_coeff else "not identifiable (0)"
    hysteresis = ""
    if result.hysteresis_rmse_v is not None:
        hysteresis = (
            f", hysteresis half-gap {1000 * p.hysteresis_v:.1f} mV at rate {p.hysteresis_rate:.0f} "
            f"per unit SOC (fit RMSE {1000 * result.hysteresis_rmse_v:.1f} mV without it)"
        )
    return (
        f"R0 {1000 * p.r0_ohm:.1f} mOhm, R1 {1000 * p.r1_ohm:.1f} mOhm at {p.t_ref_c:g} degC, "
        f"RC time constant {result.tau_s:.1f} s, temperature coefficient {kt}, {law_line(result)}, "
        f"OCV {p.ocv_v[0]:.3f}-{p.ocv_v[-1]:.3f} V, capacity_ah {p.capacity_ah:.3f}{hysteresis}"
    )


def _header(
    data: TrainingData,
    result: IdentifyResult,
    table: VoltageFitTable,
    capacity: str | None,
    capacity_kind: str,
    warnings: list[str],
) -> str:
    """The comment block of the profile: how it was made and how well it fits."""
    prov = provenance()
    kt_note = "fitted" if result.fitted_temp_coeff else "not identifiable (fixed to 0)"
    val = table.total.val_rmse_v
    lines = [
        f"Written by: {prov['command']}",
        f"Revision: {prov['git_revision']}  ({prov['created_utc']})",
        f"Fitted on: {data.description}",
        f"Voltage fit RMSE: {1000 * result.rmse_v:.1f} mV, RC time constant {result.tau_s:.1f} s, "
        f"temperature coefficient {kt_note}, {law_line(result)}",
    ]
    if data.val:
        lines.append(f"Validation voltage RMSE: {1000 * val:.1f} mV over {len(data.val)} records")
    lines.append(result.forecast_note())
    lines += [f"{capacity_kind.capitalize()}: {capacity}"] if capacity else []
    lines += [f"Warning: {w}" for w in warnings]
    return "\n".join(lines)
