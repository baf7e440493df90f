"""The EKF of Appendix B.9, batched: every array has one entry per sequence (or cell).

State ``x = [SOC, V_rc]``. At each sample ``k`` the filter predicts over
``dt_k = t_k - t_{k-1}`` with the current ``I_k`` (positive on discharge), then corrects
with the voltage ``V_k``::

    SOC-  = clip(SOC - dt I / (3600 Q_eff))        V_rc- = a V_rc + (1 - a) R1 I
    a     = exp(-dt / (R1 C1))                     P-    = F P F' + Q,  F = diag(1, a)
    V^    = OCV(SOC-) - V_rc- - R0 I + k_T (T - T_ref)
    H     = [dOCV/dSOC, -1],  S = H P- H' + r,  K = P- H' / S
    x     = x- + K (V - V^),  SOC clipped,     P = (I - K H) P- (I - K H)' + r K K'  (Joseph)

A profile with hysteresis (:mod:`dosoc_ros.cell.ecm`) adds ``M h`` to the OCV and the filter
a third state ``h`` (``F = diag(1, a, b)``, ``H = [dOCV/dSOC, -1, M]``, covariance entries
``p02, p12, p22``): a start does not know ``h``, so it starts at 0 with variance 1/3 (anywhere
between the branches) and an OCV guess's SOC error tied to it. Without hysteresis the filter is
the two-state one above, to the bit.

The kernel is written against the array API (``array_api_compat``), so the same code runs on
numpy arrays (tools, nodes), on torch tensors (exact gradients for the Q/R optimiser) and,
for a single cell, on Python floats (:data:`~dosoc_ros.scalars.SCALARS`: one numpy call costs
more than its arithmetic at that size, so :meth:`BatchEkf.step` takes that path by itself).
The 2x2 covariance is held as its three distinct entries so one step is a few dozen
vectorised operations, whatever the number of sequences. The same :meth:`BatchEkf.advance`
serves the offline tools (a loop over time, vectorised over sequences) and the nodes
(one call per measurement, vectorised over cells).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from array_api_compat import array_namespace

from dosoc_ros.cell import ecm
from dosoc_ros.cell.ecm import EffectiveParams
from dosoc_ros.cell.ocv import clip
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.estimator import MAX_SOC_VAR, STATE_FIELDS, EkfOutput, EkfState, _sqrt
from dosoc_ros.estimation.filter_config import (
    DEFAULT_P0,
    DEFAULT_P0_KNOWN_SOC,
    DEFAULT_P0_UNRESTED_SOC,
    DEFAULT_SOC_BOUNDS,
    FilterConfig,
    initial_soc_variance,
)
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.ocv_correction import OcvCorrection
from dosoc_ros.estimation.std_calibration import StdCalibration
from dosoc_ros.scalars import SCALARS

#: Variance of a hysteresis state nobody knows at a start: uniform between the branches.
HYSTERESIS_PRIOR_VAR = 1.0 / 3.0
#: Variance the hysteresis state gains per unit of ``1 - b`` (the fraction of a crossing it moves).
HYSTERESIS_DRIFT = 0.01
#: Correlation of a loaded start guess's SOC and V_rc errors (:meth:`BatchEkf._polarization_tie`).
POLARIZATION_TIE = 0.9
#: Floor of the SOC variance where the clip's projection divides by it.
MIN_VAR = 1e-300


#: What a :class:`BatchEkf` takes beside its profile and noise, named as :class:`FilterConfig` and
#: the filter itself name them.
SETTINGS = (
    "soc_bounds",
    "p0",
    "p0_known_soc",
    "p0_unrested_soc",
    "load_noise_rel",
    "std_calibration",
    "voltage_error_v",
    "innovation_noise_gain",
    "resolution_gate_v",
)


def filter_settings(source: FilterConfig | BatchEkf) -> dict:
    """The :data:`SETTINGS` of a Q/R file's config or of a filter, as keyword arguments of a BatchEkf."""
    return {name: getattr(source, name) for name in SETTINGS}


def _item(x) -> float:
    """One number (a float, or an array holding one) as a float."""
    return float(x.item() if isinstance(x, np.ndarray) else x)


