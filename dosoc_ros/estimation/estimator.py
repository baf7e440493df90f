"""The one estimator interface, and the one loop that runs an estimator over recorded data.

Every SOC estimator (the EKF and DO-EKF, the Sage-Husa AEKF, Coulomb counting, MI-ELM)
follows :class:`Estimator`: it holds one filter per cell (or recorded sequence), starts
records from a rested-OCV guess, a known SOC or a restored state, advances every cell by one
sample at a time and reports its state and covariance as an :class:`EkfState`. The offline
tools, the benchmarks and the EKF node all drive estimators through this interface, so an
estimator added once (:mod:`dosoc_ros.estimation.registry`) runs everywhere.

:func:`iterate` and :func:`run` are the offline loop: each record of a padded
:class:`~dosoc_ros.data.records.SequenceBatch` starts at its known ``soc0``, else at the OCV
of its first sample, and padding steps leave a record's state untouched. Where the samples
have a gap longer than :data:`~dosoc_ros.data.records.MAX_DT_S`, the loop integrates that much
of it and widens each estimator's SOC variance by what the rest may have moved
(:func:`widen_for_gaps`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from dosoc_ros.cell.ocv import clip
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.ocv_correction import OcvCorrection
from dosoc_ros.scalars import SCALARS
from dosoc_ros.units import S_PER_H


@dataclass
class EkfState:
    """Estimator state, one entry per cell; ``p00, p01, p11`` are the covariance entries.

    ``gb0, gb1`` (SOC and V_rc per volt of a constant model voltage error) and ``gq0, gq1``
    (per unit relative capacity error) are the sensitivities the published standard deviation
    is made of, and ``innov_ms_v2`` the running mean squared innovation
    (:mod:`~dosoc_ros.estimation.std_calibration`); they never feed back into the estimate.
    ``hyst`` is the hysteresis state (-1 after discharge, +1 after charge) of a profile with
    hysteresis and ``p02, p12, p22`` its covariance with SOC and V_rc and its variance. All of
    these are zero for estimators that do not track them, and a state saved without them
    restores with zeros.
    """

    soc: np.ndarray
    vrc_v: np.ndarray
    p00: np.ndarray
    p01: np.ndarray
    p11: np.ndarray
    gb0: np.ndarray | float = 0.0
    gb1: np.ndarray | float = 0.0
    gq0: np.ndarray | float = 0.0
    gq1: np.ndarray | float = 0.0
    innov_ms_v2: np.ndarray | float = 0.0
    hyst: np.ndarray | float = 0.0
    p02: np.ndarray | float = 0.0
    p12: np.ndarray | float = 0.0
    p22: np.ndarray | float = 0.0

    def __post_init__(self) -> None:
        soc = self.soc
        if isinstance(soc, np.ndarray) and soc.ndim > 0:
            for name in OPTIONAL_FIELDS:
                value = getattr(self, name)
                if not isinstance(value, np.ndarray) or value.ndim == 0:
                    setattr(self, name, np.full(soc.shape, float(value)))

    def copy(self) -> EkfState:
        return EkfState(*(np.array(getattr(self, k)) for k in STATE_FIELDS))

    @property
    def soc_std(self) -> np.ndarray:
        return _sqrt(self.p00)

    def is_valid(self) -> np.ndarray:
        """Finite state and a positive semi-definite covariance (SOC and V_rc; the hysteresis
        state finite with a variance >= 0), per cell."""
        finite = np.isfinite(self.soc) & np.isfinite(self.vrc_v)
        finite &= np.isfinite(self.p00) & np.isfinite(self.p01) & np.isfinite(self.p11)
        finite &= np.isfinite(self.hyst) & np.isfinite(self.p22)
        psd = (self.p00 >= 0.0) & (self.p11 >= 0.0) & (self.p00 * self.p11 - self.p01**2 >= -1e-18)
        return finite & psd & (self.p22 >= 0.0)

    def merged(self, fresh: EkfState, which: np.ndarray) -> EkfState:
        """This state where ``which`` is False, ``fresh`` where it is True."""
        return EkfState(*(np.where(which, getattr(fresh, f), getattr(self, f)) for f in STATE_FIELDS))


STATE_FIELDS = tuple(EkfState.__dataclass_fields__)
#: The state fields a saved state may lack (zero for estimators that do not track them).
OPTIONAL_FIELDS = ("gb0", "gb1", "gq0", "gq1", "innov_ms_v2", "hyst", "p02", "p12", "p22")


@dataclass
class EkfOutput:
    """What one step (or, stacked over time, one run) of an estimator produces, per cell.

    Estimators without a voltage model (MI-ELM) report NaN for the voltage fields. A value,
    never changed once made; not a frozen dataclass, which costs 0.6 us more per step.
    """

    soc: np.ndarray
    #: The SOC standard deviation the estimator reports (calibrated, :mod:`.std_calibration`).
    soc_std: np.ndarray
    #: The filter's own SOC standard deviation ``sqrt(P_SOC)``, before any calibration: what
    #: the residual stage compares with the accuracy it can add (``min_filter_soc_std``).
    filter_soc_std: np.ndarray
    vrc_v: np.ndarray
    voltage_pred_v: np.ndarray
    innovation_v: np.ndarray
    innovation_var_v2: np.ndarray

    @property
    def nis(self) -> np.ndarray:
        """Normalised innovation squared; about 1 on average for a consistent filter."""
        return self.innovation_v**2 / self.innovation_var_v2


OUTPUT_FIELDS = tuple(EkfOutput.__dataclass_fields__)


#: A start counts as rested below this current, in units of the cell's capacity (C/20).
REST_C_RATE = 0.05
#: Largest SOC variance an OCV guess or a gap can mean, and the largest published: an SOC known
#: to lie anywhere from empty to full (uniform). A filter whose model has lost the cell can carry
#: more (a misfit's sensitivity grows without bound), and a soc_std of 7 would say nothing 0.29
#: does not.
MAX_SOC_VAR = 1.0 / 12.0


class Estimator(Protocol):
    """One SOC estimator per cell, all advanced together (current positive on discharge).

    ``profile`` is the cell model it runs on (None for a purely data-driven estimator).
    """

    soc_bounds: tuple[float, float]
    profile: CellProfile | None

    def initial_soc(
        self, voltage_v: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray, soh: np.ndarray
    ) -> np.ndarray:
        """SOC guessed from one sample of a rested cell (OCV lookup), within the SOC bounds."""
        ...

    def start(
        self,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        which: np.ndarray | None = None,
        rested: np.ndarray | bool = True,
        vrc0_v: np.ndarray | float = 0.0,
    ) -> None:
        """Start a record at ``soc0`` for the cells in ``which`` (default: all, sizing the estimator).

        ``known`` marks an SOC that was given rather than guessed (it starts most certain);
        a guess from a cell that was not ``rested`` (under load) starts least certain.
        ``vrc0_v`` is the RC voltage the start assumes (:func:`start_polarization_v`), for an
        estimator with that state.
        """
        ...

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Advance every cell by one sample; cells where ``active`` is False stay unchanged."""
        ...

    @property
    def state(self) -> EkfState:
        """The current state and covariance of every cell (settable, to restore a saved state)."""
        ...


