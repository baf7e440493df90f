"""What both benchmarks share: the compared methods, their scores and the statistics tables.

A :class:`Method` is one column of the paper's tables: how to estimate a whole batch, how
to estimate one record sample by sample (for the online timing of Table 6), how many
parameters it trains, and where its parameters came from. A method whose inputs do not
exist (a residual model that has not been trained yet) is still listed, with
``run = None`` and the reason in ``source``, so every table shows it as missing instead
of leaving it out or inventing numbers.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator, metrics
from dosoc_ros.estimation.baselines.mi_elm import MiElm, MiElmEstimator
from dosoc_ros.estimation.baselines.sage_husa import DEFAULT_FORGETTING
from dosoc_ros.estimation.estimator import Estimator
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline, ResidualCorrector
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.evaluation import stats
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.paths import share_dir

EKF = "EKF"
DO_EKF = "DO-EKF"
DO_EKFRES = "DO-EKFRes"
SAGE_HUSA = "Sage-Husa AEKF"
MI_ELM = "MI-ELM"
COULOMB = "Coulomb"
#: The methods of the paper's Tables 1 and 4, in its order.
TABLE1_METHODS = (EKF, DO_EKF, DO_EKFRES)
TABLE4_METHODS = (EKF, DO_EKF, DO_EKFRES, MI_ELM, SAGE_HUSA)

Runner = Callable[[SequenceBatch], np.ndarray]


@dataclass
class Method:
    """One compared estimator; ``run`` is None when it is missing (``source`` says why)."""

    name: str
    run: Runner | None
    source: str
    trainable_parameters: int | None = 0
    stream: Callable[[SequenceBatch], None] | None = None
    offline_seconds: float | None = None
    soc_std: Runner | None = None

    @property
    def available(self) -> bool:
        return self.run is not None


@dataclass
class Scores:
    """Per-sequence RMSE and MAE (fractions) of every available method, and their SOC traces."""

    names: tuple[str, ...]
    rmse: dict[str, np.ndarray] = field(default_factory=dict)
    mae: dict[str, np.ndarray] = field(default_factory=dict)
    soc: dict[str, np.ndarray] = field(default_factory=dict)

    def matrix(self, methods: tuple[str, ...] | list[str], kind: str = "rmse") -> np.ndarray:
        """``(n_sequences, n_methods)`` scores for methods that all exist."""
        table = self.rmse if kind == "rmse" else self.mae
        return np.column_stack([table[m] for m in methods])


@dataclass
class BenchmarkRun:
    """A finished benchmark: the JSON-ready report, and the batches and scores the figures draw."""

    report: dict
    evaluations: list[tuple[str, SequenceBatch, Scores]]


def method_entry(method: Method) -> dict:
    """Where a method came from and what it trains, for the report."""
    return {
        "available": method.available,
        "source": method.source,
        "trainable_parameters": method.trainable_parameters,
        "offline_seconds": method.offline_seconds,
    }


def log(message: str, quiet: bool) -> None:
    """A progress line on stderr (the benchmarks run for minutes)."""
    if not quiet:
        print(message, file=sys.stderr, flush=True)


def evaluate(methods: list[Method], batch: SequenceBatch) -> Scores:
    """Run every available method on ``batch`` and score it against ``batch.soc_true``."""
    scores = Scores(batch.names)
    for method in methods:
        if not method.available:
            continue
        soc = method.run(batch)
        scores.soc[method.name] = soc
        scores.rmse[method.name] = metrics.per_sequence(batch, soc, "rmse")
        scores.mae[method.name] = metrics.per_sequence(batch, soc, "mae")
    return scores


def summary(values: np.ndarray) -> dict:
    """Mean and sample standard deviation, in percent, of per-sequence fractions."""
    values = 100.0 * np.asarray(values, dtype=np.float64)
    std = float(values.std(ddof=1)) if len(values) > 1 else 0.0
    return {"mean_pct": float(values.mean()), "std_pct": std}


def friedman_table(scores: Scores, wanted: tuple[str, ...]) -> dict:
    """Friedman test and mean ranks over the wanted methods that exist (needs three)."""
    present = [m for m in wanted if m in scores.rmse]
    missing = [m for m in wanted if m not in scores.rmse]
    if len(present) < 3 or len(scores.names) < 2:
        return {"methods": present, "missing": missing, "result": None, "reason": "needs >= 3 methods"}
    result = stats.friedman(scores.matrix(present), present)
    return {"methods": present, "missing": missing, "result": result.to_dict(), "reason": ""}


def pairwise_table(scores: Scores, reference: str, others: tuple[str, ...]) -> dict:
    """Wilcoxon with Holm correction of ``reference`` against each other existing method."""
    if reference not in scores.rmse:
        return {"reference": reference, "comparisons": [], "reason": f"{reference} is missing"}
    present = [m for m in others if m in scores.rmse and m != reference]
    if not present or len(scores.names) < 2:
        return {"reference": reference, "comparisons": [], "reason": "nothing to compare with"}
    columns = [reference, *present]
    rows = stats.pairwise_against(scores.matrix(columns), columns, reference)
    return {"reference": reference, "comparisons": [r.to_dict() for r in rows], "reason": ""}


def reduction_pct(better: float | None, baseline: float | None) -> float | None:
    """``100 (1 - better / baseline)``, or None when either is missing."""
    if better is None or baseline is None or baseline == 0.0:
        return None
    return 100.0 * (1.0 - better / baseline)


def estimator_method(
    name: str,
    make: Callable[[], Estimator],
    source: str,
    trainable: int | None = 0,
    prepare: Callable[[SequenceBatch], SequenceBatch] | None = None,
    offline_seconds: float | None = None,
) -> Method:
    """A registered estimator (or any :class:`Estimator`) run by the one loop, offline and per record.

    ``prepare`` adjusts a batch first (the profile's SOH forecast, where the method uses it).
    ``soc_std`` reruns the (deterministic) estimator for the standard deviation it reports.
    """

    def outputs(batch: SequenceBatch):
        return estimator.run(make(), prepare(batch) if prepare else batch)

    def run(batch: SequenceBatch) -> np.ndarray:
        return outputs(batch).soc

    return Method(name, run, source, trainable, run, offline_seconds, lambda b: outputs(b).soc_std)


def pipeline_method(
    name: str, pipeline: Pipeline, source: str, trainable: int | None, offline_seconds: float | None = None
) -> Method:
    """EKF or DO-EKF: the shared pipeline offline, its estimator alone sample by sample."""
    method = estimator_method(name, pipeline.make_estimator, source, trainable, prepare_forecast(pipeline))
    return replace(method, run=lambda b: pipeline.run(b).soc, offline_seconds=offline_seconds)


def residual_method(
    pipeline: Pipeline, source: str, trainable: int | None, offline_seconds: float | None = None
) -> Method:
    """DO-EKFRes: the shared pipeline offline; sample by sample, the online pipeline (estimator,
    feature window and correction), as the nodes run it. Its band is its estimator's standard
    deviation, the one the nodes publish with the corrected SOC."""

    def stream(one: SequenceBatch) -> None:
        one = one.forecast(pipeline.profile)
        online = pipeline.online(1)
        online.start_record(np.ones(1, dtype=bool), estimator.batch_initial_soc(online.estimator, one))
        dt = one.dt_s
        for k in range(one.n_steps):
            online.step(one.current_a[:, k], one.voltage_v[:, k], one.temperature_c[:, k], dt[:, k], one.soh)

    def soc_std(batch: SequenceBatch) -> np.ndarray:
        return estimator.run(pipeline.make_estimator(), batch.forecast(pipeline.profile)).soc_std

    return Method(
        DO_EKFRES, lambda b: pipeline.run(b).soc, source, trainable, stream, offline_seconds, soc_std
    )


def prepare_forecast(pipeline: Pipeline) -> Callable[[SequenceBatch], SequenceBatch]:
    """The batch with the SOH the pipeline's profile forecasts, as :meth:`Pipeline.run` uses it."""
    return lambda batch: batch.forecast(pipeline.profile)


def missing_method(name: str, reason: str) -> Method:
    """A column without parameters: listed in every table as missing, with the reason."""
    return Method(name, None, reason, None)


def sage_husa_method(profile: CellProfile, config: FilterConfig) -> Method:
    """The Sage-Husa AEKF started from theta0, with ``config``'s bounds and initial covariance."""
    return estimator_method(
        SAGE_HUSA,
        lambda: make_estimator("sage_husa", profile, config),
        f"theta0 start, forgetting factor {DEFAULT_FORGETTING}",
    )


def mi_elm_method(
    train: SequenceBatch, val: SequenceBatch, seed: int = 0, soc_bounds: tuple[float, float] = (0.0, 1.0)
) -> Method:
    """MI-ELM fitted on ``train``, hyperparameters chosen on ``val``."""
    model, seconds = timed(lambda: MiElm.fit(train, val, seed=seed, soc_bounds=soc_bounds))
    source = (
        f"fitted on {train.n_sequences} records, seed {seed}, input scale {model.input_scale:g}, "
        f"ridge {model.ridge:.0e}"
    )
    return estimator_method(
        MI_ELM, lambda: MiElmEstimator(model), source, model.n_parameters, offline_seconds=seconds
    )


def coulomb_method(
    name: str, profile: CellProfile, config: FilterConfig, source: str, forecast: bool = False
) -> Method:
    """Coulomb counting with ``Q_eff`` from ``profile`` at the causal SOH (or, with ``forecast``,
    at the SOH the profile forecasts, as the filters use it), from the EKF's start."""
    prepare = (lambda batch: batch.forecast(profile)) if forecast else None
    return estimator_method(name, lambda: make_estimator("coulomb", profile, config), source, 0, prepare)


def residual_parameters(residual: ResidualCorrector) -> int | None:
    """Trainable parameters of a residual model, if it says (``n_parameters``) or is a torch module."""
    count = getattr(residual, "n_parameters", None)
    if count is not None:
        return int(count() if callable(count) else count)
    module = getattr(residual, "module", None)
    if module is not None and hasattr(module, "parameters"):
        return int(sum(p.numel() for p in module.parameters()))
    return None


def load_residual_method(
    path: Path, config: FilterConfig, pipeline_of: Callable[[ResidualCorrector], Pipeline]
) -> Method:
    """DO-EKFRes from a residual model file, or missing (with the reason) when there is none.

    A model records the Q/R it learnt the residual of; one trained on another DO-EKF is run
    but flagged in its source, since its corrections belong to a different filter.
    """
    if not path.is_file():
        return missing_method(DO_EKFRES, f"no residual model at {repo_relative(path)}; not trained yet")
    from dosoc_ros.estimation.residual import load_residual  # torch only when a model exists

    residual = load_residual(str(path))
    theta = np.asarray(config.noise.theta, dtype=np.float64)
    n_net = residual_parameters(residual)
    trainable = None if n_net is None else theta.size + n_net
    source = repo_relative(path)
    trained_on = getattr(residual, "metadata", {}).get("training", {}).get("qr_theta")
    if trained_on is not None and (len(trained_on) != theta.size or not np.allclose(trained_on, theta)):
        source += f" (WARNING: trained on the DO-EKF with theta {np.round(trained_on, 3).tolist()})"
    seconds = getattr(residual, "training_seconds", None)
    return residual_method(pipeline_of(residual), source, trainable, seconds)


def repo_relative(path: Path) -> str:
    """A path for reports, relative to the share folder (or the working directory) when inside it."""
    for base in (share_dir(), Path.cwd()):
        try:
            return str(path.resolve().relative_to(base.resolve()))
        except ValueError:
            continue
    return str(path)
