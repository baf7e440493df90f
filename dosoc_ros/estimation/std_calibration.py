"""The published SOC standard deviation: the filter's covariance plus the model errors it ignores.

The DO-EKF's Q and R are fitted for accuracy (the paper's objective is RMSE), not for
consistency, and its model is never exact: on a cell, temperature or start it was not fitted
on, ``sqrt(P00)`` says 0.5 % while the error is 5 %. Two errors an EKF cannot average away
are carried beside the filter as *sensitivities* (a covariance analysis of the filter with its
own gains, so the estimate itself is untouched):

- ``gb0``: how much a constant voltage error of the model (1 V of misfit at this temperature
  and load) has moved the SOC, through every gain applied so far;
- ``gq0``: how much a capacity wrong by 100 % has moved it (the charge counted, less what the
  voltage corrected).

The published variance is ``white_scale P00 + (voltage_error_v^2 + innovation_weight
<innov^2>) gb0^2 + capacity_error_rel^2 gq0^2``, where ``<innov^2>`` is the filter's mean
squared innovation over about ``innovation_window_s``: a model that misses the measured voltage
by more than it should widens the band where it happens. The four numbers are fitted on
validation records (``dosoc train calibrate``, and at the end of ``dosoc train qr``) so that
about 95 % of the truth lies within two standard deviations; the identity (1, 0, 0, 0) is the
filter's own covariance.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from dosoc_ros.files import FileFormatError

#: Window of the innovation's running mean square (about one drive cycle's worth of loads).
DEFAULT_INNOVATION_WINDOW_S = 300.0
#: Innovation RMS above which the cell profile does not fit the cell (``ekf_node``'s
#: ``misfit_warn_v``, ``dosoc estimate``'s warning): a profile fitted to its cell reads 10 to 30 mV
#: (Panasonic 25 degC drives 24 mV; a NASA-fitted profile on them 105 to 122 mV).
MISFIT_WARN_V = 0.04


@dataclass(frozen=True)
class StdCalibration:
    """How the published SOC standard deviation is made from the filter's state."""

    white_scale: float = 1.0
    voltage_error_v: float = 0.0
    innovation_weight: float = 0.0
    capacity_error_rel: float = 0.0
    innovation_window_s: float = DEFAULT_INNOVATION_WINDOW_S

    def __post_init__(self) -> None:
        checks = (
            ("white_scale", self.white_scale, 0.0 < self.white_scale <= 100.0, "in (0, 100]"),
            ("voltage_error_v", self.voltage_error_v, 0.0 <= self.voltage_error_v <= 1.0, "in [0, 1] V"),
            (
                "innovation_weight",
                self.innovation_weight,
                0.0 <= self.innovation_weight <= 100.0,
                "in [0, 100]",
            ),
            (
                "capacity_error_rel",
                self.capacity_error_rel,
                0.0 <= self.capacity_error_rel <= 1.0,
                "in [0, 1]",
            ),
            ("innovation_window_s", self.innovation_window_s, self.innovation_window_s > 0.0, "> 0 s"),
        )
        for name, value, ok, rule in checks:
            if not ok:
                raise ValueError(f"soc_std_calibration.{name} must be {rule}, got {value!r}")

    @property
    def is_identity(self) -> bool:
        """Whether the published deviation is the filter's own ``sqrt(P00)``."""
        return self == StdCalibration(innovation_window_s=self.innovation_window_s)

    def variance(self, p00, gb0, gq0, innov_ms_v2):
        """The published SOC variance (numpy arrays, torch tensors or floats alike)."""
        bias_var = self.voltage_error_v**2 + self.innovation_weight * innov_ms_v2
        return self.white_scale * p00 + bias_var * gb0 * gb0 + self.capacity_error_rel**2 * gq0 * gq0

    def to_dict(self) -> dict:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: object, where: str) -> StdCalibration:
        """Read the ``soc_std_calibration`` block of a Q/R file; unknown keys are refused by name."""
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise FileFormatError(f"{where}: soc_std_calibration must be a mapping, got {data!r}")
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise FileFormatError(f"{where}: soc_std_calibration has unknown keys {unknown}")
        try:
            return cls(**{k: float(v) for k, v in data.items()})
        except (TypeError, ValueError) as exc:
            raise FileFormatError(f"{where}: {exc}") from exc