class SohTracker(Protocol):
    """An online SOH per cell, fed every sample (:class:`~.capacity.RestCapacityEstimator`), and what
    it learned of the OCV curve."""

    def ocv_correction(self) -> OcvCorrection: ...

    @property
    def soh(self) -> np.ndarray: ...

    @property
    def estimated(self) -> np.ndarray:
        """Cells whose SOH comes from the data (elsewhere it is only the prior)."""
        ...

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        active: np.ndarray | None = None,
    ) -> np.ndarray: ...


def soc_from_voltage(
    profile: CellProfile,
    voltage_v: np.ndarray,
    current_a: np.ndarray,
    temperature_c: np.ndarray,
    soh: np.ndarray,
    correction: OcvCorrection | None = None,
) -> np.ndarray:
    """SOC guessed from one sample (OCV lookup): for a rested cell (:func:`is_rested`) with no RC
    voltage, for a cell under load with the polarization :func:`loaded_start` assumes; with the
    online ``correction`` of the OCV curve where one is learned.

    A cell found under load has usually been under it for a while, its polarization built up:
    taken as zero, it reads as missing charge. On the Panasonic fit records started at 20 % of
    the rows (``scripts/panasonic_start_study.py``; the test drives not read) the first SOC of
    the DO-EKF was 6.2 % off on average and up to 29 %, always low; with the steady-state
    polarization 4.1 % and 22 %.
    """
    soc = loaded_start(profile, voltage_v, current_a, temperature_c, soh)[0]
    return soc if correction is None else correction.true_soc(soc)


