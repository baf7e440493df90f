"""Online capacity from partial swings between rests, for cells that are never fully cycled.

The causal SOH rule (:mod:`dosoc_ros.cell.soh`) takes the previous record's discharged charge
as the capacity, which only means capacity when records are full discharges. A BMS sees
partial swings instead: a cell rests, works, rests again. At the end of each long enough rest
the OCV gives the SOC (an *anchor*); between two anchors the counted charge says how far the
SOC should have moved for a given capacity.

Each cell carries a small linear Kalman filter over its anchors, with the state

- ``s``: the SOC at the last anchor,
- ``theta``: the inverse capacity, as nominal over true (1 / ``ratio``; the SOC change is
  linear in it: ``s' = s - u theta``, ``u`` the charge counted since, in nominal capacities),
- ``rate``: how fast ``theta`` grows per equivalent full cycle (``EFC``: the charge moved
  both ways over twice the nominal capacity), so that a cell which keeps fading is followed
  without the lag of a random walk.

At each anchor the state moves by the counted charge and the throughput (``theta`` by
``rate`` times the cycles since, with a random walk of ``drift_rel_per_sqrt_efc`` for fade
that is not linear) and the anchor's OCV SOC is the measurement. Its variance follows from the
OCV reading error through the curve's slope (a flat OCV, as in LFP, gives anchors that count
for little), and every anchor enters once: the error of an anchor shared by the swing into it
and the swing out of it is not counted twice. An anchor after a swing smaller than
``min_swing`` moves only the SOC (a Schmidt update: a short swing under model error says more
about the OCV than about the capacity). Between anchors the capacity follows ``rate``.

The estimate is kept relative to the profile's capacity at the same temperature and SOH 1, and
reported as the SOH that gives the profile that capacity (through its ``k_q_age``). The counted
charge is divided by that temperature's nominal capacity sample by sample (the model's own SOC
equation). The RC voltage left at the end of a rest is taken off the anchor's voltage with the
profile's own RC model. Vectorised over cells; positive current is discharge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.estimation.estimator import REST_C_RATE
from dosoc_ros.units import S_PER_H

#: The filter's covariance entries (symmetric 3 x 3 over ``s``, ``theta``, ``rate``), per cell.
COV_FIELDS = ("p_ss", "p_st", "p_sr", "p_tt", "p_tr", "p_rr")
#: What a state file keeps of the estimator, per cell (and ``readings``).
STATE_FIELDS = (
    "theta",
    "rate",
    *COV_FIELDS,
    "anchor_soc",
    "charge_since_anchor",
    "efc_since_anchor",
    "rest_s",
    "vrc_v",
)
#: The fields of a state written before the fade-rate filter (its capacity is kept, the rate starts at 0).
LEGACY_STATE_FIELDS = ("ratio", "ratio_var", "anchor_soc", "anchor_var", "ah_since_anchor", "rest_s", "vrc_v")
#: Smallest |dOCV/dSOC| (V per unit SOC) an anchor's SOC error is divided by.
MIN_OCV_SLOPE_V = 1e-3
#: Variance of the SOC before the first anchor (unknown).
_UNANCHORED_VAR = 1.0


@dataclass(frozen=True)
class CapacitySettings:
    """When an anchor is taken, how much each is trusted, and how fast the capacity may change."""

    #: Rest (``|I|`` at most C/20) after which the voltage is taken as the OCV.
    rest_s: float = 600.0
    #: Smallest SOC change between two anchors that moves the capacity (and counts as a reading).
    min_swing: float = 0.2
    #: Error of an OCV read at the end of such a rest (relaxation left, hysteresis, model).
    ocv_error_v: float = 0.01
    #: Prior standard deviation of the capacity, as a fraction of the prior: where the prior is a record's
    #: placeholder SOH (a cell of unknown age) its capacity lies anywhere from about 70 to 100 % of the
    #: nominal; a state file's estimate replaces the prior with its own variance.
    prior_rel: float = 0.10
    #: Random-walk standard deviation of the capacity per square-root EFC, as a fraction (fade
    #: that does not follow the rate).
    drift_rel_per_sqrt_efc: float = 0.003
    #: Prior standard deviation of the fade rate, as a fraction of the capacity per EFC (cells
    #: lose 0.01-0.1 % per cycle in service, hot or abused ones more; the data set the rate).
    fade_rate_prior_per_efc: float = 0.01

    def __post_init__(self) -> None:
        for name in ("rest_s", "min_swing", "ocv_error_v", "prior_rel"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"capacity setting {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("drift_rel_per_sqrt_efc", "fade_rate_prior_per_efc"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"capacity setting {name} must be >= 0, got {getattr(self, name)!r}")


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
        ratio = 1.0 - profile.k_q_age * (1.0 - prior_soh)
        self.theta = 1.0 / ratio
        self.rate = np.zeros(shape)
        zeros = np.zeros(shape)
        self.p_ss, self.p_st, self.p_sr, self.p_tr = (zeros.copy() for _ in range(4))
        self.p_ss[:] = _UNANCHORED_VAR
        self.p_tt = (self.settings.prior_rel * self.theta) ** 2
        self.p_rr = np.full(shape, (self.settings.fade_rate_prior_per_efc * self.theta) ** 2)
        self.vrc_v = np.zeros(shape)
        self.readings = np.zeros(shape, dtype=np.int64)
        self.rest_s = np.zeros(shape)
        self.anchored = np.zeros(shape, dtype=bool)
        self.anchor_soc = np.full(shape, np.nan)
        self.charge_since_anchor = np.zeros(shape)
        self.efc_since_anchor = np.zeros(shape)

    @property
    def theta_now(self) -> np.ndarray:
        """The inverse capacity now: the last anchor's, moved by the fade rate over the cycles since."""
        return self.theta + self.rate * self.efc_since_anchor

    @property
    def theta_var_now(self) -> np.ndarray:
        d = self.efc_since_anchor
        return (
            self.p_tt + 2.0 * d * self.p_tr + d * d * self.p_rr + self.settings.drift_rel_per_sqrt_efc**2 * d
        )

    @property
    def ratio(self) -> np.ndarray:
        """The capacity now, as a fraction of the profile's at SOH 1 and the same temperature."""
        return 1.0 / self.theta_now

    @property
    def ratio_var(self) -> np.ndarray:
        return self.theta_var_now / self.theta_now**4

    @property
    def fade_per_efc(self) -> np.ndarray:
        """The estimated capacity loss per equivalent full cycle, as a fraction of the capacity."""
        return self.rate / self.theta_now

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
        charge_h = current_a * dt / S_PER_H
        self.charge_since_anchor = self.charge_since_anchor + charge_h / params.q_eff_ah
        self.efc_since_anchor = self.efc_since_anchor + np.abs(charge_h) / (2.0 * self.profile.capacity_ah)
        new = resting & ~self.anchored & (self.rest_s >= self.settings.rest_s)
        if new.any():
            self._anchor(new, current_a, voltage_v, temperature_c)
        return new

    def _anchor(self, new: np.ndarray, current_a, voltage_v, temperature_c) -> None:
        """An anchor for the cells in ``new``: the filter moved over the swing, then corrected by the OCV."""
        soc = self.profile.soc_at_voltage(voltage_v + self.vrc_v, current_a, temperature_c, self.soh)
        _, slope = self.profile.ocv_surface.value_and_slope(soc, temperature_c)
        soc_var = (self.settings.ocv_error_v / np.maximum(np.abs(slope), MIN_OCV_SLOPE_V)) ** 2
        first = new & ~np.isfinite(self.anchor_soc)
        later = new & ~first
        x, p = self._predicted()
        swing = np.abs(x[0] - self.anchor_soc)
        usable = later & np.isfinite(swing) & (swing >= self.settings.min_swing)
        # Measurement of s alone: gain K = P[:, 0] / (P[0, 0] + R); a short swing keeps theta and rate (K = 0
        # there), and the Joseph form keeps P right for that gain.
        innovation_var = p[0][0] + soc_var
        gain = [p[i][0] / innovation_var for i in range(3)]
        gain[1] = np.where(usable, gain[1], 0.0)
        gain[2] = np.where(usable, gain[2], 0.0)
        residual = soc - x[0]
        updated = [x[i] + gain[i] * residual for i in range(3)]
        p_updated = _joseph(p, gain, soc_var)
        # A first anchor: the capacity and rate only move over the cycles before it, and the SOC is
        # the anchor's, uncorrelated with them.
        state = {"anchor_soc": (soc, updated[0]), "theta": (x[1], updated[1]), "rate": (x[2], updated[2])}
        for name, (i, j) in zip(COV_FIELDS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True):
            on_first = soc_var if name == "p_ss" else (p[i][j] if i > 0 else 0.0)
            state[name] = (on_first, p_updated[i][j])
        for name, (on_first, on_later) in state.items():
            setattr(self, name, np.where(first, on_first, np.where(later, on_later, getattr(self, name))))
        self.readings = self.readings + usable
        self.charge_since_anchor = np.where(new, 0.0, self.charge_since_anchor)
        self.efc_since_anchor = np.where(new, 0.0, self.efc_since_anchor)
        self.anchored |= new

    def _predicted(self) -> tuple[list, list]:
        """State and covariance moved from the last anchor over the charge and cycles since (``x' = F x``)."""
        u, d = self.charge_since_anchor, self.efc_since_anchor
        f = ((1.0, -u, -0.5 * u * d), (0.0, 1.0, d), (0.0, 0.0, 1.0))
        x = (np.where(np.isfinite(self.anchor_soc), self.anchor_soc, 0.0), self.theta, self.rate)
        p = _symmetric(self.p_ss, self.p_st, self.p_sr, self.p_tt, self.p_tr, self.p_rr)
        x_new = [sum(f[i][k] * x[k] for k in range(3)) for i in range(3)]
        fp = [[sum(f[i][k] * p[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
        p_new = [[sum(fp[i][k] * f[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        p_new[1][1] = p_new[1][1] + self.settings.drift_rel_per_sqrt_efc**2 * d
        return x_new, p_new

    def state_dict(self) -> dict:
        """The estimate and the open swing of every cell, as plain lists (for state files)."""
        out = {f: [float(x) for x in getattr(self, f)] for f in STATE_FIELDS}
        out["readings"] = [int(x) for x in self.readings]
        return out

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict` (or a state of the earlier capacity-only filter, whose
        fade rate starts at 0); a missing or malformed entry raises ``ValueError``."""
        n = self.theta.shape
        legacy = "theta" not in data and "ratio" in data
        values = {}
        for f in LEGACY_STATE_FIELDS if legacy else STATE_FIELDS:
            if f not in data:
                raise ValueError(f"capacity state: missing {f}")
            values[f] = np.asarray(data[f], dtype=np.float64)
            if values[f].shape != n:
                raise ValueError(f"capacity state {f}: expected {n[0]} values, got {values[f].shape}")
        if "readings" not in data:
            raise ValueError("capacity state: missing readings")
        if legacy:
            values = self._from_legacy(values)
        if not (np.all(values["theta"] > 0.0) and np.all(values["p_tt"] > 0.0)):
            raise ValueError("capacity state: capacity ratios and their variances must be positive")
        for f, v in values.items():
            setattr(self, f, v)
        self.readings = np.asarray(data["readings"], dtype=np.int64).reshape(n)
        self.anchored = np.zeros(n, dtype=bool)

    def _from_legacy(self, old: dict) -> dict:
        ratio, ratio_var = old["ratio"], old["ratio_var"]
        if not (np.all(ratio > 0.0) and np.all(ratio_var > 0.0)):
            raise ValueError("capacity state: capacity ratios and their variances must be positive")
        theta = 1.0 / ratio
        zeros = np.zeros_like(theta)
        return {
            "theta": theta,
            "rate": zeros,
            "p_ss": np.where(np.isfinite(old["anchor_var"]), old["anchor_var"], _UNANCHORED_VAR),
            "p_st": zeros,
            "p_sr": zeros,
            "p_tt": ratio_var * theta**4,
            "p_tr": zeros,
            "p_rr": (self.settings.fade_rate_prior_per_efc * theta) ** 2,
            "anchor_soc": old["anchor_soc"],
            "charge_since_anchor": old["ah_since_anchor"] / self.profile.capacity_ah,
            "efc_since_anchor": zeros,
            "rest_s": old["rest_s"],
            "vrc_v": old["vrc_v"],
        }


def _symmetric(ss, st, sr, tt, tr, rr) -> list:
    return [[ss, st, sr], [st, tt, tr], [sr, tr, rr]]


def _joseph(p: list, gain: list, r: np.ndarray) -> list:
    """``(I - K H) P (I - K H)^T + K R K^T`` for a measurement of the first state (``H = e0``)."""
    a = [[(1.0 if i == j else 0.0) - (gain[i] if j == 0 else 0.0) for j in range(3)] for i in range(3)]
    ap = [[sum(a[i][k] * p[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return [
        [sum(ap[i][k] * a[j][k] for k in range(3)) + gain[i] * gain[j] * r for j in range(3)]
        for i in range(3)
    ]
