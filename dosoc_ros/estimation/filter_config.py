"""Everything that tunes the EKF beyond the cell profile, as stored in a Q/R file.

A Q/R file (``params/*/qr.yaml``, written by ``dosoc train qr``) holds ``theta`` and,
optionally, the SOC clip bounds and the initial covariance; the rest of the file
(fitted data, validation RMSE, revision) is provenance that the filter ignores.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.std_calibration import StdCalibration
from dosoc_ros.files import FileFormatError, dump_yaml, load_yaml_mapping

#: SOC bounds of Appendix B.9.2 / B.9.4 (the synthetic benchmark keeps them, to reproduce the paper).
PAPER_SOC_BOUNDS = (0.01, 0.99)
#: SOC bounds of everything else: a full cell reads 1, an empty one 0.
DEFAULT_SOC_BOUNDS = (0.0, 1.0)
#: Initial covariance diag(P0): SOC variance from an OCV lookup, V_rc variance (V^2).
DEFAULT_P0 = (1.0e-3, 1.0e-4)
#: Initial SOC variance when the record's initial SOC is known (e.g. full after a CC-CV charge).
DEFAULT_P0_KNOWN_SOC = 1.0e-6
#: Initial SOC variance of a start under load (not rested): the OCV lookup is then only a
#: rough guess, so the filter is told so and lets the voltage pull it in (std 20 %).
DEFAULT_P0_UNRESTED_SOC = 0.04


@dataclass(frozen=True)
class FilterConfig:
    """Noise model, SOC bounds and initial covariance of the EKF.

    ``load_noise_rel`` widens the measurement variance under load: ``r + (load_noise_rel
    (R0 + R1) I)^2``. A resistance known only to within that fraction makes the predicted
    voltage wrong by as much times the current, so voltage under heavy load should pull the
    SOC less than voltage near rest (0: the paper's constant ``r``).

    ``voltage_error_v`` is the standard deviation of the cell model's own voltage error, which
    is not white noise but persists through a record (its misfit at that temperature and
    load); the EKF considers it in its gain (:meth:`BatchEkf._gain
    <dosoc_ros.estimation.ekf.BatchEkf._gain>`), so many samples of a biased voltage cannot
    pull the SOC further than the model fits (0: the paper's EKF).

    ``innovation_noise_gain`` (``a``) lets the innovation statistics raise the measurement
    variance, never lower it: ``r_k = max(r, a <innov^2>)`` with ``<innov^2>`` the innovation's
    running mean square. Where the model misses the measured voltage by more than ``r`` allows
    (a cold cell, a load it was not fitted on), the filter trusts the voltage less and counts
    more (0: the paper's constant ``r``).

    ``std_calibration`` makes the published ``soc_std`` from the filter's state
    (:mod:`~dosoc_ros.estimation.std_calibration`); it changes no estimate.

    ``resolution_gate_v`` holds the SOC to the charge count while the voltage cannot resolve
    it: no SOC correction while ``|dOCV/dSOC| sqrt(P_SOC)``, the OCV change the filter's own SOC
    uncertainty stands for, is below that many volts. A start known after a full charge then
    stays the count until the uncertainty has grown (or the OCV steepens, near empty) to where a
    model that misses the voltage by tens of millivolts can no longer pull it below the count's
    own accuracy; a start from the OCV, with its wide prior, is corrected as before (0: the
    paper's EKF, to the bit). Not for a profile with hysteresis, whose flat OCV needs every
    correction.
    """

    noise: NoiseModel = field(default_factory=NoiseModel.paper_default)
    soc_bounds: tuple[float, float] = DEFAULT_SOC_BOUNDS
    p0: tuple[float, float] = DEFAULT_P0
    p0_known_soc: float = DEFAULT_P0_KNOWN_SOC
    p0_unrested_soc: float = DEFAULT_P0_UNRESTED_SOC
    load_noise_rel: float = 0.0
    voltage_error_v: float = 0.0
    innovation_noise_gain: float = 0.0
    std_calibration: StdCalibration = field(default_factory=StdCalibration)
    resolution_gate_v: float = 0.0

    def __post_init__(self) -> None:
        if not self.p0_unrested_soc > 0.0:
            raise ValueError(f"p0_unrested_soc must be a positive variance, got {self.p0_unrested_soc}")
        if not 0.0 <= self.load_noise_rel <= 100.0:
            raise ValueError(f"load_noise_rel must be in [0, 100], got {self.load_noise_rel}")
        if not 0.0 <= self.voltage_error_v <= 1.0:
            raise ValueError(f"voltage_error_v must be in [0, 1] V, got {self.voltage_error_v}")
        if not 0.0 <= self.innovation_noise_gain <= 1e6:
            raise ValueError(f"innovation_noise_gain must be in [0, 1e6], got {self.innovation_noise_gain}")
        if not 0.0 <= self.resolution_gate_v <= 0.1:
            raise ValueError(f"resolution_gate_v must be in [0, 0.1] V, got {self.resolution_gate_v}")

    @classmethod
    def load(cls, path: str | Path) -> FilterConfig:
        """Read a Q/R file; a missing or malformed ``theta`` is refused with the file named."""
        data = load_yaml_mapping(path, "Q/R file")
        if "theta" not in data:
            raise FileFormatError(f"Q/R file {path}: missing field 'theta'")
        try:
            noise = NoiseModel(np.asarray(data["theta"], dtype=np.float64))
            bounds = tuple(float(x) for x in data.get("soc_bounds", DEFAULT_SOC_BOUNDS))
            p0 = tuple(float(x) for x in data.get("p0", DEFAULT_P0))
            p0_known = float(data.get("p0_known_soc", DEFAULT_P0_KNOWN_SOC))
            p0_unrested = float(data.get("p0_unrested_soc", DEFAULT_P0_UNRESTED_SOC))
            load_noise = float(data.get("load_noise_rel", 0.0))
            voltage_error = float(data.get("voltage_error_v", 0.0))
            innovation_gain = float(data.get("innovation_noise_gain", 0.0))
            gate = float(data.get("resolution_gate_v", 0.0))
            calibration = StdCalibration.from_dict(data.get("soc_std_calibration"), f"Q/R file {path}")
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"Q/R file {path}: {exc}") from exc
        if len(bounds) != 2 or not 0.0 <= bounds[0] < bounds[1] <= 1.0:
            raise FileFormatError(f"Q/R file {path}: soc_bounds must be [low, high] in [0, 1], got {bounds}")
        if len(p0) != 2 or min(p0) <= 0.0:
            raise FileFormatError(f"Q/R file {path}: p0 must be two positive variances, got {p0}")
        if not p0_known > 0.0:
            raise FileFormatError(
                f"Q/R file {path}: p0_known_soc must be a positive variance, got {p0_known}"
            )
        if noise.theta.ndim != 1:
            raise FileFormatError(f"Q/R file {path}: theta must be a flat list of 3 or 6 numbers")
        try:
            return cls(
                noise,
                bounds,
                p0,
                p0_known,
                p0_unrested,
                load_noise,
                voltage_error,
                innovation_gain,
                calibration,
                gate,
            )
        except ValueError as exc:
            raise FileFormatError(f"Q/R file {path}: {exc}") from exc

    def to_dict(self) -> dict:
        """The fields the filter reads, with Q and R spelled out for people."""
        theta = self.noise.theta
        q_soc, q_vrc, r = self.noise.covariances(np.asarray(1.0))
        return {
            "theta": [float(x) for x in theta],
            "adaptive": bool(self.noise.adaptive),
            "q_at_soh_1": [[float(q_soc), 0.0], [0.0, float(q_vrc)]],
            "r_at_soh_1": float(r),
            "soc_bounds": list(self.soc_bounds),
            "p0": list(self.p0),
            "p0_known_soc": self.p0_known_soc,
            "p0_unrested_soc": self.p0_unrested_soc,
            "load_noise_rel": self.load_noise_rel,
            "voltage_error_v": self.voltage_error_v,
            "innovation_noise_gain": self.innovation_noise_gain,
            "resolution_gate_v": self.resolution_gate_v,
            "soc_std_calibration": self.std_calibration.to_dict(),
        }

    def save(self, path: str | Path, provenance: dict | None = None, header: str = "") -> Path:
        """Write a Q/R file atomically; ``provenance`` is appended under its own keys."""
        return dump_yaml(path, {**self.to_dict(), **(provenance or {})}, header=header)


def initial_soc_variance(settings, known, rested):
    """The SOC variance a record starts with: ``p0_known_soc`` for a given SOC, ``p0[0]`` for an
    OCV guess at rest, ``p0_unrested_soc`` for one under load.

    ``settings`` is a :class:`FilterConfig` or anything with its three fields (the EKF).
    """
    return np.where(known, settings.p0_known_soc, np.where(rested, settings.p0[0], settings.p0_unrested_soc))
