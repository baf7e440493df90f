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
  without the lag of a random walk,
- ``ocv_soc_error``: the error of the profile's OCV curve, as the SOC error it gives an anchor,
  at the SOC knots :data:`OCV_ERROR_KNOTS` (read between them by linear interpolation).

At each anchor the state moves by the counted charge and the throughput (``theta`` by
``rate`` times the cycles since, with a random walk of ``drift_rel_per_sqrt_efc`` for fade
that is not linear) and the anchor's OCV SOC is the measurement: the SOC plus the curve's error
there plus a reading error. The reading error (``ocv_error_v``: noise, relaxation left,
temperature) is new at every anchor; its variance follows from the voltage error through the
curve's slope (a flat OCV, as in LFP, gives anchors that count for little), and every anchor
enters once: the error of an anchor shared by the swing into it and the swing out of it is not
counted twice. The curve's error (``ocv_curve_error_v``) is the same every time the cell rests
at the same SOC and alike at nearby SOCs (correlated over ``ocv_curve_error_length``): without
it the filter takes a fitted curve's local bias as a change of capacity whenever the cell
cycles in a new SOC range, with it swings over different ranges that disagree teach the
filter the curve's error instead. (An error linear in SOC scales every swing alike and stays
indistinguishable from a capacity error; its prior keeps it to the curve's stated accuracy.)
An anchor after a swing smaller than ``min_swing`` moves only the SOC and the curve's error (a
Schmidt update: a short swing under model error says more about the OCV than about the
capacity). Between anchors the capacity follows ``rate``.

What is learned of the curve also reaches the filter (:meth:`RestCapacityEstimator.ocv_correction`,
:mod:`.ocv_correction`): the same bias that would move the capacity would pull every SOC the
filter reads through the curve.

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
from dosoc_ros.estimation.ocv_correction import OcvCorrection, knot_weights
from dosoc_ros.units import S_PER_H

