"""Coulomb counting: the baseline any SOC estimator must beat, as an ``Estimator``.

The SOC is the start minus the counted charge over ``Q_eff`` from the profile at (T, SOH);
the voltage never corrects it. Its variance is the EKF's prediction alone (``p00 + q_SOC``
per sample), so the reported uncertainty grows as charge is counted. The model voltage and
the innovation are still computed (the RC branch runs open loop), so diagnostics can say
how well the cell model fits while the SOC ignores it. The integral is kept unclipped; only
the reported SOC is clipped to the bounds, so a count that runs past a bound and back is
not distorted.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator
from dosoc_ros.estimation.estimator import EkfOutput, EkfState
from dosoc_ros.estimation.filter_config import FilterConfig, initial_soc_variance
from dosoc_ros.estimation.ocv_correction import OcvCorrection


class CoulombCounter:
    """Coulomb counting for a batch of cells, started like the EKF (known SOC or rested OCV)."""

    def __init__(self, profile: CellProfile, config: FilterConfig) -> None:
        self.profile = profile
        self.config = config
        self.soc_bounds = config.soc_bounds
        self.counted: EkfState | None = None
        #: The online correction of the OCV curve its starts read through (as the EKF's).
        self.ocv_correction: OcvCorrection | None = None

    @property
    def state(self) -> EkfState:
        """SOC (clipped), RC voltage and the prediction-only covariance of every cell."""
        s = self.counted
        return EkfState(np.clip(s.soc, *self.soc_bounds), s.vrc_v, s.p00, s.p01, s.p11)

    @state.setter
    def state(self, value: EkfState) -> None:
        self.counted = value.copy()

    def widen_soc_variance(self, extra: np.ndarray) -> None:
        """Add ``extra`` to every cell's SOC variance (:func:`~.estimator.widen_for_gaps`), the count
        itself untouched: its state round trip would clip it to the SOC bounds."""
        self.counted = replace(self.counted, p00=estimator.widened(self.counted.p00, extra))

    def initial_soc(
        self, voltage_v: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray, soh: np.ndarray
    ) -> np.ndarray:
        """The SOC of the first sample's voltage, as the EKF starts (with the same OCV correction)."""
        soc = estimator.soc_from_voltage(
            self.profile, voltage_v, current_a, temperature_c, soh, self.ocv_correction
        )
        return np.clip(soc, *self.soc_bounds)

    def start(
        self,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        which: np.ndarray | None = None,
        rested: np.ndarray | bool = True,
        vrc0_v: np.ndarray | float = 0.0,
    ) -> None:
        """Start counting at ``soc0`` for the cells in ``which`` (default: all), the open-loop RC
        branch at ``vrc0_v``."""
        soc0 = np.asarray(soc0, dtype=np.float64)
        if which is not None and self.counted is not None:
            shape = self.counted.soc.shape
            soc0, known = np.broadcast_to(soc0, shape), np.broadcast_to(known, shape)
        shape = soc0.shape
        fresh = EkfState(
            soc=soc0.copy(),
            vrc_v=np.broadcast_to(np.asarray(vrc0_v, dtype=np.float64), shape).copy(),
            p00=initial_soc_variance(self.config, known, rested) * np.ones(shape),
            p01=np.zeros(shape),
            p11=np.full(shape, self.config.p0[1]),
        )
        if which is None or self.counted is None:
            self.counted = fresh
        else:
            self.counted = self.counted.merged(fresh, np.asarray(which, dtype=bool))

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """Count one sample's charge; cells where ``active`` is False stay unchanged."""
        if self.counted is None:
            raise RuntimeError("CoulombCounter.start() must be called before the first step")
        s = self.counted
        params = self.profile.effective(temperature_c, soh)
        q_soc, q_vrc, r = self.config.noise.covariances(np.asarray(soh, dtype=np.float64))
        a = ecm.rc_factor(dt_s, params)
        counted = EkfState(
            soc=s.soc - ecm.charge_fraction(current_a, dt_s, params.q_eff_ah),
            vrc_v=ecm.vrc_after(s.vrc_v, current_a, a, params.r1_ohm),
            p00=s.p00 + q_soc,
            p01=a * s.p01,
            p11=a * a * s.p11 + q_vrc,
        )
        self.counted = counted if active is None else s.merged(counted, np.asarray(active, dtype=bool))
        out = self.state
        ocv, slope = self.profile.ocv_surface.value_and_slope(out.soc, temperature_c)
        v_pred = ecm.terminal_voltage(
            ocv,
            out.vrc_v,
            current_a,
            params.r0_ohm,
            temperature_c,
            self.profile.temp_coeff_v_per_c,
            self.profile.t_ref_c,
        )
        variance = slope * slope * out.p00 - 2.0 * slope * out.p01 + out.p11 + r
        std = out.soc_std
        return EkfOutput(out.soc, std, std, out.vrc_v, v_pred, voltage_v - v_pred, variance)


def coulomb_count(
    batch: SequenceBatch,
    profile: CellProfile,
    soc0: np.ndarray | float = 1.0,
    soc_bounds: tuple[float, float] = (0.0, 1.0),
) -> np.ndarray:
    """The counted SOC of every sample of ``batch`` from ``soc0``, ``(n_sequences, n_steps)``."""
    counter = CoulombCounter(profile, FilterConfig(soc_bounds=soc_bounds))
    start = np.broadcast_to(np.asarray(soc0, dtype=np.float64), (batch.n_sequences,))
    return estimator.run(counter, batch, start).soc