#: Halvings of the SOC interval [0, 1] that :func:`loaded_start` takes (to 1e-9).
START_BISECTIONS = 30


def loaded_start(
    profile: CellProfile,
    voltage_v: np.ndarray,
    current_a: np.ndarray,
    temperature_c: np.ndarray,
    soh: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """SOC and RC voltage of a start read from one sample: a rested cell (:func:`is_rested`) has
    none; a cell under load is taken as under this current since it was last full (since it was
    last empty on charge), so its RC branch has charged for the time that took:
    ``V_rc = I R1 (1 - exp(-t / (R1 C1)))`` with ``t = (1 - SOC) Q / I``, and the SOC is the one
    consistent with that polarization (bisection: the model voltage rises with the SOC both ways).

    Where the time constant is short beside a discharge (Panasonic's, tens of seconds) this is
    the steady-state ``I R1``; where it is long (NASA's fit, about 600 s) a cell some minutes
    into a discharge has built only part of it, and the steady state read it as fuller than it
    was. ``examples/nasa_B0005_cycles.csv`` cut at 20 % of each cycle, no ``soc0``, through the LOBO
    fold fitted without B0005 (``scripts/nasa_mid_starts.py``): 24.8 % mean RMSE per cycle with
    the steady state, 1.79 % so. On the Panasonic fit records cut at 20 %
    (``scripts/panasonic_start_study.py``) it is the steady state's guess to the digit.
    """
    eff = profile.effective(temperature_c, soh)
    charge_s = eff.q_eff_ah * S_PER_H / np.maximum(np.abs(current_a), 1e-12)
    tau_s = np.maximum(eff.r1_ohm * eff.c1_farad, 1e-12)
    discharging = current_a > 0.0
    steady_v = current_a * eff.r1_ohm
    rested = is_rested(current_a, profile.capacity_ah)
    low, high = np.zeros(np.shape(voltage_v)), np.ones(np.shape(voltage_v))

    def polarization_v(soc: np.ndarray) -> np.ndarray:
        under_load_s = np.where(discharging, 1.0 - soc, soc) * charge_s
        return np.where(rested, 0.0, steady_v * -np.expm1(-under_load_s / tau_s))

    for _ in range(START_BISECTIONS):
        mid = 0.5 * (low + high)
        above = profile.soc_at_voltage(voltage_v, current_a, temperature_c, soh, polarization_v(mid)) > mid
        low, high = np.where(above, mid, low), np.where(above, high, mid)
    soc = 0.5 * (low + high)
    vrc = polarization_v(soc)
    return profile.soc_at_voltage(voltage_v, current_a, temperature_c, soh, vrc), vrc


def start_polarization_v(
    estimator: Estimator,
    voltage_v: np.ndarray,
    current_a: np.ndarray,
    temperature_c: np.ndarray,
    soh: np.ndarray,
    guessed: np.ndarray,
) -> np.ndarray:
    """The RC voltage a record starts with: where its SOC was ``guessed`` from the first sample,
    the polarization that guess assumed (:func:`loaded_start`), else none.

    A guess under load reads the voltage as ``OCV - V_rc - I R0``; a filter started at ``V_rc =
    0`` would predict ``V_rc`` more voltage than it measures and, with the wide variance of that
    guess, move the SOC by ``V_rc / slope`` at its first correction (NASA, ``R1`` 0.13 Ohm at 2
    A: to an empty cell from 58 %). A given SOC says nothing of the polarization: a record that
    starts with one is taken at the start of its load.
    """
    profile = estimator.profile
    shape = np.shape(current_a)
    if profile is None:
        return np.zeros(shape)
    vrc = loaded_start(profile, voltage_v, current_a, temperature_c, np.broadcast_to(soh, shape))[1]
    return np.where(guessed, vrc, 0.0)


def batch_initial_soc(estimator: Estimator, batch: SequenceBatch) -> np.ndarray:
    """Each record's known ``soc0`` where it has one, else the OCV of its first sample."""
    from_ocv = estimator.initial_soc(
        batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh
    )
    known = batch.known_soc0
    return np.where(np.isfinite(known), np.clip(known, *estimator.soc_bounds), from_ocv)


def at_curve_end(estimator: Estimator, soc_guess: np.ndarray, rested: np.ndarray) -> np.ndarray:
    """Where a rested start's OCV guess is an end of the OCV curve: its voltage at or beyond the
    curve's top (or bottom), so the cell is full (or empty) as the profile defines SOC. Such a
    start is as good as a given SOC, and is taken as known: after a CC-CV charge the rested
    voltage sits above the curve's top, and the wide variance of a guess would let the first
    voltage corrections, where the model misfits, move a full cell's SOC (the Panasonic test
    drives from their rested full starts without a soc0: DO-EKF 1.69 % mean RMSE, 4.78 % at -20
    degC, against 0.016 % given soc0 = 1)."""
    profile = estimator.profile
    if profile is None:
        return np.zeros(np.shape(soc_guess), dtype=bool)
    low, high = profile.ocv_soc[0], profile.ocv_soc[-1]
    return np.asarray(rested, dtype=bool) & ((soc_guess <= low) | (soc_guess >= high))


def rested_at_start(estimator: Estimator, current_a: np.ndarray) -> np.ndarray:
    """Whether each cell's first sample is at rest (``|I|`` at most :data:`REST_C_RATE`), so that
    its voltage is near the OCV; a cell under load gives only a rough OCV guess."""
    profile = estimator.profile
    if profile is None:
        return np.ones(np.shape(current_a), dtype=bool)
    return is_rested(current_a, profile.capacity_ah)


def is_rested(current_a: np.ndarray, capacity_ah: np.ndarray | float) -> np.ndarray:
    """Whether a current is small enough (at most :data:`REST_C_RATE`) for the voltage to be near the OCV."""
    return np.abs(current_a) <= REST_C_RATE * capacity_ah


def start_records(estimator: Estimator, batch: SequenceBatch) -> None:
    """Start every record of ``batch`` from its first sample: its known ``soc0``, else the OCV
    of that sample, the guess taken as known where it lies at an end of the curve
    (:func:`at_curve_end`) and as a start under load where the sample is not at rest."""
    rested = rested_at_start(estimator, batch.current_a[:, 0])
    soc0 = batch_initial_soc(estimator, batch)
    known = np.isfinite(batch.known_soc0) | at_curve_end(estimator, soc0, rested)
    first = (batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0])
    vrc0 = start_polarization_v(estimator, *first, batch.soh, ~np.isfinite(batch.known_soc0))
    estimator.start(soc0, known, batch.soh, rested=rested, vrc0_v=vrc0)


