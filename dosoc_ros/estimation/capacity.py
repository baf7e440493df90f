"""Online capacity from partial swings between rests, for cells that are never fully cycled.

The causal SOH rule (:mod:`dosoc_ros.cell.soh`) takes the previous record's discharged charge
as the capacity, which only means capacity when records are full discharges. A BMS sees
partial swings instead: a cell rests, works, rests again. At the end of each long enough rest
the OCV gives the SOC (an *anchor*); between two anchors the counted charge ``dAh`` and the
SOC change ``dSOC`` give one reading of the capacity, ``dAh / dSOC``. Each reading's variance
follows from the OCV reading error through the curve's slope at both anchors (a flat OCV, as
in LFP, gives wide readings that count for little); readings are fused with the prior by
inverse variance, and the estimate's variance grows slowly between readings so that fade is
followed (a scalar Kalman filter on the capacity, with the readings' errors in both variables
carried to first order). The estimate is kept as the ratio of the measured capacity to the
profile's at the same temperature and SOH 1, and reported as the SOH that gives the profile
that capacity (through its ``k_q_age``). The RC voltage left at the end of a rest is taken off
the anchor's voltage with the profile's own RC model. Vectorised over cells; positive current
is discharge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.estimation.estimator import REST_C_RATE
from dosoc_ros.units import S_PER_H

#: What a state file keeps of the estimator, per cell (and ``readings``).
STATE_FIELDS = ("ratio", "ratio_var", "anchor_soc", "anchor_var", "ah_since_anchor", "rest_s", "vrc_v")
#: Smallest |dOCV/dSOC| (V per unit SOC) an anchor's SOC error is divided by.
MIN_OCV_SLOPE_V = 1e-3


@dataclass(frozen=True)
class CapacitySettings:
    """When an anchor is taken and how much each reading is trusted."""

    #: Rest (``|I|`` at most C/20) after which the voltage is taken as the OCV.
    rest_s: float = 600.0
    #: Smallest SOC change between two anchors that gives a capacity reading.
    min_swing: float = 0.2
    #: Error of an OCV read at the end of such a rest (relaxation left, hysteresis, model).
    ocv_error_v: float = 0.01
    #: Prior standard deviation of the capacity, as a fraction of the prior.
    prior_rel: float = 0.05
    #: Random-walk standard deviation of the capacity per square-root hour, as a fraction (fade).
    drift_rel_per_sqrt_h: float = 0.001

    def __post_init__(self) -> None:
        for name in ("rest_s", "min_swing", "ocv_error_v", "prior_rel"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"capacity setting {name} must be > 0, got {getattr(self, name)!r}")
        if not self.drift_rel_per_sqrt_h >= 0.0:
            raise ValueError(f"drift_rel_per_sqrt_h must be >= 0, got {self.drift_rel_per_sqrt_h!r}")


class RestCapacityEstimator:
    """One capacity estimate per cell, refined at every anchor after a swing of ``min_swing``."""

    def __init__(
        self, profile: CellProfile, prior_soh: np.ndarray, settings: CapacitySettings | None = None
    ) -> None:
        if not profile.k_q_age > 0.0:
            raise ValueError(
                f"cell profile {profile.name!r} has k_q_age {profile.k_q_age}: its capacity does not "
                "follow the SOH, so an online capacity cannot reach the filter"
            )
        self.profile = profile
        self.settings = settings or CapacitySettings()
        prior_soh = np.asarray(prior_soh, dtype=np.float64)
        shape = prior_soh.shape
        self.ratio = 1.0 - profile.k_q_age * (1.0 - prior_soh)
        self.ratio_var = np.full(shape, self.settings.prior_rel**2)
        self.vrc_v = np.zeros(shape)
        self.readings = np.zeros(shape, dtype=np.int64)
        self.rest_s = np.zeros(shape)
        self.anchored = np.zeros(shape, dtype=bool)
        self.anchor_soc = np.full(shape, np.nan)
        self.anchor_var = np.full(shape, np.nan)
        self.ah_since_anchor = np.zeros(shape)

    @property
    def soh(self) -> np.ndarray:
        """The SOH at which the profile has the estimated capacity."""
        return 1.0 - (1.0 - self.ratio) / self.profile.k_q_age

    @property
    def soh_std(self) -> np.ndarray:
        return np.sqrt(self.ratio_var) / self.profile.k_q_age

    @property
    def estimated(self) -> np.ndarray:
        """Cells whose estimate rests on at least one reading (elsewhere it is the prior)."""
        return self.readings > 0

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        active: np.ndarray | None = None,
    ) -> np.ndarray:
        """Take one sample; returns the cells that took an anchor at it."""
        live = np.ones(np.shape(current_a), dtype=bool) if active is None else np.asarray(active, dtype=bool)
        dt = np.where(live, dt_s, 0.0)
        resting = live & (np.abs(current_a) <= REST_C_RATE * self.profile.capacity_ah)
        self.rest_s = np.where(resting, self.rest_s + dt, np.where(live, 0.0, self.rest_s))
        self.anchored &= resting | ~live
        params = self.profile.effective(temperature_c, 1.0)
        self.vrc_v = np.where(
            live, ecm.vrc_after(self.vrc_v, current_a, ecm.rc_factor(dt, params), params.r1_ohm), self.vrc_v
        )
        self.ah_since_anchor = self.ah_since_anchor + np.where(live, current_a * dt / S_PER_H, 0.0)
        self.ratio_var = self.ratio_var + self.settings.drift_rel_per_sqrt_h**2 * dt / S_PER_H
        new = resting & ~self.anchored & (self.rest_s >= self.settings.rest_s)
        if new.any():
            self._anchor(new, current_a, voltage_v, temperature_c)
        return new

    def _anchor(self, new: np.ndarray, current_a, voltage_v, temperature_c) -> None:
        """An anchor for the cells in ``new``: a capacity reading where the swing since the last is large."""
        soc = self.profile.soc_at_voltage(voltage_v + self.vrc_v, current_a, temperature_c, self.soh)
        _, slope = self.profile.ocv_surface.value_and_slope(soc, temperature_c)
        soc_var = (self.settings.ocv_error_v / np.maximum(np.abs(slope), MIN_OCV_SLOPE_V)) ** 2
        swing = self.anchor_soc - soc
        usable = new & np.isfinite(swing) & (np.abs(swing) >= self.settings.min_swing)
        safe = np.where(usable, swing, 1.0)
        nominal_ah = self.profile.effective(temperature_c, 1.0).q_eff_ah
        reading = self.ah_since_anchor / (safe * nominal_ah)
        reading_var = reading * reading * (self.anchor_var + soc_var) / (safe * safe)
        gain = np.where(usable, self.ratio_var / (self.ratio_var + reading_var), 0.0)
        self.ratio = self.ratio + gain * (reading - self.ratio)
        self.ratio_var = (1.0 - gain) * self.ratio_var
        self.readings = self.readings + usable
        self.anchor_soc = np.where(new, soc, self.anchor_soc)
        self.anchor_var = np.where(new, soc_var, self.anchor_var)
        self.ah_since_anchor = np.where(new, 0.0, self.ah_since_anchor)
        self.anchored |= new

    def state_dict(self) -> dict:
        """The estimate and the open swing of every cell, as plain lists (for state files)."""
        out = {f: [float(x) for x in getattr(self, f)] for f in STATE_FIELDS}
        out["readings"] = [int(x) for x in self.readings]
        return out

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict`; a missing or malformed entry raises ``ValueError``."""
        n = self.ratio.shape
        for f in STATE_FIELDS:
            if f not in data:
                raise ValueError(f"capacity state: missing {f}")
            values = np.asarray(data[f], dtype=np.float64)
            if values.shape != n:
                raise ValueError(f"capacity state {f}: expected {n[0]} values, got {values.shape}")
            setattr(self, f, values)
        self.readings = np.asarray(data["readings"], dtype=np.int64).reshape(n)
        if not (np.all(self.ratio > 0.0) and np.all(self.ratio_var > 0.0)):
            raise ValueError("capacity state: capacity ratios and their variances must be positive")
        self.anchored = np.zeros(n, dtype=bool)
