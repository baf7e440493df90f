"""How should a start under load guess its SOC? The Panasonic 18650PF fit records started mid-run.

    .venv/bin/python scripts/panasonic_start_study.py      # about a minute on one core

Each fit record (Cycle 1-4 and NN at the five temperatures, :func:`dosoc_ros.data.panasonic.fit_records`;
the test drives US06 and HWFET are not read) is cut at 20 % of its rows with no SOC hint
(:func:`~dosoc_ros.data.panasonic.mid_start`), so the filter takes its first SOC from the voltage
of a sample under load. Two guesses are compared, through the shipped DO-EKF
(``params/panasonic_18650pf``, no residual, on the profile's SOH forecast):

- ``V_rc = 0``: the OCV of the voltage with the ohmic drop ``I R0`` put back, as if the cell
  had just been switched on;
- ``V_rc = I R1``: also the steady-state polarization of that current put back;
- ``V_rc since full``: the polarization built under that current since the cell was full
  (:func:`~dosoc_ros.estimation.estimator.loaded_start`, what the estimators do); on these
  cells' short time constants nearly the steady state.

The filter's own ``V_rc`` starts where :func:`~dosoc_ros.estimation.estimator.loaded_start`
puts it in every row; the rows differ in the first SOC only.

Printed: the mean and largest error of the first SOC, and the DO-EKF's mean SOC RMSE per
temperature, in percent.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.ekf import BatchEkf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.paths import params_dir


class UnpolarizedStartEkf(BatchEkf):
    """The DO-EKF with the first SOC from the voltage with no RC voltage (``V_rc = 0``)."""

    def initial_soc(self, voltage_v, current_a, temperature_c, soh) -> np.ndarray:
        soc = self.profile.soc_at_voltage(voltage_v, current_a, temperature_c, soh)
        return np.clip(soc, *self.soc_bounds)


class SteadyStateStartEkf(BatchEkf):
    """The DO-EKF with the first SOC from the voltage with the steady-state ``V_rc = I R1`` (none at rest)."""

    def initial_soc(self, voltage_v, current_a, temperature_c, soh) -> np.ndarray:
        r1_ohm = self.profile.effective(temperature_c, soh).r1_ohm
        rested = estimator.is_rested(current_a, self.profile.capacity_ah)
        vrc = np.where(rested, 0.0, current_a * r1_ohm)
        soc = self.profile.soc_at_voltage(voltage_v, current_a, temperature_c, soh, vrc)
        return np.clip(soc, *self.soc_bounds)


def row(label: str, ekf: BatchEkf, batch: SequenceBatch, temps: np.ndarray) -> str:
    soc = np.clip(estimator.run(ekf, batch.forecast(ekf.profile)).soc, *ekf.soc_bounds)
    first = 100 * np.abs(soc[:, 0] - batch.soc_true[:, 0])
    rmse = 100 * metrics.per_sequence(batch, soc, "rmse")
    per_t = " | ".join(f"{rmse[temps == t].mean():.3f}" for t in panasonic.TEMPERATURES_C)
    return f"| {label} | {first.mean():.2f} | {first.max():.2f} | {per_t} | {rmse.mean():.3f} |"


def main() -> int:
    folder = params_dir() / "panasonic_18650pf"
    profile = CellProfile.load(folder / "cell.yaml")
    config = FilterConfig.load(folder / "qr.yaml")
    records = panasonic.fit_records()
    batch = SequenceBatch.from_records([panasonic.mid_start(r) for r in records])
    temps = np.array([r.meta["ambient_c"] for r in records])
    heads = " | ".join(f"RMSE {t:g} degC" for t in panasonic.TEMPERATURES_C)
    print(f"| first SOC from | first SOC error, mean | largest | {heads} | RMSE, mean |")
    print("| --- " * (4 + len(panasonic.TEMPERATURES_C)) + "|")
    print(row("V_rc = 0", UnpolarizedStartEkf.from_config(profile, config), batch, temps))
    print(row("V_rc = I R1", SteadyStateStartEkf.from_config(profile, config), batch, temps))
    print(row("V_rc since full", BatchEkf.from_config(profile, config), batch, temps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