def iterate(
    estimator: Estimator,
    batch: SequenceBatch,
    soc0: np.ndarray | None = None,
    capacity: SohTracker | None = None,
) -> Iterator[EkfOutput]:
    """Run ``estimator`` over every record of ``batch``, yielding each time step's outputs.

    ``soc0`` defaults to each record's known ``soc0``, else the OCV of its first sample, with
    the wide initial variance of a start under load where that sample is not at rest.
    ``capacity`` (one entry per record, e.g. :class:`~.capacity.RestCapacityEstimator`) follows
    each record's capacity online: where it holds an estimate, the record's SOH is its.
    """
    if capacity is not None:
        use_ocv_correction(estimator, capacity)
    if soc0 is None:
        start_records(estimator, batch)
    else:
        estimator.start(soc0, False, batch.soh, rested=rested_at_start(estimator, batch.current_a[:, 0]))
    samples = (batch.current_a, batch.voltage_v, batch.temperature_c, batch.dt_s)
    yield from steps(estimator, samples, batch.mask, batch.soh, capacity, batch.uncounted_ah)


def steps(
    estimator: Estimator,
    samples: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    mask: np.ndarray,
    soh: np.ndarray,
    capacity: SohTracker | None = None,
    uncounted_ah: np.ndarray | None = None,
) -> Iterator[EkfOutput]:
    """Step a started ``estimator`` over the time steps of ``samples`` (current, voltage,
    temperature, interval, each ``(n, steps)``), yielding each step's outputs: the one loop of
    :func:`iterate` and of ``dosoc estimate``'s chunks.

    ``mask`` marks the real samples; ``soh`` is each record's, replaced by ``capacity``'s where it
    holds an estimate, and after each of its anchors the estimator gets its OCV correction.
    ``uncounted_ah`` (same shape, default none) is the charge a gap before each sample may have
    moved beyond what its clipped interval counts (:func:`~dosoc_ros.data.records.uncounted_charge_ah`).
    """
    full = bool(mask.all())
    record_soh = soh
    current_a, voltage_v, temperature_c, dt_s = samples
    gaps = set() if uncounted_ah is None else set(np.flatnonzero((uncounted_ah > 0.0).any(axis=0)).tolist())
    for k in range(mask.shape[1]):
        active = None if full else mask[:, k]
        sample = (current_a[:, k], voltage_v[:, k], temperature_c[:, k], dt_s[:, k])
        if capacity is not None:
            soh = np.where(capacity.estimated, capacity.soh, record_soh)
        if k in gaps:
            widen_for_gaps(estimator, uncounted_ah[:, k], temperature_c[:, k], soh, active)
        yield estimator.step(*sample, soh, active)
        if capacity is not None and capacity.step(*sample, active).any():
            use_ocv_correction(estimator, capacity)