#: The filter's covariance entries of ``s``, ``theta`` and ``rate`` (symmetric 3 x 3), per cell.
COV_FIELDS = ("p_ss", "p_st", "p_sr", "p_tt", "p_tr", "p_rr")
#: Where each of :data:`COV_FIELDS` sits in the covariance.
_COV_INDEX = dict(zip(COV_FIELDS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True))
#: SOCs at which the OCV curve's error is a state (linear interpolation between them).
OCV_ERROR_KNOTS = np.linspace(0.0, 1.0, 11)
#: Where the covariance's OCV-error block starts (after ``s``, ``theta``, ``rate``).
_E = 3
#: What a state file keeps of the estimator, per cell (and ``readings``, ``ocv_soc_error`` and ``cov``).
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
    #: Error of an OCV read at the end of such a rest that is new at every rest (noise, relaxation
    #: left, temperature).
    ocv_error_v: float = 0.005
    #: Error of the profile's OCV curve (a fitted curve is good to a few mV), the same at every rest
    #: at one SOC; 0 takes the curve as exact (each anchor's error then is ``ocv_error_v`` alone).
    ocv_curve_error_v: float = 0.005
    #: SOC distance over which the curve's error is alike (the correlation length of its prior).
    ocv_curve_error_length: float = 0.3
    #: Prior standard deviation of the capacity, as a fraction of the prior: where the prior is a record's
    #: placeholder SOH (a cell of unknown age) its capacity lies anywhere from about 70 to 100 % of the
    #: nominal; a state file's estimate replaces the prior with its own variance.
    prior_rel: float = 0.10
    #: Random-walk standard deviation of the capacity per square-root EFC, as a fraction (fade
    #: that does not follow the rate).
    drift_rel_per_sqrt_efc: float = 0.01
    #: Prior standard deviation of the fade rate, as a fraction of the capacity per EFC (cells
    #: lose 0.01-0.1 % per cycle in service, hot or abused ones more; the data set the rate).
    fade_rate_prior_per_efc: float = 0.01

    def __post_init__(self) -> None:
        for name in ("rest_s", "min_swing", "ocv_error_v", "ocv_curve_error_length", "prior_rel"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"capacity setting {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("ocv_curve_error_v", "drift_rel_per_sqrt_efc", "fade_rate_prior_per_efc"):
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
        t_ref = np.full(OCV_ERROR_KNOTS.shape, profile.t_ref_c)
        #: The profile's OCV slope at the knots (V per unit SOC, reference temperature).
        self.knot_slope = profile.ocv_surface.value_and_slope(OCV_ERROR_KNOTS, t_ref)[1]
        prior_soh = np.asarray(prior_soh, dtype=np.float64)
        shape = prior_soh.shape
        ratio = 1.0 - profile.k_q_age * (1.0 - prior_soh)
        self.theta = 1.0 / ratio
        self.rate = np.zeros(shape)
        self.ocv_soc_error = np.zeros((*shape, len(OCV_ERROR_KNOTS)))
        self.cov = np.zeros((*shape, _E + len(OCV_ERROR_KNOTS), _E + len(OCV_ERROR_KNOTS)))
        self.cov[..., 0, 0] = _UNANCHORED_VAR
        self.cov[..., 1, 1] = (self.settings.prior_rel * self.theta) ** 2
        self.cov[..., 2, 2] = (self.settings.fade_rate_prior_per_efc * self.theta) ** 2
        self.cov[..., _E:, _E:] = self._curve_error_prior()
        self.vrc_v = np.zeros(shape)
        self.readings = np.zeros(shape, dtype=np.int64)
        self.rest_s = np.zeros(shape)
        self.anchored = np.zeros(shape, dtype=bool)
        self.anchor_soc = np.full(shape, np.nan)
        self.charge_since_anchor = np.zeros(shape)
        self.efc_since_anchor = np.zeros(shape)

    def _curve_error_prior(self) -> np.ndarray:
        """Prior covariance of the OCV curve's SOC error at the knots: ``ocv_curve_error_v`` through the
        curve's slope at the reference temperature, correlated over ``ocv_curve_error_length``."""
        std = self.settings.ocv_curve_error_v / np.maximum(np.abs(self.knot_slope), MIN_OCV_SLOPE_V)
        gap = OCV_ERROR_KNOTS[:, None] - OCV_ERROR_KNOTS[None, :]
        return np.outer(std, std) * np.exp(-0.5 * (gap / self.settings.ocv_curve_error_length) ** 2)

    # The 3 x 3 block of s, theta and rate, by the names a state file keeps.
    p_ss, p_st, p_sr, p_tt, p_tr, p_rr = (
        property(lambda self, at=_COV_INDEX[name]: self.cov[..., at[0], at[1]]) for name in COV_FIELDS
    )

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

    def ocv_correction(self) -> OcvCorrection:
        """What the cells' rests taught of the profile's OCV curve, for the filter to take back out
        (:mod:`.ocv_correction`): zeros until an anchor has moved it."""
        return OcvCorrection(self.ocv_soc_error.copy(), self.ocv_soc_error * self.knot_slope)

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
        swing = np.abs(x[..., 0] - self.anchor_soc)
        usable = later & np.isfinite(swing) & (swing >= self.settings.min_swing)
        # The reading is the SOC plus the curve's error where it was read: h = e0 + the knots' weights.
        h = np.zeros(x.shape)
        h[..., 0] = 1.0
        h[..., _E:] = knot_weights(soc, len(OCV_ERROR_KNOTS))
        ph = np.einsum("...ij,...j->...i", p, h)
        innovation_var = np.einsum("...i,...i->...", h, ph) + soc_var
        gain = ph / innovation_var[..., None]
        # A short swing keeps theta and rate (K = 0 there), and the Joseph form keeps P right for that gain.
        gain[..., 1:_E] = np.where(usable[..., None], gain[..., 1:_E], 0.0)
        residual = soc - np.einsum("...i,...i->...", h, x)
        x_updated = x + gain * residual[..., None]
        p_updated = _joseph(p, gain, h, soc_var)
        # A first anchor: the capacity, rate and curve error only move over the cycles before it, and the SOC
        # is the reading less the curve's error there, uncorrelated with the capacity and rate.
        x_first = x.copy()
        x_first[..., 0] = soc - np.einsum("...i,...i->...", h[..., _E:], x[..., _E:])
        p_first = p.copy()
        p_first[..., 0, :] = 0.0
        p_first[..., :, 0] = 0.0
        pe_h = -np.einsum("...ij,...j->...i", p[..., _E:, _E:], h[..., _E:])
        p_first[..., 0, _E:] = pe_h
        p_first[..., _E:, 0] = pe_h
        p_first[..., 0, 0] = soc_var - np.einsum("...i,...i->...", h[..., _E:], pe_h)
        x_new = np.where(first[..., None], x_first, x_updated)
        p_new = np.where(first[..., None, None], p_first, p_updated)
        self.anchor_soc = np.where(new, x_new[..., 0], self.anchor_soc)
        self.theta = np.where(new, x_new[..., 1], self.theta)
        self.rate = np.where(new, x_new[..., 2], self.rate)
        self.ocv_soc_error = np.where(new[..., None], x_new[..., _E:], self.ocv_soc_error)
        self.cov = np.where(new[..., None, None], p_new, self.cov)
        self.readings = self.readings + usable
        self.charge_since_anchor = np.where(new, 0.0, self.charge_since_anchor)
        self.efc_since_anchor = np.where(new, 0.0, self.efc_since_anchor)
        self.anchored |= new

    def _predicted(self) -> tuple[np.ndarray, np.ndarray]:
        """State and covariance moved from the last anchor over the charge and cycles since (``x' = F x``)."""
        u, d = self.charge_since_anchor, self.efc_since_anchor
        n = self.cov.shape[-1]
        f = np.broadcast_to(np.eye(n), self.cov.shape).copy()
        f[..., 0, 1] = -u
        f[..., 0, 2] = -0.5 * u * d
        f[..., 1, 2] = d
        soc = np.where(np.isfinite(self.anchor_soc), self.anchor_soc, 0.0)
        x = np.concatenate([np.stack([soc, self.theta, self.rate], -1), self.ocv_soc_error], axis=-1)
        x_new = np.einsum("...ij,...j->...i", f, x)
        p_new = np.einsum("...ik,...kl,...jl->...ij", f, self.cov, f)
        p_new[..., 1, 1] = p_new[..., 1, 1] + self.settings.drift_rel_per_sqrt_efc**2 * d
        return x_new, p_new

    def state_dict(self) -> dict:
        """The estimate and the open swing of every cell, as plain lists (for state files)."""
        out = {f: [float(x) for x in getattr(self, f)] for f in STATE_FIELDS}
        out["readings"] = [int(x) for x in self.readings]
        out["ocv_soc_error"] = self.ocv_soc_error.tolist()
        out["cov"] = self.cov.tolist()
        return out

    def load_state_dict(self, data: dict) -> None:
        """Continue from :meth:`state_dict` (or a state of an earlier filter: one without the OCV curve's
        error starts it at its prior, one of the capacity-only filter also starts the fade rate at 0); a
        missing or malformed entry raises ``ValueError``."""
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
        cov = np.zeros(self.cov.shape)
        cov[..., _E:, _E:] = self._curve_error_prior()
        for name, (i, j) in _COV_INDEX.items():
            cov[..., i, j] = cov[..., j, i] = values.pop(name)
        error = np.zeros(self.ocv_soc_error.shape)
        if "cov" in data or "ocv_soc_error" in data:
            for key, shape in (("cov", cov.shape), ("ocv_soc_error", error.shape)):
                if key not in data:
                    raise ValueError(f"capacity state: missing {key}")
                value = np.asarray(data[key], dtype=np.float64)
                if value.shape != shape:
                    raise ValueError(f"capacity state {key}: expected shape {shape}, got {value.shape}")
            cov = np.asarray(data["cov"], dtype=np.float64)
            error = np.asarray(data["ocv_soc_error"], dtype=np.float64)
            _check_covariance(cov, error)
        for f, v in values.items():
            setattr(self, f, v)
        self.cov = cov
        self.ocv_soc_error = error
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


def _check_covariance(cov: np.ndarray, error: np.ndarray) -> None:
    """Refuse a state file's covariance no filter can hold: not finite, not symmetric, a negative
    variance or no capacity variance (and a curve error that is not finite)."""
    diagonal = np.diagonal(cov, axis1=-2, axis2=-1)
    if not (np.all(np.isfinite(cov)) and np.all(np.isfinite(error))):
        raise ValueError("capacity state: cov and ocv_soc_error must be finite")
    if not np.allclose(cov, np.swapaxes(cov, -1, -2), rtol=1e-9, atol=1e-15):
        raise ValueError("capacity state: cov must be symmetric")
    if np.any(diagonal < 0.0) or not np.all(cov[..., 1, 1] > 0.0):
        raise ValueError(
            "capacity state: cov must have non-negative variances and a positive capacity variance"
        )


def _joseph(p: np.ndarray, gain: np.ndarray, h: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``(I - K h^T) P (I - K h^T)^T + K R K^T`` for a scalar measurement ``h^T x``."""
    a = np.eye(p.shape[-1]) - gain[..., :, None] * h[..., None, :]
    noise = gain[..., :, None] * gain[..., None, :] * r[..., None, None]
    return np.einsum("...ik,...kl,...jl->...ij", a, p, a) + noise
