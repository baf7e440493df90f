"""How much should the DO-EKF trust the voltage on the Panasonic 18650PF, so that it is never worse
than Coulomb counting from the same start?

It reads the fit records only (Cycle 1-4 and NN at the five temperatures,
:func:`dosoc_ros.data.panasonic.fit_records`), each from a FULL start (``soc0 = 1`` known) and a
MID start (:func:`~dosoc_ros.data.panasonic.mid_start`: 20 % of the rows, no SOC hint). The
test drives (US06, HWFET) are not read. Every candidate runs through the project's one
estimator loop (:func:`dosoc_ros.estimation.estimator.run` on the profile's SOH forecast, as
:class:`~dosoc_ros.estimation.pipeline.Pipeline` runs the DO-EKF, without the residual model);
Coulomb counting is the registered ``coulomb`` estimator from the same start (1 for FULL, the
OCV of the first sample for MID), as the benchmark's "Coulomb (EKF start)".

    .venv/bin/python scripts/panasonic_trust_study.py        # about 3 minutes on one core

Candidates, each a change of the shipped ``params/panasonic_18650pf/qr.yaml`` only:

- a: the SOC process noise from a current-sensor error model instead of the fitted constant:
  white, ``q_SOC = (g u)^2 + (s dt / 3600 Q)^2`` per step (``u`` the step's counted charge
  fraction, ``g`` the gain error, ``s`` the white current noise), or a gain error that persists
  through the record, ``q_SOC = g^2 ((C + |u|)^2 - C^2)`` with ``C`` the charge fraction counted
  since the start (the prior SOC variance is then ``p0 + (g C)^2``, the error variance of
  Coulomb counting from that start);
- b: the initial SOC variance of a known start (``p0_known_soc``) made as small as the start is
  known, with a small SOC process noise;
- c: the innovation-based measurement variance (``innovation_noise_gain``) raised;
- d: the cell model's own voltage error per temperature (the RMS of the innovation of Coulomb
  counting from the reference SOC on Cycle 1-4 at that temperature), either added to R as
  white noise or considered as a persistent error (the EKF's Schmidt ``voltage_error_v``),
  and the constant ``voltage_error_v`` for comparison;
- e: a resolution gate: no SOC correction while the predicted SOC spread seen in the voltage,
  ``|dOCV/dSOC| sqrt(P_SOC)``, is below a few millivolts (the voltage cannot resolve an SOC
  error that small), so a known start is counted until its uncertainty grows visible.

A second table runs DO-EKFRes (the shipped ``residual.pt``, trained on these fit records, so
in-sample) on the shipped filter and on the proposed one, with the correction never held (the
model file's ``min_filter_soc_std`` set to 0 here) and with it applied only where the filter's own
SOC standard deviation ``sqrt(P_SOC)`` is at least 0.1 % (a correction cannot improve an
estimate already known better than the residual's error; the shipped file holds it so).

Figures: mean SOC RMSE (%) per temperature for each start, and the worst margin over the 25
records of each start (the largest ``RMSE(candidate) - RMSE(Coulomb, same start)`` in
percentage points; at most 0 meets "never worse than Coulomb").
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace

import numpy as np

from dosoc_ros.cell import ecm
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import estimator as est
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.ekf import BatchEkf, filter_settings
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator

PARAMS = "params/panasonic_18650pf"
#: The residual's correction applies only where the filter's raw SOC std is at least this.
RESIDUAL_MIN_STD = 1e-3
#: Hours to amperes-seconds.
S_PER_H = 3600.0


@dataclass(frozen=True)
class Candidate:
    """A Q/R file's settings changed, and the noise terms the shipped EKF has no field for."""

    name: str
    changes: dict
    #: Current-sensor model ``(gain error, white current noise in A)`` for ``q_SOC``; None: theta's.
    sensor: tuple[float, float] | None = None
    #: The model voltage error per temperature added to R as white noise.
    white_model_error: bool = False
    #: The model voltage error per temperature considered as persistent (Schmidt).
    consider_model_error: bool = False
    #: Factor on the per-temperature model voltage error.
    model_error_scale: float = 1.0
    #: Gain error of a current sensor whose error persists through a record: ``q_SOC`` grows the
    #: prior SOC variance to ``p0 + (g C)^2``, ``C`` the charge fraction counted since the start
    #: (the error variance of Coulomb counting from that start); 0: not used.
    correlated_gain: float = 0.0