def widen_for_gaps(
    estimator: Estimator,
    uncounted_ah: np.ndarray,
    temperature_c: np.ndarray,
    soh: np.ndarray,
    active: np.ndarray | None = None,
) -> None:
    """Widen each cell's SOC variance by what a gap in its samples leaves unknown.

    The filters integrate at most :data:`~dosoc_ros.data.records.MAX_DT_S` of a gap, as if no
    charge moved in the rest; the charge that did lies anywhere between none and
    ``uncounted_ah`` (the larger current at the gap's ends over its unobserved time), so the SOC
    error of that assumption has mean square ``(uncounted_ah / Q_eff)^2 / 3``, which is added
    (the sum at most :data:`MAX_SOC_VAR`). The voltage after the gap then moves the SOC as far
    as it says. A data-driven estimator (no profile) is left as it is; one whose state is not
    its own to set back (Coulomb counting keeps its count beyond the SOC bounds) widens itself
    (``widen_soc_variance``).
    """
    if estimator.profile is None:
        return
    q_eff_ah = estimator.profile.effective(temperature_c, soh).q_eff_ah
    extra = (np.asarray(uncounted_ah) / q_eff_ah) ** 2 / 3.0
    if active is not None:
        extra = np.where(active, extra, 0.0)
    widen = getattr(estimator, "widen_soc_variance", None)
    if widen is not None:
        widen(extra)
        return
    state = estimator.state
    estimator.state = replace(state, p00=widened(state.p00, extra))


def widened(p00: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """``p00 + extra``, at most :data:`MAX_SOC_VAR` (never below ``p00``)."""
    return np.maximum(p00, np.minimum(p00 + extra, MAX_SOC_VAR))


def use_ocv_correction(estimator: Estimator, capacity: SohTracker) -> None:
    """Give an estimator that corrects its OCV (``ocv_correction``) what ``capacity`` learned of it."""
    if hasattr(estimator, "ocv_correction"):
        estimator.ocv_correction = capacity.ocv_correction()


def run(
    estimator: Estimator,
    batch: SequenceBatch,
    soc0: np.ndarray | None = None,
    capacity: SohTracker | None = None,
) -> EkfOutput:
    """Run ``estimator`` over ``batch``; every output is an ``(n_sequences, n_steps)`` array."""
    return stack(list(iterate(estimator, batch, soc0, capacity)))


def stack(outputs: list[EkfOutput]) -> EkfOutput:
    """Per-step outputs stacked along a new time axis (axis 1)."""
    return EkfOutput(*(np.stack([np.asarray(getattr(o, f)) for o in outputs], axis=1) for f in OUTPUT_FIELDS))


def _sqrt(variance, high: float | None = None):
    """``sqrt(clip(variance, 0, high))`` in the namespace of ``variance`` (numpy, torch or a float;
    ``high`` None: no upper bound; NaN stays NaN)."""
    if isinstance(variance, float):
        return math.sqrt(SCALARS.clip(variance, 0.0, high))
    if isinstance(variance, np.ndarray):
        return np.sqrt(clip(variance, 0.0, high))
    from array_api_compat import array_namespace

    xp = array_namespace(variance)
    return xp.sqrt(clip(variance, 0.0, high, xp))