class BatchEkf:
    """One EKF per cell (or sequence), all advanced together (an :class:`~.estimator.Estimator`)."""

    def __init__(
        self,
        profile: CellProfile,
        noise: NoiseModel,
        soc_bounds: tuple[float, float] = DEFAULT_SOC_BOUNDS,
        p0: tuple[float, float] = DEFAULT_P0,
        p0_known_soc: float = DEFAULT_P0_KNOWN_SOC,
        p0_unrested_soc: float = DEFAULT_P0_UNRESTED_SOC,
        load_noise_rel: float = 0.0,
        std_calibration: StdCalibration | None = None,
        voltage_error_v: float = 0.0,
        innovation_noise_gain: float = 0.0,
        resolution_gate_v: float = 0.0,
    ) -> None:
        lo, hi = soc_bounds
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"soc_bounds must satisfy 0 <= low < high <= 1, got {soc_bounds}")
        if min(p0) <= 0.0 or p0_known_soc <= 0.0:
            raise ValueError(f"p0 entries and p0_known_soc must be > 0, got {p0}, {p0_known_soc}")
        self.profile = profile
        self.noise = noise
        self.soc_bounds = (float(lo), float(hi))
        self.p0 = (float(p0[0]), float(p0[1]))
        self.p0_known_soc = float(p0_known_soc)
        self.p0_unrested_soc = float(p0_unrested_soc)
        self.load_noise_rel = float(load_noise_rel)
        self.std_calibration = std_calibration or StdCalibration()
        self.voltage_error_v = float(voltage_error_v)
        self.innovation_noise_gain = float(innovation_noise_gain)
        self.resolution_gate_v = float(resolution_gate_v)
        self._gate_var = self.resolution_gate_v**2
        self._bias_var = self.voltage_error_v**2
        self._identity_std = self.std_calibration.is_identity
        self._raw_std = self._identity_std and self._bias_var == 0.0
        # A pack's stacked profile carries no hysteresis.
        self._hyst = bool(getattr(profile, "has_hysteresis", False))
        if self._hyst and self._bias_var > 0.0:
            raise ValueError(
                "voltage_error_v (the considered model voltage error) is not supported with hysteresis"
            )
        if self._hyst and self._gate_var > 0.0:
            raise ValueError(
                "resolution_gate_v is not supported with hysteresis (its flat OCV needs every correction)"
            )
        self._state: EkfState | None = None
        #: One cell's state as Python floats while it runs the float path (see :attr:`state`).
        self._floats: EkfState | None = None
        self._noise_key: tuple[float, int] | None = None
        self._noise_one: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._noise_many: tuple | None = None
        self._cell_one: ecm.OneCell | None = None
        #: The online correction of the profile's OCV curve (:mod:`.ocv_correction`); None: as it is.
        self.ocv_correction: OcvCorrection | None = None

    @property
    def state(self) -> EkfState | None:
        """Every cell's state as arrays (a one-cell filter keeps floats between steps, made arrays here)."""
        if self._floats is not None:
            f = self._floats
            self._state = EkfState(*(np.array([getattr(f, k)]) for k in STATE_FIELDS))
            self._floats = None
        return self._state

    @state.setter
    def state(self, value: EkfState | None) -> None:
        self._state = value
        self._floats = None

    @classmethod
    def from_config(cls, profile: CellProfile, config: FilterConfig) -> BatchEkf:
        """An EKF with the noise, bounds and initial covariance of a Q/R file."""
        return cls(profile, config.noise, **filter_settings(config))

    def reset(
        self,
        soc0: np.ndarray,
        vrc0_v: np.ndarray | float = 0.0,
        known: np.ndarray | bool = False,
        rested: np.ndarray | bool = True,
    ) -> EkfState:
        """Start (or restart) every filter at ``soc0``; ``known`` marks an SOC that was not guessed.

        A known start gets variance ``p0_known_soc``, a guess (OCV) from a rested cell ``p0[0]``,
        a guess from a cell under load ``p0_unrested_soc``, its error tied to that of ``V_rc``
        (:meth:`_polarization_tie`).
        """
        soc0 = np.clip(np.asarray(soc0, dtype=np.float64), *self.soc_bounds)
        shape = soc0.shape
        p00 = initial_soc_variance(self, known, rested) * np.ones(shape)
        p22 = np.full(shape, HYSTERESIS_PRIOR_VAR if self._hyst else 0.0)
        p02 = np.zeros(shape)
        p01, p11 = np.zeros(shape), np.full(shape, self.p0[1])
        if self._hyst:
            p00, p02 = self._hysteresis_guess(soc0, p00, np.broadcast_to(known, shape))
        else:
            loaded_guess = ~np.broadcast_to(known, shape) & ~np.broadcast_to(rested, shape)
            p01, p11 = self._polarization_tie(soc0, p00, p01, p11, loaded_guess)
        self.state = EkfState(
            soc=soc0.copy(),
            vrc_v=np.broadcast_to(np.asarray(vrc0_v, dtype=np.float64), shape).copy(),
            p00=p00,
            p01=p01,
            p11=p11,
            gb0=np.zeros(shape),
            gb1=np.zeros(shape),
            gq0=np.zeros(shape),
            gq1=np.zeros(shape),
            innov_ms_v2=np.zeros(shape),
            hyst=np.zeros(shape),
            p02=p02,
            p12=np.zeros(shape),
            p22=p22,
        )
        xp = array_namespace(self.noise.theta)
        if xp is not array_namespace(self.state.soc):
            self.state = EkfState(*(xp.asarray(getattr(self.state, f)) for f in STATE_FIELDS))
        return self.state

    def _polarization_tie(self, soc0, p00, p01, p11, loaded_guess) -> tuple:
        """``p01`` and ``p11`` of a start whose SOC was guessed from a cell under load.

        Such a guess reads the voltage with an assumed polarization
        (:func:`~dosoc_ros.estimation.estimator.loaded_start`); a polarization ``d``
        off makes the SOC ``d / slope`` off. So the guess's SOC error is taken as all of that
        kind: ``V_rc`` gets the variance ``slope^2 p00`` on top of ``p0[1]``, correlated with the
        SOC's by :data:`POLARIZATION_TIE`, and what the voltage later shows of the RC branch
        corrects both. On
        the Panasonic fit records from mid-run starts (the test drives not read) the DO-EKF's mean
        RMSE went 1.298 -> 1.158 % (-20 degC 2.25 -> 1.69 %) at the correlation
        :data:`POLARIZATION_TIE` 0.9; at 1 (1.155 %) an SOC held at its bound let ``V_rc`` diverge
        before the clip's projection (:meth:`_correct`).
        """
        slope = np.abs(self.profile.ocv.slope(soc0))
        return (
            np.where(loaded_guess, POLARIZATION_TIE * slope * p00, p01),
            np.where(loaded_guess, p11 + slope * slope * p00, p11),
        )

    def _hysteresis_guess(self, soc0: np.ndarray, p00: np.ndarray, known: np.ndarray) -> tuple:
        """SOC variance and SOC-hysteresis covariance of a start whose hysteresis state is unknown.

        A guess read from the middle OCV branch is off by ``-M dh / slope`` when the cell sits
        ``dh`` off the middle, so its error gains that spread, tied to the hysteresis error, on
        top of the guess's own; on a flat plateau that is most of the range. A known SOC is not a
        guess: it keeps ``p00``. A half-gap that follows temperature counts at its widest (the
        start does not know the temperature, and too wide a guess only costs convergence time).
        """
        slope = np.maximum(np.abs(self.profile.ocv.slope(soc0)), 1e-6)
        m = np.asarray(self.profile.largest_hysteresis_v)
        spread = np.minimum(m**2 * HYSTERESIS_PRIOR_VAR / slope**2, MAX_SOC_VAR)
        tied = np.sqrt(spread / HYSTERESIS_PRIOR_VAR) * HYSTERESIS_PRIOR_VAR
        return np.where(known, p00, p00 + spread), np.where(known, 0.0, -tied)

    def start(
        self,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        which: np.ndarray | None = None,
        rested: np.ndarray | bool = True,
        vrc0_v: np.ndarray | float = 0.0,
    ) -> None:
        """Start a record at ``soc0`` and ``V_rc = vrc0_v`` for the cells in ``which`` (default: all)."""
        previous = self.state
        if which is None or previous is None:
            self.reset(soc0, vrc0_v, known=known, rested=rested)
            return
        shape = np.shape(previous.soc)
        fresh = self.reset(
            np.broadcast_to(soc0, shape),
            np.broadcast_to(vrc0_v, shape),
            known=np.broadcast_to(known, shape),
            rested=np.broadcast_to(rested, shape),
        )
        self.state = previous.merged(fresh, np.asarray(which, dtype=bool))

    def initial_soc(
        self, voltage_v: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray, soh: np.ndarray
    ) -> np.ndarray:
        """SOC whose model voltage matches the first sample of each sequence
        (:func:`~dosoc_ros.estimation.estimator.soc_from_voltage`)."""
        soc = estimator.soc_from_voltage(
            self.profile, voltage_v, current_a, temperature_c, soh, self.ocv_correction
        )
        return np.clip(soc, *self.soc_bounds)

    def batch_initial_soc(self, batch: SequenceBatch) -> np.ndarray:
        """Each sequence's known ``soc0`` where it has one, else the OCV of its first sample."""
        return estimator.batch_initial_soc(self, batch)

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Advance by one sample; the ECM parameters come from the profile at (T, SOH)."""
        if self._one_cell(current_a):
            return self._step_one(current_a, voltage_v, temperature_c, dt_s, soh, active)
        params = self.profile.effective(temperature_c, soh)
        q_soc, q_vrc, r = self._covariances(np.asarray(soh, dtype=np.float64))
        if self.load_noise_rel > 0.0:
            r = r + self._load_variance(params, current_a)
        if not isinstance(q_soc, np.ndarray):  # torch noise (autograd): inputs follow it
            xp = array_namespace(q_soc)
            params = EffectiveParams(
                *(xp.asarray(getattr(params, f)) for f in EffectiveParams.__dataclass_fields__)
            )
            current_a, voltage_v, temperature_c, dt_s = (
                xp.asarray(x) for x in (current_a, voltage_v, temperature_c, dt_s)
            )
            active = None if active is None else xp.asarray(active)
        return self.advance(params, q_soc, q_vrc, r, current_a, voltage_v, temperature_c, dt_s, active)

    def _one_cell(self, current_a: np.ndarray) -> bool:
        """Whether this step is one cell's, numpy throughout: the Python-float path applies."""
        if not (isinstance(current_a, np.ndarray) and current_a.shape == (1,)):
            return False
        if self._floats is not None:
            return True
        s = self._state
        return (
            s is not None
            and isinstance(s.soc, np.ndarray)
            and s.soc.shape == (1,)
            and isinstance(self.noise.theta, np.ndarray)
            and self.noise.theta.ndim == 1
            and isinstance(self.profile, CellProfile)
        )

    def _step_one(self, current_a, voltage_v, temperature_c, dt_s, soh, active) -> EkfOutput:
        """:meth:`step` for one cell: the same kernel on Python floats, arrays of one in and out."""
        temp, health = _item(temperature_c), _item(soh)
        if self._floats is None:
            self._floats = EkfState(*(getattr(self._state, f).item() for f in STATE_FIELDS))
        params = self._params_one(temp, health)
        q_soc, q_vrc, r = self._covariances_one(health)
        if self.load_noise_rel > 0.0:
            r = r + self._load_variance(params, current_a.item())
        self._floats, out = self._update(
            self._floats,
            params,
            q_soc,
            q_vrc,
            r,
            current_a.item(),
            _item(voltage_v),
            temp,
            _item(dt_s),
            None if active is None else bool(_item(active)),
            SCALARS,
        )
        v = np.array(out)  # one array, seven views of one entry: the cheapest way to seven arrays
        return EkfOutput(v[0:1], v[1:2], v[2:3], v[3:4], v[4:5], v[5:6], v[6:7])

    def _params_one(self, temperature_c: float, soh: float) -> EffectiveParams:
        """One cell's ECM parameters (:class:`~dosoc_ros.cell.ecm.OneCell`, made again only when
        the SOH or the profile changes)."""
        cell = self._cell_one
        if cell is None or cell.soh != soh or cell.cell is not self.profile:
            cell = self._cell_one = ecm.OneCell(self.profile, soh)
        return cell.at(temperature_c)

    def _covariances(self, soh: np.ndarray) -> tuple:
        """``Q`` and ``r`` per cell, computed again only when the SOH values or the noise change
        (a run steps every sample with its records' SOH)."""
        memo = self._noise_many
        if memo is not None and memo[0] is self.noise and np.array_equal(memo[1], soh):
            return memo[2]
        out = self.noise.covariances(soh)
        self._noise_many = (self.noise, soh.copy(), out)
        return out

    def _covariances_one(self, soh: float) -> tuple[float, float, float]:
        """``Q`` and ``r`` at one cell's SOH, computed again only when the SOH changes (per record)."""
        key = (soh, id(self.noise))
        if key != self._noise_key:
            self._noise_key, self._noise_one = key, self.noise.covariances_one(soh)
        return self._noise_one

    def _load_variance(self, params: EffectiveParams, current_a):
        """The measurement variance a resistance error of ``load_noise_rel`` adds at ``current_a``."""
        spread = self.load_noise_rel * (params.r0_ohm + params.r1_ohm) * current_a
        return spread * spread

    def advance(
        self,
        params: EffectiveParams,
        q_soc: np.ndarray,
        q_vrc: np.ndarray,
        r: np.ndarray,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Predict and correct with given ECM parameters and noise (the shared kernel).

        Where ``active`` is False the state is left unchanged (padding, rejected samples).
        """
        if self.state is None:
            raise RuntimeError("BatchEkf.reset() must be called before the first step")
        self.state, out = self._update(
            self.state, params, q_soc, q_vrc, r, current_a, voltage_v, temperature_c, dt_s, active
        )
        return EkfOutput(*out)

    def _update(
        self, s: EkfState, params, q_soc, q_vrc, r, current_a, voltage_v, temperature_c, dt_s, active, xp=None
    ) -> tuple[EkfState, tuple]:
        """One predict-correct step from state ``s``: the new state and the step's outputs, in the
        order of :class:`EkfOutput` (a tuple: the float path makes them arrays of one, once).

        ``xp`` is the namespace of the state and noise, found from them when not given."""
        lo, hi = self.soc_bounds
        xp = _namespace(s.soc, q_soc) if xp is None else xp
        a = ecm.rc_factor(dt_s, params, xp)
        u = ecm.charge_fraction(current_a, dt_s, params.q_eff_ah)
        soc_p = clip(s.soc - u, lo, hi, xp)
        vrc_p = ecm.vrc_after(s.vrc_v, current_a, a, params.r1_ohm)
        p00 = s.p00 + q_soc
        p01 = a * s.p01
        p11 = a * a * s.p11 + q_vrc

        ocv, h0 = self.profile.ocv_surface.value_and_slope(soc_p, temperature_c, xp)
        if self.ocv_correction is not None:
            ocv = ocv + self.ocv_correction.offset_at(soc_p)
        if self._hyst:
            hp = self._predict_hysteresis(s, a, u, current_a, xp)
            ocv = ocv + params.hysteresis_v * hp[0]
        v_pred = ecm.terminal_voltage(
            ocv,
            vrc_p,
            current_a,
            params.r0_ohm,
            temperature_c,
            self.profile.temp_coeff_v_per_c,
            self.profile.t_ref_c,
        )
        innov = voltage_v - v_pred
        if self.innovation_noise_gain > 0.0:
            r = xp.maximum(r, self.innovation_noise_gain * s.innov_ms_v2)
        if self._hyst:
            core, extra, k0, k1, s_var = self._correct_with_hysteresis(
                (soc_p, vrc_p, p00, p01, p11), hp, h0, params.hysteresis_v, r, innov, xp
            )
            a00, a10, a11 = 1.0 - k0 * h0, -k1 * h0, 1.0 + k1
        else:
            k0, k1, s_var = self._gain(p00, p01, p11, h0, s.gb0, a * s.gb1, r)
            if self._gate_var > 0.0:
                k0 = xp.where(h0 * h0 * p00 < self._gate_var, 0.0 * k0, k0)
            a00, a10, a11 = 1.0 - k0 * h0, -k1 * h0, 1.0 + k1
            core = self._correct(soc_p, vrc_p, p00, p01, p11, k0, k1, a00, a10, a11, r, innov, xp)
            extra = (s.hyst, s.p02, s.p12, s.p22)
        new = EkfState(
            *core,
            *self._sensitivities(s, a, u, k0, k1, a00, a10, a11),
            self._innovation_mean_square(s.innov_ms_v2, innov, dt_s, xp),
            *extra,
        )
        if active is not None:
            new = EkfState(*(xp.where(active, getattr(new, f), getattr(s, f)) for f in STATE_FIELDS))
        raw_std = new.soc_std
        published = raw_std if self._raw_std else self.published_soc_std(new)
        return new, (new.soc, published, raw_std, new.vrc_v, v_pred, innov, s_var)

    def _correct(self, soc_p, vrc_p, p00, p01, p11, k0, k1, a00, a10, a11, r, innov, xp) -> tuple:
        """The two-state update with gain ``(k0, k1)`` and ``I - K H = [[a00, k0], [a10, a11]]``:
        SOC, V_rc and the covariance in Joseph form.

        An SOC clipped to its bounds takes ``V_rc`` with it (the update projected onto the bound
        along the covariance): the part of the correction the SOC could not take is not left to
        ``V_rc`` alone, which where the two are correlated (a start guessed under load) would
        feed the innovation it was meant to remove. Within the bounds nothing changes.
        """
        lo, hi = self.soc_bounds
        b00 = a00 * p00 + k0 * p01
        b01 = a00 * p01 + k0 * p11
        b10 = a10 * p00 + a11 * p01
        b11 = a10 * p01 + a11 * p11
        n00 = b00 * a00 + b01 * k0 + r * k0 * k0
        n01 = b00 * a10 + b01 * a11 + r * k0 * k1
        n11 = b10 * a10 + b11 * a11 + r * k1 * k1
        soc = soc_p + k0 * innov
        bounded = clip(soc, lo, hi, xp)
        vrc = vrc_p + k1 * innov - n01 / xp.maximum(n00, MIN_VAR) * (soc - bounded)
        return bounded, vrc, n00, n01, n11

    def _predict_hysteresis(self, s: EkfState, a, u, current_a, xp) -> tuple:
        """The hysteresis state and its covariance entries ``(h, p02, p12, p22)`` after the step.

        ``h`` follows the current (``F = diag(1, a, b)``); it drifts by ``HYSTERESIS_DRIFT`` per
        unit of ``1 - b``, so it stays learnable while charge moves and holds still at rest.
        """
        b = ecm.hysteresis_factor(u, self.profile.hysteresis_rate, xp)
        return (
            ecm.hysteresis_after(s.hyst, current_a, b, xp),
            b * s.p02,
            a * b * s.p12,
            b * b * s.p22 + HYSTERESIS_DRIFT * (1.0 - b),
        )

    def _correct_with_hysteresis(self, predicted, hp, h0, m, r, innov, xp) -> tuple:
        """The three-state update (``x = [SOC, V_rc, h]``, ``H = [dOCV/dSOC, -1, M]``, ``M = m``).

        Returns the SOC, V_rc and their covariance entries, then ``h`` and its entries, the SOC
        and V_rc gains and the innovation variance. Where the
        OCV is flat the voltage cannot tell SOC from hysteresis; the covariance keeps that
        ambiguity (their correlation) instead of averaging it away as white noise.
        """
        soc_p, vrc_p, p00, p01, p11 = predicted
        hyst_p, p02, p12, p22 = hp
        lo, hi = self.soc_bounds
        ph0 = p00 * h0 - p01 + m * p02
        ph1 = p01 * h0 - p11 + m * p12
        ph2 = p02 * h0 - p12 + m * p22
        s_var = h0 * ph0 - ph1 + m * ph2 + r
        k0, k1, k2 = ph0 / s_var, ph1 / s_var, ph2 / s_var
        core = (
            clip(soc_p + k0 * innov, lo, hi, xp),
            vrc_p + k1 * innov,
            p00 - k0 * ph0,
            p01 - k0 * ph1,
            p11 - k1 * ph1,
        )
        extra = (clip(hyst_p + k2 * innov, -1.0, 1.0, xp), p02 - k0 * ph2, p12 - k1 * ph2, p22 - k2 * ph2)
        return core, extra, k0, k1, s_var

    def _gain(self, p00, p01, p11, h0, gb0, gb1, r) -> tuple:
        """Kalman gain ``(k0, k1)`` and innovation variance with the model's voltage error considered.

        The SOC error is the white part (``P``) plus ``gb b`` for the constant voltage error
        ``b`` of variance ``voltage_error_v^2`` (a Schmidt filter): voltage that many samples
        agree on still cannot pin the SOC closer than the model fits, so a biased model does
        not drag the SOC away. Zero is the paper's EKF, to the bit.
        """
        vb = self._bias_var
        c0, c1 = vb * gb0, vb * gb1
        g00, g01, g11 = p00 + c0 * gb0, p01 + c0 * gb1, p11 + c1 * gb1
        ph0 = g00 * h0 - g01 + c0
        ph1 = g01 * h0 - g11 + c1
        s_var = h0 * ph0 - ph1 + (h0 * c0 - c1) + vb + r
        return ph0 / s_var, ph1 / s_var, s_var

    @staticmethod
    def _sensitivities(s: EkfState, a, u, k0, k1, a00, a10, a11) -> tuple:
        """``gb0, gb1, gq0, gq1`` after this step, propagated with the filter's own gain.

        The error after an update is ``(I - K H) e - K b`` for a constant voltage error ``b``;
        a capacity wrong by a fraction ``d`` adds ``u d`` to the SOC error of every step that
        counts ``u`` of charge. With hysteresis the SOC and V_rc rows of the gain are used
        (the hysteresis state's own error is left out: a first-order account).
        """
        gb1 = a * s.gb1
        gq0 = s.gq0 + u
        gq1 = a * s.gq1
        return (
            a00 * s.gb0 + k0 * gb1 - k0,
            a10 * s.gb0 + a11 * gb1 - k1,
            a00 * gq0 + k0 * gq1,
            a10 * gq0 + a11 * gq1,
        )

    def _innovation_mean_square(self, previous, innov, dt_s, xp):
        """The running mean square of the innovation over about the calibration's window."""
        weight = clip(dt_s / self.std_calibration.innovation_window_s, 0.0, 1.0, xp)
        return previous + weight * (innov * innov - previous)

    def published_soc_std(self, state: EkfState):
        """The SOC standard deviation the estimator reports (:mod:`.std_calibration`), at most
        that of an SOC nobody knows (:data:`MAX_SOC_VAR`)."""
        if self._raw_std:
            return state.soc_std
        if self._identity_std:
            return _sqrt(state.p00 + self._bias_var * state.gb0 * state.gb0, MAX_SOC_VAR)
        variance = self.std_calibration.variance(state.p00, state.gb0, state.gq0, state.innov_ms_v2)
        return _sqrt(variance, MAX_SOC_VAR)


def _namespace(*arrays):
    """numpy itself for numpy arrays, :data:`SCALARS` for floats, else their array-API namespace
    (torch for autograd).

    The array-API wrappers of numpy cost more than the arithmetic of a step for one cell;
    numpy's own functions give the same values.
    """
    if isinstance(arrays[0], float) and all(isinstance(a, float) for a in arrays[1:]):
        return SCALARS
    if all(isinstance(a, np.ndarray) for a in arrays):
        return np
    return array_namespace(*arrays)


def iterate_ekf(
    ekf: BatchEkf,
    batch: SequenceBatch,
    soc0: np.ndarray | None = None,
    theta: np.ndarray | None = None,
) -> Iterator[EkfOutput]:
    """Filter every sequence of ``batch`` (:func:`~dosoc_ros.estimation.estimator.iterate`).

    ``theta`` (shape ``(n_sequences, k)``) overrides the filter's noise per sequence; a torch
    tensor runs the whole pass in torch, so the outputs carry gradients with respect to it.
    """
    if theta is not None:
        ekf = BatchEkf(ekf.profile, NoiseModel(theta), **filter_settings(ekf))
    return estimator.iterate(ekf, batch, soc0)


def run_ekf(ekf: BatchEkf, batch: SequenceBatch, soc0: np.ndarray | None = None) -> EkfOutput:
    """Filter every sequence of ``batch``; outputs are ``(n_sequences, n_steps)`` arrays."""
    return estimator.run(ekf, batch, soc0)