class TrustEkf(BatchEkf):
    """The shipped :class:`BatchEkf` kernel with a sensor-error ``q_SOC`` and a per-temperature
    model voltage error (white or considered); the resolution gate is the filter's own
    (``resolution_gate_v``); the batch path only (every run here has 25 cells)."""

    def __init__(self, profile: CellProfile, config: FilterConfig, candidate: Candidate, error_table):
        super().__init__(profile, config.noise, **filter_settings(config))
        self.candidate = candidate
        self.error_table = error_table
        self.counted = None

    def start(self, soc0, known=False, soh=1.0, which=None, rested=True) -> None:
        super().start(soc0, known, soh, which, rested)
        fresh = np.zeros(np.shape(self.state.soc))
        self.counted = fresh if which is None or self.counted is None else np.where(which, 0.0, self.counted)

    def _model_error(self, temperature_c: np.ndarray) -> np.ndarray:
        temps, volts = self.error_table
        return self.candidate.model_error_scale * np.interp(temperature_c, temps, volts)

    def step(self, current_a, voltage_v, temperature_c, dt_s, soh, active=None):
        soh = np.asarray(soh, dtype=np.float64)
        params = self.profile.effective(temperature_c, soh)
        q_soc, q_vrc, r = self._covariances(soh)
        if self.load_noise_rel > 0.0:
            r = r + self._load_variance(params, current_a)
        c = self.candidate
        if c.sensor is not None:
            gain, noise_a = c.sensor
            u = ecm.charge_fraction(current_a, dt_s, params.q_eff_ah)
            q_soc = (gain * u) ** 2 + (noise_a * dt_s / (S_PER_H * params.q_eff_ah)) ** 2
        if c.correlated_gain > 0.0:
            u = np.abs(ecm.charge_fraction(current_a, dt_s, params.q_eff_ah))
            if active is not None:
                u = np.where(active, u, 0.0)
            q_soc = c.correlated_gain**2 * ((self.counted + u) ** 2 - self.counted**2)
            self.counted = self.counted + u
        if c.white_model_error:
            r = r + self._model_error(temperature_c) ** 2
        if c.consider_model_error:
            self._bias_var = self._model_error(temperature_c) ** 2
        return self.advance(params, q_soc, q_vrc, r, current_a, voltage_v, temperature_c, dt_s, active)


def model_error_table(profile: CellProfile, config: FilterConfig, records: list[Record]):
    """RMS voltage error (V) of the cell model at each ambient temperature: the innovation of
    Coulomb counting from the reference SOC (the model's voltage at the true SOC, RC open loop)."""
    temps, volts = [], []
    for t in panasonic.TEMPERATURES_C:
        mine = [r for r in records if r.meta["ambient_c"] == t]
        batch = SequenceBatch.from_records(mine).forecast(profile)
        batch = replace(batch, soc0=batch.soc_true[:, 0].copy())
        innov = est.run(make_estimator("coulomb", profile, config), batch).innovation_v
        temps.append(float(np.median(batch.temperature_c[batch.mask])))
        volts.append(float(np.sqrt(np.mean(innov[batch.mask] ** 2))))
    order = np.argsort(temps)
    return np.asarray(temps)[order], np.asarray(volts)[order]


def rmse(estimator, batch: SequenceBatch) -> np.ndarray:
    """Per-record SOC RMSE of an estimator run by the one loop on the profile's SOH forecast."""
    soc = est.run(estimator, batch.forecast(estimator.profile)).soc
    lo, hi = estimator.soc_bounds
    return metrics.per_sequence(batch, np.clip(soc, lo, hi), "rmse")


