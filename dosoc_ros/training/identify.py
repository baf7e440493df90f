"""Identify a first-order ECM cell profile from records that carry a reference SOC.

For a grid of RC time constants ``tau`` the model

    V = OCV(SOC_ref) - (R0 + R0 k_r0_age d) I - (R1 + R1 k_r1_age d) i_tau + k_T (T - T_ref)

is linear in the OCV knot voltages (hat-function basis over SOC), R0, R0 k_r0_age, R1,
R1 k_r1_age and k_T, where ``i_tau`` is the current low-passed with ``tau`` (so
``V_rc = R1 i_tau``) and ``d = 1 - SOH``. Bounded least squares (``scipy.optimize.lsq_linear``)
solves each ``tau``; the ``tau`` with the smallest residual wins, and ``C1 = tau / R1``.
The OCV knots are parameterised as increments bounded at zero, so the table is
monotonic by construction. ``k_T`` is fitted only where temperature is not
explained by SOC (on the NASA cells it rises with discharge, so it cannot be told apart
from the OCV slope and is fixed to 0). Rest periods and current steps are what separate
OCV from resistance, so records should include them (the NASA cycles do).

Near empty the scalar-resistance model cannot fit both the loaded knee (the voltage
collapses to cutoff, a SOC-dependent resistance) and the rest after cutoff (the voltage
relaxes back up by most of a volt at the same, empty, reference SOC). The EKF's SOC
is clipped at 0, so an OCV that is too high near empty costs little, while one fitted to
the loaded knee makes the filter read the rest recovery as charge. Hence loaded samples
below ``KNEE_SOC`` are left out of the fit, and the OCV at empty is bounded below by the
median last rest voltage of the records that rest at empty (a relaxing voltage rises
towards the OCV, so it is a lower bound on it). On NASA LOBO this took the EKF's test
SOC RMSE from 0.70 / 0.97 % to 0.50 / 0.61 % on the B0005 / B0006 folds (macro 0.49 %).

With ``hysteresis_rates`` (``dosoc identify --hysteresis``) the model gains ``+ M h``, where
``h`` is the hysteresis state that the current drives for a rate ``gamma``
(:mod:`dosoc_ros.cell.ecm`); for a given ``(tau, gamma)`` it is one more linear unknown, so the
same least squares fits it: ``tau`` is searched with a mid-grid ``gamma``, then ``gamma``, then
``tau`` near the last one. The OCV
table is then the middle branch. Only records that move charge both ways (a charge and a
discharge, at any rate) tell the branches apart; a C/20 discharge and charge pair does it best.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import (
    DEFAULT_ACTIVATION_K,
    MAX_HYSTERESIS_V,
    RESISTANCE_TEMPERATURE_KEYS,
    CellProfile,
)
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.training.soh_forecast import MIN_RECORDS, SohForecastFit, soh_forecast_fit, soh_prior_fit

DEFAULT_KNOTS = np.r_[0.0, 0.02, 0.05, np.arange(0.1, 0.95, 0.05), 0.95, 0.98, 1.0]
DEFAULT_TAUS_S = np.geomspace(5.0, 2000.0, 25)
#: Hysteresis rates searched by ``--hysteresis`` (per unit SOC: 10 crosses in 10 % SOC, 300 in 0.3 %).
DEFAULT_HYSTERESIS_RATES = np.geomspace(10.0, 300.0, 9)
#: Samples whose reference SOC is at or below this carry no SOC information (Coulomb
#: counting clipped at empty: the rest after cutoff) and are left out of the fit.
EMPTY_SOC = 1e-6
#: Loaded samples at or below this reference SOC (the knee under load) are not fitted.
KNEE_SOC = 0.02
#: |I| below this C-rate counts as rest: 0.05 A for a 2 Ah cell (:func:`rest_current_a`).
REST_C_RATE = 0.025
#: What the resistance fit may return, as resistance times capacity (ohm Ah): a cell's resistance
#: goes as one over its capacity (parallel electrode area), so the bounds do too; 1 mOhm to 1 Ohm
#: for a 2 Ah cell, 10 uOhm to 10 mOhm for a 200 Ah one (:func:`resistance_bounds_ohm`). The
#: lowest is above 0 so that k_r*_age stays a finite ratio.
RESISTANCE_OHM_AH = (2e-3, 2.0)


def rest_current_a(capacity_ah: float) -> float:
    """The current (A) below which a cell of ``capacity_ah`` counts as resting."""
    return REST_C_RATE * capacity_ah


def resistance_bounds_ohm(capacity_ah: float) -> tuple[float, float]:
    """Lowest and highest R0 and R1 (ohm) the fit may return for a cell of ``capacity_ah``."""
    low, high = RESISTANCE_OHM_AH
    return low / capacity_ah, high / capacity_ah


#: Weight of the OCV curvature penalty, per sqrt(sample). Constant-current data cannot
#: tell an OCV offset from a resistance except through rests and current steps; a smooth
#: OCV carries the rest voltage at full charge into the loaded part of the curve.
DEFAULT_SMOOTHNESS = 0.01
#: R^2 of temperature on the OCV basis above which k_T is not identifiable.
TEMPERATURE_COLLINEARITY = 0.9
#: Least spread (5th to 95th percentile, degC) of the fitted samples' temperature for a k_T fit:
#: within a few degrees (a drive cycle heats a cell by about 5) the coefficient is not measured
#: but takes up whatever else differs between the records (a C/20 test beside a drive cycle drove
#: it to its -10 mV/degC bound).
MIN_TEMPERATURE_SPREAD_C = 10.0
#: The ``B`` searched where the records measure it (kelvin).
ACTIVATION_GRID_K = np.arange(0.0, 8001.0, 500.0)


@dataclass(frozen=True)
class IdentifyResult:
    """The fitted profile with what the fit says about itself.

    ``at_bounds`` names the parameters the bounded least squares left on a bound of their
    search (a sign that the records do not determine them); the reasons say why no SOH
    forecast or prior was fitted ("" where one was).
    """

    profile: CellProfile
    rmse_v: float
    tau_s: float
    fitted_temp_coeff: bool
    soh_forecast: SohForecastFit | None = None
    soh_prior: float | None = None
    forecast_reason: str = ""
    prior_reason: str = ""
    at_bounds: tuple[str, ...] = ()
    hysteresis_rmse_v: float | None = None
    #: How ``resistance_activation_k`` was set: "fitted", "assumed" (the records cannot measure
    #: it) or "given" (by the caller; 0 for a fit at one temperature of a table).
    activation_source: str = "given"
    #: Why the records cannot measure the law, where it was assumed.
    activation_reason: str = ""

    def forecast_note(self) -> str:
        """One line on the SOH forecast, for the profile's header."""
        f = self.soh_forecast
        prior = (
            f"SOH prior 1.0 ({self.prior_reason or 'no first records'})"
            if self.soh_prior is None
            else f"SOH prior {self.soh_prior:.4f}"
        )
        if f is None:
            reason = self.forecast_reason or f"fewer than {MIN_RECORDS} records with a known rest"
            return f"SOH forecast: none ({reason}); {prior}"
        return (
            f"{prior}; "
            f"SOH forecast: fade {100 * f.fade_per_record:+.3f} % per record, recovery "
            f"{100 * f.recovery_per_log_rest:.3f} % per ln(rest / {f.rest_ref_s / 3600:g} h); record "
            f"capacity error RMS {100 * f.rms_error_before:.2f} % -> {100 * f.rms_error_after:.2f} % "
            f"over {f.n_records} records"
        )


