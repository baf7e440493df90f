"""Sage-Husa adaptive EKF (reference [20] of the paper): the project's EKF with online noise estimates.

The predict/update is :meth:`BatchEkf.advance`, unchanged. Around it, the Sage-Husa
estimator with forgetting factor ``b`` re-estimates the measurement variance ``r`` and the
diagonal of the process covariance ``Q`` from each innovation ``e`` with the weight
``d_k = (1 - b) / (1 - b^(k+1))`` (``k`` counts the samples of the record)::

    r_k = (1 - d_k) r_(k-1) + d_k (e^2 - H P- H')
    Q_k = (1 - d_k) Q_(k-1) + d_k (K e e' K' + P_k - F P_(k-1) F')
        = Q_(k-1) + d_k (P- - P_k) (e^2 / S - 1)

The second form of ``Q_k`` follows from ``P_k = P- - K S K'`` and ``P- = F P F' + Q`` and
needs nothing the filter does not already report (``e^2 / S`` is the NIS). The
"improved" safeguard of [20] against a negative or exploding estimate is a bound: each
of ``q_SOC``, ``q_Vrc`` and ``r`` stays within ``[x0 / adapt_range, x0 * adapt_range]`` of its
starting value ``x0``. Off-diagonal terms of ``Q`` are not estimated (the EKF's ``Q`` is
diagonal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.ecm import EffectiveParams
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.estimator import EkfOutput, EkfState
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.ocv_correction import OcvCorrection

#: Forgetting factor ``b``; [20] and the usual range are 0.95-0.99.
DEFAULT_FORGETTING = 0.97
#: How far (as a factor either way) an adapted variance may move from its start.
DEFAULT_ADAPT_RANGE = 1.0e3


@dataclass(frozen=True)
class SageHusaSettings:
    """Forgetting factor and bounds of the noise estimator."""

    forgetting: float = DEFAULT_FORGETTING
    adapt_range: float = DEFAULT_ADAPT_RANGE

    def __post_init__(self) -> None:
        if not 0.0 < self.forgetting < 1.0:
            raise ValueError(f"forgetting factor must be in (0, 1), got {self.forgetting}")
        if self.adapt_range < 1.0:
            raise ValueError(f"adapt_range must be >= 1, got {self.adapt_range}")


class SageHusaEkf:
    """One adaptive EKF per cell (or sequence), all advanced together (an ``Estimator``)."""

    def __init__(
        self, profile: CellProfile, config: FilterConfig, settings: SageHusaSettings | None = None
    ) -> None:
        self.profile = profile
        self.config = config
        self.settings = settings or SageHusaSettings()
        self.ekf = BatchEkf.from_config(profile, config)
        self.noise: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._start: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.n_seen = np.zeros(0, dtype=np.int64)

    @property
    def soc_bounds(self) -> tuple[float, float]:
        return self.ekf.soc_bounds

    @property
    def ocv_correction(self) -> OcvCorrection | None:
        """The online OCV correction of the EKF inside (:mod:`~dosoc_ros.estimation.ocv_correction`)."""
        return self.ekf.ocv_correction

    @ocv_correction.setter
    def ocv_correction(self, value: OcvCorrection | None) -> None:
        self.ekf.ocv_correction = value

    @property
    def state(self) -> EkfState:
        return self.ekf.state

    @state.setter
    def state(self, value: EkfState) -> None:
        self.ekf.state = value

    def initial_soc(
        self, voltage_v: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray, soh: np.ndarray
    ) -> np.ndarray:
        """The EKF's OCV start."""
        return self.ekf.initial_soc(voltage_v, current_a, temperature_c, soh)

    def start(
        self,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        which: np.ndarray | None = None,
        rested: np.ndarray | bool = True,
        vrc0_v: np.ndarray | float = 0.0,
    ) -> None:
        """Start records at ``soc0`` with the configured noise at their SOH (``which``: default all).

        ``known`` marks starts that are known rather than guessed from the OCV (the EKF then
        starts with its small known-SOC variance).
        """
        self.ekf.start(soc0, known, soh, which, rested, vrc0_v)
        shape = np.shape(self.ekf.state.soc)
        start = tuple(np.broadcast_to(q, shape).copy() for q in self.config.noise.covariances(soh))
        if which is None or self.noise is None:
            self._start, self.noise = start, tuple(q.copy() for q in start)
            self.n_seen = np.zeros(shape, dtype=np.int64)
            return
        which = np.asarray(which, dtype=bool)
        self._start = tuple(np.where(which, new, old) for new, old in zip(start, self._start, strict=True))
        self.noise = tuple(np.where(which, new, old) for new, old in zip(start, self.noise, strict=True))
        self.n_seen = np.where(which, 0, self.n_seen)

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Advance by one sample with ECM parameters from the profile at (T, SOH)."""
        return self.advance(
            self.profile.effective(temperature_c, soh), current_a, voltage_v, temperature_c, dt_s, active
        )

    def advance(
        self,
        params: EffectiveParams,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Filter one sample with the current noise estimate, then update the estimate."""
        if self.noise is None:
            raise RuntimeError("SageHusaEkf.start() must be called before the first step")
        q_soc, q_vrc, r = self.noise
        prior = self.ekf.state
        a = ecm.rc_factor(dt_s, params)
        p00_pred = prior.p00 + q_soc
        p11_pred = a * a * prior.p11 + q_vrc
        out = self.ekf.advance(params, q_soc, q_vrc, r, current_a, voltage_v, temperature_c, dt_s, active)
        post = self.ekf.state
        d = (1.0 - self.settings.forgetting) / (1.0 - self.settings.forgetting ** (self.n_seen + 1))
        excess = out.nis - 1.0
        updated = (
            q_soc + d * (p00_pred - post.p00) * excess,
            q_vrc + d * (p11_pred - post.p11) * excess,
            (1.0 - d) * r + d * (out.innovation_v**2 - (out.innovation_var_v2 - r)),
        )
        keep = np.ones(np.shape(q_soc), dtype=bool) if active is None else np.asarray(active, dtype=bool)
        span = self.settings.adapt_range
        self.noise = tuple(
            np.where(keep, np.clip(new, x0 / span, x0 * span), old)
            for new, old, x0 in zip(updated, self.noise, self._start, strict=True)
        )
        self.n_seen = self.n_seen + keep
        return out