def candidates(config: FilterConfig) -> list[Candidate]:
    """The shipped settings and every change studied."""
    tiny = {"p0_known_soc": 1e-8}
    low_q = np.asarray(config.noise.theta, dtype=np.float64).copy()
    low_q[0] = -28.0
    gain_only = (0.005, 0.0)
    gated = {**tiny, "resolution_gate_v": 0.002}
    return [
        Candidate("shipped", {}),
        Candidate("a: q_SOC white sensor g 0.5 %, s 10 mA", {}, sensor=(0.005, 0.01)),
        Candidate("a: q_SOC white sensor g 2 %, s 50 mA", {}, sensor=(0.02, 0.05)),
        Candidate("a: q_SOC persistent gain 0.5 %", {}, correlated_gain=0.005),
        Candidate("b: p0_known 1e-8", tiny),
        Candidate("b: p0_known 1e-10", {"p0_known_soc": 1e-10}),
        Candidate("b: p0_known 1e-8, q_SOC e^-28", {**tiny, "noise": NoiseModel(low_q)}),
        Candidate("a+b: p0_known 1e-8, white sensor g 0.5 %", tiny, sensor=gain_only),
        Candidate("a+b: p0_known 1e-8, persistent gain 0.05 %", tiny, correlated_gain=0.0005),
        Candidate("c: innovation gain 256", {"innovation_noise_gain": 256.0}),
        Candidate("c: innovation gain 1024", {"innovation_noise_gain": 1024.0}),
        Candidate("b+c: p0_known 1e-8, innovation gain 1024", {**tiny, "innovation_noise_gain": 1024.0}),
        Candidate("d: R + model error(T)^2", {}, white_model_error=True),
        Candidate("d: consider model error(T)", {}, consider_model_error=True),
        Candidate("d: consider 10 mV", {"voltage_error_v": 0.01}),
        Candidate("d: consider 30 mV", {"voltage_error_v": 0.03}),
        Candidate("b+d: p0_known 1e-8, consider model error(T)", tiny, consider_model_error=True),
        Candidate("b+d: p0_known 1e-8, consider 10 mV", {**tiny, "voltage_error_v": 0.01}),
        Candidate("e: gate 2 mV", {"resolution_gate_v": 0.002}),
        Candidate("b+e: p0_known 1e-8, gate 2 mV", {**tiny, "resolution_gate_v": 0.002}),
        Candidate("b+e: p0_known 1e-8, gate 5 mV", {**tiny, "resolution_gate_v": 0.005}),
        Candidate("a+b+e: p0_known 1e-8, white sensor g 0.5 %, gate 2 mV", gated, sensor=gain_only),
        Candidate(
            "a+b+e: p0_known 1e-8, persistent gain 0.05 %, gate 2 mV",
            gated,
            correlated_gain=0.0005,
        ),
        Candidate(
            "a+b+e: p0_known 1e-8, persistent gain 0.15 %, gate 2 mV",
            gated,
            correlated_gain=0.0015,
        ),
        Candidate(
            "a+b+e: p0_known 1e-8, persistent gain 0.5 %, gate 2 mV",
            gated,
            correlated_gain=0.005,
        ),
    ]


#: The proposed filter (``b+e``): the DO-EKFRes table runs it beside the shipped one.
PROPOSED = Candidate("b+e: p0_known 1e-8, gate 2 mV", {"p0_known_soc": 1e-8, "resolution_gate_v": 0.002})


def study(profile: CellProfile, config: FilterConfig, records: list[Record], chosen: list[Candidate]):
    """Per start: the Coulomb RMSEs and, per candidate, its RMSEs (one entry per record)."""
    train = [r for r in records if r.meta["profile"].startswith("Cycle")]
    table = model_error_table(profile, config, train)
    batches = {
        "FULL": SequenceBatch.from_records(records),
        "MID": SequenceBatch.from_records([panasonic.mid_start(r) for r in records]),
    }
    coulomb = {s: rmse(make_estimator("coulomb", profile, config), b) for s, b in batches.items()}
    out = {}
    for c in chosen:
        cfg = replace(config, **c.changes)
        out[c.name] = {s: rmse(TrustEkf(profile, cfg, c, table), b) for s, b in batches.items()}
    return table, coulomb, out, batches