def _hat_basis(soc: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation weights: column j is the hat function of knot j."""
    eye = np.eye(len(knots))
    return np.stack([np.interp(soc, knots, eye[j]) for j in range(len(knots))], axis=1)


def _curvature(knots: np.ndarray) -> np.ndarray:
    """Rows giving the change of slope at each interior knot (a smoothness penalty)."""
    h = np.diff(knots)
    rows = np.zeros((len(knots) - 2, len(knots)))
    for j in range(1, len(knots) - 1):
        rows[j - 1, j - 1] = 1.0 / h[j - 1]
        rows[j - 1, j] = -1.0 / h[j - 1] - 1.0 / h[j]
        rows[j - 1, j + 1] = 1.0 / h[j]
    return rows * np.sqrt(h[:-1] * h[1:])[:, None]


def _low_pass(batch: SequenceBatch, tau_s: float | np.ndarray) -> np.ndarray:
    """Current through a first-order lag with time constant ``tau_s`` (one, or one per sample)."""
    a = np.exp(-batch.dt_s / tau_s)
    out = np.empty_like(batch.current_a)
    state = np.zeros(batch.n_sequences)
    for k in range(batch.n_steps):
        state = a[:, k] * state + (1.0 - a[:, k]) * batch.current_a[:, k]
        out[:, k] = state
    return out


def hysteresis_states(batch: SequenceBatch, rate: float | np.ndarray, q_eff_ah: np.ndarray) -> np.ndarray:
    """The hysteresis state at every sample for ``rate``, each record starting between the branches.

    ``q_eff_ah`` is each sample's capacity (broadcast against the batch).
    """
    moved = ecm.charge_fraction(batch.current_a, batch.dt_s, np.broadcast_to(q_eff_ah, batch.current_a.shape))
    b = ecm.hysteresis_factor(moved, rate)
    out = np.empty_like(batch.current_a)
    state = np.zeros(batch.n_sequences)
    for k in range(batch.n_steps):
        state = ecm.hysteresis_after(state, batch.current_a[:, k], b[:, k])
        out[:, k] = state
    return out


def _empty_rest_floor(batch: SequenceBatch, rest_a: float) -> float:
    """Median over records of the last rest voltage at empty reference SOC (0 if none).

    After a discharge the voltage relaxes upwards towards the OCV, so the last rest sample
    at empty is a lower bound on OCV(0); the median keeps one odd record from setting it.
    """
    rest_empty = batch.mask & (batch.soc_true <= EMPTY_SOC) & (np.abs(batch.current_a) < rest_a)
    has = rest_empty.any(axis=1)
    if not has.any():
        return 0.0
    last = batch.n_steps - 1 - np.argmax(rest_empty[:, ::-1], axis=1)
    return float(np.median(batch.voltage_v[np.flatnonzero(has), last[has]]))


def fit_mask(batch: SequenceBatch, rest_a: float) -> np.ndarray:
    """The samples the voltage fit uses: real, above empty, and not under load (``rest_a`` or
    more) in the knee."""
    loaded = np.abs(batch.current_a) >= rest_a
    return batch.mask & (batch.soc_true > EMPTY_SOC) & ~(loaded & (batch.soc_true <= KNEE_SOC))


def model_voltage(profile: CellProfile, batch: SequenceBatch) -> np.ndarray:
    """The fit's voltage model at the reference SOC of ``batch``, from the fitted ``profile``:
    what :func:`identify_profile` minimised, so held-out records can be scored the same way.

    A profile with temperature tables or an Arrhenius law is scored with each sample's own R0,
    R1, C1 and OCV; one whose resistances are continued beyond its fitted temperatures, with
    them continued there (and, as the fit had them, unchanged within)."""
    hysteresis = 0.0
    if profile.has_hysteresis:
        params = profile.effective(batch.temperature_c, batch.soh[:, None])
        hysteresis = params.hysteresis_v * hysteresis_states(batch, profile.hysteresis_rate, params.q_eff_ah)
    if profile.has_temperature_tables or profile.has_temperature_law:
        return _per_sample_model_voltage(profile, batch) + hysteresis
    d = 1.0 - batch.soh[:, None]
    beyond = (
        ecm.extrapolation_factor(profile, batch.temperature_c) if profile.extrapolates_resistances else 1.0
    )
    tau_s = profile.r1_ohm * profile.c1_farad * beyond
    ocv = np.interp(batch.soc_true, profile.ocv_soc, profile.ocv_v)
    r0 = profile.r0_ohm * (1.0 + profile.k_r0_age * d) * beyond
    r1 = profile.r1_ohm * (1.0 + profile.k_r1_age * d) * beyond
    temperature_term = profile.temp_coeff_v_per_c * (batch.temperature_c - profile.t_ref_c)
    return ocv - r0 * batch.current_a - r1 * _low_pass(batch, tau_s) + temperature_term + hysteresis


def _per_sample_model_voltage(profile: CellProfile, batch: SequenceBatch) -> np.ndarray:
    """:func:`model_voltage` with the parameters of every sample's temperature."""
    params = profile.effective(batch.temperature_c, batch.soh[:, None])
    i_tau = _low_pass(batch, params.r1_ohm * params.c1_farad)
    soc = np.clip(batch.soc_true, 0.0, 1.0)
    return profile.terminal_voltage(
        soc, params.r1_ohm * i_tau, batch.current_a, batch.temperature_c, params.r0_ohm
    )


def sample_temperature_range(records: list[Record]) -> tuple[float, ...]:
    """The lowest and highest cell temperature of the records' samples (a profile's
    ``fit_temperature_c``); empty where no sample has one."""
    temperatures = np.concatenate([r.temperature_c for r in records])
    temperatures = temperatures[np.isfinite(temperatures)]
    if not len(temperatures):
        return ()
    return round(float(temperatures.min()), 2), round(float(temperatures.max()), 2)


def arrhenius_factor(temperature_c: np.ndarray, t_ref_c: float, activation_k: float) -> np.ndarray:
    """``exp(B (1 / T - 1 / T_ref))`` per sample, 1 where the temperature is not finite
    (:func:`dosoc_ros.cell.ecm.effective`'s law of R0 and R1)."""
    if not activation_k:
        return np.ones_like(temperature_c)
    inverse = 1.0 / (temperature_c + ecm.ZERO_C_K) - 1.0 / (t_ref_c + ecm.ZERO_C_K)
    return np.where(np.isfinite(inverse), np.exp(activation_k * np.nan_to_num(inverse)), 1.0)


def extrapolated(profile: CellProfile, activation_k: float) -> CellProfile:
    """``profile`` with its resistances continued by the Arrhenius law of ``activation_k`` beyond
    the temperatures it was fitted at (``extrapolation_activation_k``), where it has no temperature
    law of its own and knows those temperatures; else ``profile`` itself."""
    own_law = profile.has_temperature_law or any(getattr(profile, k) for k in RESISTANCE_TEMPERATURE_KEYS)
    if not activation_k or own_law or not profile.fit_temperature_c:
        return profile
    return profile.replace(extrapolation_activation_k=float(activation_k))


def bounds_hit(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: list[str]) -> list[str]:
    """Names of the parameters within a relative 1e-6 of a bound of their search."""
    scale = np.maximum(np.abs(x), 1e-9)
    hit = (np.abs(x - lower) <= 1e-6 * scale) | (np.abs(upper - x) <= 1e-6 * scale)
    return [name for name, h in zip(names, hit, strict=True) if h]


def identify_profile(
    records: list[Record],
    nominal_capacity_ah: float,
    t_ref_c: float = 25.0,
    knots: np.ndarray = DEFAULT_KNOTS,
    taus_s: np.ndarray = DEFAULT_TAUS_S,
    smoothness: float = DEFAULT_SMOOTHNESS,
    name: str = "identified",
    temp_coeff: bool = True,
    hysteresis_rates: np.ndarray | None = None,
    activation_k: float | None = None,
) -> IdentifyResult:
    """Fit OCV table, R0, R1, C1 (with SOH dependence), k_T and the resistances' Arrhenius law
    where identifiable, and the SOH forecast where the records carry their rests
    (:mod:`dosoc_ros.training.soh_forecast`).

    ``temp_coeff=False`` never fits k_T (a fit at one temperature, whose tables carry it);
    ``hysteresis_rates`` fits a hysteresis half-gap and picks its rate from them;
    ``activation_k`` sets the law's ``B`` (kelvin, 0: none) instead of fitting it where the
    temperatures spread and are not tied to SOC (the test of k_T) and assuming
    :data:`DEFAULT_ACTIVATION_K` elsewhere. With the law, R0 and R1 are their values at ``t_ref_c``.
    """
    if not records:
        raise ValueError("identify needs at least one record")
    if any(r.soc_true is None for r in records):
        missing = [r.name for r in records if r.soc_true is None][:5]
        raise ValueError(f"identify needs a reference SOC (soc_true) in every record; missing in {missing}")
    batch = SequenceBatch.from_records(records)
    rest_a = rest_current_a(nominal_capacity_ah)
    mask = fit_mask(batch, rest_a)
    ocv_floor = _empty_rest_floor(batch, rest_a)
    soc = batch.soc_true[mask]
    current = batch.current_a[mask]
    d = np.broadcast_to(1.0 - batch.soh[:, None], mask.shape)[mask]
    temp = batch.temperature_c[mask] - t_ref_c
    volt = batch.voltage_v[mask]
    # Knot voltages as v_0 plus non-negative increments: a monotonic OCV by construction.
    cumulative = np.tril(np.ones((len(knots), len(knots))))
    basis = _hat_basis(soc, knots) @ cumulative

    temp_fit = np.linalg.lstsq(basis, temp, rcond=None)[0]
    r2 = 1.0 - np.var(temp - basis @ temp_fit) / max(np.var(temp), 1e-12)
    spread_c = float(np.subtract(*np.percentile(temp, [95, 5]))) if len(temp) else 0.0
    measured = r2 < TEMPERATURE_COLLINEARITY and spread_c >= MIN_TEMPERATURE_SPREAD_C
    fit_kt = temp_coeff and measured
    if activation_k is None:
        activation, source = DEFAULT_ACTIVATION_K, "fitted" if measured else "assumed"
    else:
        activation, source = float(activation_k), "given"
    reason = ""
    if source == "assumed":
        reason = (
            f"their temperatures spread over {spread_c:.1f} degC only"
            if spread_c < MIN_TEMPERATURE_SPREAD_C
            else f"their temperature follows SOC (R^2 {r2:.2f})"
        )
    laws: dict[float, np.ndarray] = {}

    def law(b: float) -> np.ndarray:
        if b not in laws:
            laws[b] = arrhenius_factor(batch.temperature_c, t_ref_c, b)
        return laws[b]

    n_knots = len(knots)
    n_fixed = 4 + int(fit_kt)
    q_eff = nominal_capacity_ah * batch.soh[:, None]

    def solve(tau: float, hysteresis: np.ndarray | None, b: float) -> tuple:
        """Bounded least squares at one time constant, hysteresis column and Arrhenius ``b``:
        (rmse, tau, x, bounds). With C1 held, R1's law moves the time constant with it."""
        n_extra = n_fixed + int(hysteresis is not None)
        smooth_rows = np.hstack(
            [
                smoothness * np.sqrt(len(volt)) * _curvature(knots) @ cumulative,
                np.zeros((n_knots - 2, n_extra)),
            ]
        )
        f_all = law(b)
        f = f_all[mask]
        i_tau = (_low_pass(batch, tau * f_all) if b else _low_pass(batch, float(tau)))[mask] * f
        i0 = current * f
        columns = [basis, -i0[:, None], -(i0 * d)[:, None], -i_tau[:, None], -(i_tau * d)[:, None]]
        if fit_kt:
            columns.append(temp[:, None])
        if hysteresis is not None:
            columns.append(hysteresis[:, None])
        design = np.vstack([np.hstack(columns), smooth_rows])
        # v_0 >= the rest floor at empty; resistances and their (non-negative) aging terms
        # have a floor so that k_r*_age = aging term / resistance stays a finite ratio.
        r_min, r_max = resistance_bounds_ohm(nominal_capacity_ah)
        extra_lower = [*([-0.01] if fit_kt else []), *([0.0] if hysteresis is not None else [])]
        extra_upper = [*([0.01] if fit_kt else []), *([MAX_HYSTERESIS_V] if hysteresis is not None else [])]
        lower = np.r_[ocv_floor, np.zeros(n_knots - 1), r_min, 0.0, r_min, 0.0, *extra_lower]
        upper = np.r_[
            max(10.0, ocv_floor + 1.0), np.full(n_knots - 1, 10.0), r_max, np.inf, r_max, np.inf, *extra_upper
        ]
        sol = lsq_linear(
            design, np.r_[volt, np.zeros(len(smooth_rows))], bounds=(lower, upper), method="bvls"
        )
        rmse = float(np.sqrt(np.mean(sol.fun[: len(volt)] ** 2)))
        return rmse, float(tau), sol.x, lower[n_knots:], upper[n_knots:]

    def best_tau(hysteresis: np.ndarray | None, taus: np.ndarray) -> tuple:
        return min((solve(tau, hysteresis, activation) for tau in taus), key=lambda fit: fit[0])

    def near(tau: float) -> np.ndarray:
        i = int(np.argmin(np.abs(np.asarray(taus_s) - tau)))
        return taus_s[max(i - 3, 0) : i + 4]

    best = best_tau(None, taus_s)
    if source == "fitted":
        # The law at the best time constant, then the time constant near it (the law moves it).
        activation = float(min(ACTIVATION_GRID_K, key=lambda b: solve(best[1], None, float(b))[0]))
        best = best_tau(None, near(best[1]))
    rate, plain_rmse = 0.0, None
    if hysteresis_rates is not None and len(hysteresis_rates):
        # Without hysteresis the RC branch stands in for it (a longer time constant), so the time
        # constant is searched again with a mid-grid rate, then the rate, then the time constant
        # near the last one.
        columns = {float(g): hysteresis_states(batch, float(g), q_eff)[mask] for g in hysteresis_rates}
        rates = sorted(columns)
        plain_rmse, best = best[0], best_tau(columns[rates[len(rates) // 2]], taus_s)
        rate = min(rates, key=lambda g: solve(best[1], columns[g], activation)[0])
        best = best_tau(columns[rate], near(best[1]))
    rmse, tau, x, lower_rest, upper_rest = best
    names = ["r0_ohm", "k_r0_age", "r1_ohm", "k_r1_age", *(["temp_coeff_v_per_c"] if fit_kt else [])]
    at_bounds = bounds_hit(x[n_knots : n_knots + n_fixed], lower_rest[:n_fixed], upper_rest[:n_fixed], names)
    at_bounds = [n for n in at_bounds if not n.startswith("k_r")]  # no aging is a valid answer
    if len(taus_s) > 1 and tau in (float(taus_s[0]), float(taus_s[-1])):
        at_bounds.append("rc_time_constant_s")
    hysteresis_v = float(x[n_knots + n_fixed]) if plain_rmse is not None else 0.0
    if hysteresis_v > 0.0 and rate in (float(min(hysteresis_rates)), float(max(hysteresis_rates))):
        at_bounds.append("hysteresis_rate")
    # bvls may return increments a rounding error below 0; clip so the table is monotonic.
    ocv_v = np.cumsum(np.r_[x[0], np.maximum(x[1:n_knots], 0.0)])
    r0, r0_age, r1, r1_age = x[n_knots : n_knots + 4]
    profile = CellProfile(
        name=name,
        description=f"Identified from {len(records)} records by dosoc identify "
        f"(fit RMSE {1000 * rmse:.1f} mV).",
        capacity_ah=float(nominal_capacity_ah),
        r0_ohm=float(r0),
        r1_ohm=float(r1),
        c1_farad=float(tau / r1),
        temp_coeff_v_per_c=float(x[n_knots + 4]) if fit_kt else 0.0,
        t_ref_c=float(t_ref_c),
        ocv_soc=tuple(float(s) for s in knots),
        ocv_v=tuple(float(v) for v in ocv_v),
        k_r0_age=float(r0_age / r0),
        k_r1_age=float(r1_age / r1),
        hysteresis_v=hysteresis_v,
        hysteresis_rate=rate if hysteresis_v > 0.0 else 0.0,
        resistance_activation_k=activation,
        fit_temperature_c=sample_temperature_range(records),
    )
    forecast, forecast_reason = soh_forecast_fit(records, nominal_capacity_ah)
    if forecast is not None:
        profile = profile.replace(**forecast.profile_fields())
    prior, prior_reason = soh_prior_fit(records, nominal_capacity_ah)
    if prior is not None:
        profile = profile.replace(soh_prior=prior)
    return IdentifyResult(
        profile,
        rmse,
        tau,
        fit_kt,
        forecast,
        prior,
        forecast_reason,
        prior_reason,
        tuple(at_bounds),
        plain_rmse,
        source,
        reason,
    )


@dataclass(frozen=True)
class HysteresisFit:
    """A profile with hysteresis fitted on what it left unexplained, and the fit's voltage RMSE."""

    profile: CellProfile
    rmse_before_v: float
    rmse_after_v: float


def fit_hysteresis(
    profile: CellProfile, records: list[Record], rates: np.ndarray = DEFAULT_HYSTERESIS_RATES
) -> HysteresisFit:
    """Hysteresis fitted on the voltage a fitted profile leaves, every other parameter held.

    For a profile fitted without hysteresis (e.g. with temperature tables), the OCV sits near
    the branch the records spent most time on; the residual is then ``M (h - mean h)``, so
    ``M`` and an offset are fitted together for each rate and the offset moves the whole OCV
    (every table row) to the middle branch. Records that never charge leave ``M`` at 0.
    """
    plain = profile.replace(hysteresis_v=0.0, hysteresis_rate=0.0, hysteresis_v_at_t=())
    batch = SequenceBatch.from_records(records)
    mask = fit_mask(batch, rest_current_a(profile.capacity_ah))
    residual = (batch.voltage_v - model_voltage(plain, batch))[mask]
    q_eff = plain.effective(batch.temperature_c, batch.soh[:, None]).q_eff_ah
    before = float(np.sqrt(np.mean(residual**2)))
    best = (before, 0.0, 0.0, 0.0)
    for rate in rates:
        h = hysteresis_states(batch, float(rate), q_eff)[mask]
        (m, offset), *_ = np.linalg.lstsq(np.c_[h, np.ones_like(h)], residual, rcond=None)
        m = float(np.clip(m, 0.0, MAX_HYSTERESIS_V))
        offset = float(np.mean(residual - m * h))
        rmse = float(np.sqrt(np.mean((residual - m * h - offset) ** 2)))
        if rmse < best[0]:
            best = (rmse, m, float(rate), offset)
    rmse, m, rate, offset = best
    if m <= 0.0:
        return HysteresisFit(plain, before, before)
    fitted = plain.replace(
        hysteresis_v=m,
        hysteresis_rate=rate,
        ocv_v=tuple(v + offset for v in plain.ocv_v),
        ocv_v_at_t=tuple(tuple(v + offset for v in row) for row in plain.ocv_v_at_t),
    )
    return HysteresisFit(fitted, before, rmse)