class TrustPipeline(Pipeline):
    """The project's pipeline (filter, causal features, residual) on a :class:`TrustEkf`."""

    def __init__(self, profile, config, residual, candidate: Candidate, table):
        super().__init__(profile, config, residual)
        self.candidate, self.table = candidate, table

    def make_estimator(self) -> TrustEkf:
        return TrustEkf(self.profile, self.config, self.candidate, self.table)


def residual_study(profile, config, table, batches: dict, residual) -> dict:
    """DO-EKFRes RMSEs per start: shipped and proposed filter, correction as shipped or gated."""
    out = {}
    for c in (Candidate("shipped", {}), PROPOSED):
        pipe = TrustPipeline(profile, replace(config, **c.changes), residual, c, table)
        runs = {}
        for start, batch in batches.items():
            result = pipe.run(batch)
            gated = np.where(result.ekf.filter_soc_std >= RESIDUAL_MIN_STD, result.correction, 0.0)
            lo, hi = config.soc_bounds
            runs[start] = (
                metrics.per_sequence(batch, result.soc, "rmse"),
                metrics.per_sequence(batch, np.clip(result.ekf.soc + gated, lo, hi), "rmse"),
            )
        out[f"DO-EKFRes, {c.name}, correction never held"] = {s: r[0] for s, r in runs.items()}
        out[f"DO-EKFRes, {c.name}, correction where sqrt(P_SOC) >= 0.1 %"] = {
            s: r[1] for s, r in runs.items()
        }
    return out


def markdown(records: list[Record], coulomb: dict, results: dict) -> str:
    ambient = np.array([r.meta["ambient_c"] for r in records])
    temps = panasonic.TEMPERATURES_C
    head = (
        "| Candidate | "
        + " | ".join(f"FULL {t:g}" for t in temps)
        + " | FULL worst margin (pp), records worse | "
        + " | ".join(f"MID {t:g}" for t in temps)
        + " | MID worst margin (pp), records worse |"
    )
    lines = [head, "| --- " * (2 * len(temps) + 3) + "|"]

    def cells(values: dict, start: str) -> str:
        return " | ".join(f"{100 * values[start][ambient == t].mean():.3f}" for t in temps)

    rows = [("Coulomb (same start)", coulomb, None)] + [(n, v, v) for n, v in results.items()]
    for name, values, own in rows:
        margins = [
            ""
            if own is None
            else f"{100 * np.max(own[s] - coulomb[s]):+.4f}, {int(np.sum(own[s] > coulomb[s]))}"
            for s in ("FULL", "MID")
        ]
        lines.append(
            f"| {name} | {cells(values, 'FULL')} | {margins[0]} | {cells(values, 'MID')} | {margins[1]} |"
        )
    return "\n".join(lines)


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    profile = CellProfile.load(f"{PARAMS}/cell.yaml")
    config = FilterConfig.load(f"{PARAMS}/qr.yaml")
    records = panasonic.fit_records()
    table, coulomb, results, batches = study(profile, config, records, candidates(config))
    print("SOC RMSE (%) of the DO-EKF, mean per ambient temperature (degC), fit records\n")
    print(markdown(records, coulomb, results))
    errors = ", ".join(f"{t:.1f} degC {1000 * v:.1f} mV" for t, v in zip(*table, strict=True))
    print(f"\nModel voltage error (RMS innovation at the reference SOC, Cycle 1-4): {errors}.")
    from dosoc_ros.estimation.residual import load_residual  # torch only here

    residual = load_residual(f"{PARAMS}/residual.pt")
    residual.metadata = {**residual.metadata, "min_filter_soc_std": 0.0}  # the hold is this table's own
    print("\nSOC RMSE (%) of DO-EKFRes (shipped residual.pt, trained on these records), fit records\n")
    print(markdown(records, coulomb, residual_study(profile, config, table, batches, residual)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
