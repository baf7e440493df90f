"""``dosoc benchmark synthetic``: the paper's Tables 1, 4, 5 and 6 on the 30 final-validation scenarios.

Everything the estimators learn comes from the 96 training and 24 internal-validation
scenarios; the 30 final-validation scenarios are only evaluated. The DO-EKF uses the
shipped ``params/synthetic/qr.yaml`` (fitted here with :func:`optimise_qr` when absent),
DO-EKFRes adds ``params/synthetic/residual.pt`` (reported missing when absent). The EKF
and the Sage-Husa AEKF start from theta0; all filters start from the OCV lookup of the
first sample, and Coulomb counting starts from the same lookup.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import synthetic
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.filter_config import PAPER_SOC_BOUNDS, FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import paper_results as paper
from dosoc_ros.evaluation import uncertainty as unc
from dosoc_ros.evaluation.benchmark_timing import timing_table
from dosoc_ros.evaluation.targets import synthetic_targets
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.files import load_yaml_mapping
from dosoc_ros.provenance import provenance
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr


@dataclass(frozen=True)
class SyntheticSettings:
    """Sizes of a run; :meth:`quick` is the seconds-long version the tests use."""

    n_scenarios: int = synthetic.N_SCENARIOS
    qr_epochs: int = AdamSettings.max_epochs
    timing_repeats: int = 5
    stream_records: int = 3
    stream_samples: int | None = None
    quick: bool = False

    @classmethod
    def full(cls) -> SyntheticSettings:
        return cls()

    @classmethod
    def quick_run(cls) -> SyntheticSettings:
        return cls(
            n_scenarios=30, qr_epochs=3, timing_repeats=1, stream_records=1, stream_samples=150, quick=True
        )


def _profile(params: Path) -> tuple[CellProfile, str]:
    path = params / "synthetic" / "cell.yaml"
    if path.is_file():
        return CellProfile.load(path), bm.repo_relative(path)
    return synthetic.estimator_profile(), "built-in estimator profile (no cell.yaml)"


def _do_ekf_config(
    params: Path,
    profile: CellProfile,
    split: synthetic.SyntheticSplit,
    settings: SyntheticSettings,
    quiet: bool,
) -> tuple[FilterConfig, str, float | None]:
    """The shipped Q/R file, or a fit on train / internal validation when it is missing."""
    path = params / "synthetic" / "qr.yaml"
    if path.is_file():
        seconds = load_yaml_mapping(path, "Q/R file").get("seconds")
        return FilterConfig.load(path), bm.repo_relative(path), seconds
    bm.log(f"benchmark: {path} missing, fitting Q/R ({settings.qr_epochs} epochs)", quiet)
    result, seconds = timed(
        lambda: optimise_qr(
            profile,
            split.train,
            split.internal_val,
            config=FilterConfig(soc_bounds=PAPER_SOC_BOUNDS),
            settings=AdamSettings(max_epochs=settings.qr_epochs),
        )
    )
    return (
        FilterConfig(NoiseModel(result.theta), PAPER_SOC_BOUNDS),
        f"fitted by the benchmark ({settings.qr_epochs} epochs)",
        seconds,
    )


def build_methods(params: Path, split: synthetic.SyntheticSplit, settings: SyntheticSettings, quiet: bool):
    """The six compared methods, with their parameters loaded or fitted from the development split."""
    profile, profile_source = _profile(params)
    theta0 = FilterConfig(soc_bounds=PAPER_SOC_BOUNDS)
    config, qr_source, qr_seconds = _do_ekf_config(params, profile, split, settings, quiet)
    n_theta = int(config.noise.theta.shape[-1])
    bm.log("benchmark: fitting MI-ELM", quiet)
    methods = [
        bm.pipeline_method(bm.EKF, Pipeline(profile, theta0), "theta0 (paper)", 0),
        bm.pipeline_method(bm.DO_EKF, Pipeline(profile, config), qr_source, n_theta, qr_seconds),
        bm.load_residual_method(
            params / "synthetic" / "residual.pt", config, lambda res: Pipeline(profile, config, res)
        ),
        bm.sage_husa_method(profile, theta0),
        bm.mi_elm_method(
            SequenceBatch.from_records(split.train), SequenceBatch.from_records(split.internal_val)
        ),
        bm.coulomb_method(
            bm.COULOMB, profile, config, "estimator profile, Q_eff at the causal SOH, OCV start"
        ),
    ]
    return methods, profile_source


def run_synthetic(params: Path, settings: SyntheticSettings, quiet: bool = False) -> bm.BenchmarkRun:
    """Fit what is missing on the development split, evaluate on the final-validation split."""
    split = synthetic.make_split(n_scenarios=settings.n_scenarios)
    methods, profile_source = build_methods(params, split, settings, quiet)
    batch = SequenceBatch.from_records(split.final_val)
    bm.log(f"benchmark: evaluating {len(methods)} methods on {batch.n_sequences} scenarios", quiet)
    scores = bm.evaluate(methods, batch)
    bm.log("benchmark: timing", quiet)
    timing = timing_table(
        methods, batch, settings.timing_repeats, settings.stream_records, settings.stream_samples
    )
    report = {
        "benchmark": "synthetic",
        "quick": settings.quick,
        "provenance": provenance(),
        "data": {
            "seed": synthetic.DEFAULT_SEED,
            "n_scenarios": settings.n_scenarios,
            "n_train": len(split.train),
            "n_internal_val": len(split.internal_val),
            "n_final_val": len(split.final_val),
            "evaluated": list(batch.names),
            "cell_profile": profile_source,
        },
        "methods": method_entries(methods, scores),
        "table1": comparison_tables(scores, bm.TABLE1_METHODS),
        "table4": comparison_tables(scores, bm.TABLE4_METHODS),
        "table5": bm.pairwise_table(scores, bm.DO_EKFRES, tuple(m.name for m in methods)),
        "table5_do_ekf": bm.pairwise_table(
            scores, bm.DO_EKF, tuple(m.name for m in methods if m.name != bm.DO_EKFRES)
        ),
        "table6": timing,
        "uncertainty": unc.uncertainty_table(methods, batch, scores),
        "settings": settings.__dict__,
        "paper": {
            "methods": paper.SYNTHETIC,
            "friedman_table4": paper.FRIEDMAN_TABLE4,
            "pairwise": paper.PAIRWISE,
            "offline_seconds": paper.OFFLINE_SECONDS,
        },
    }
    report["targets"] = synthetic_targets(report)
    return bm.BenchmarkRun(report, [("synthetic", batch, scores)])


def method_entries(methods: list[bm.Method], scores: bm.Scores) -> dict[str, dict]:
    """Per method: where it came from, its parameters and its per-sequence errors."""
    entries = {}
    for m in methods:
        entry = bm.method_entry(m)
        if m.available:
            entry["rmse"] = bm.summary(scores.rmse[m.name])
            entry["mae"] = bm.summary(scores.mae[m.name])
            entry["per_sequence_rmse_pct"] = [round(100.0 * float(v), 6) for v in scores.rmse[m.name]]
            entry["per_sequence_mae_pct"] = [round(100.0 * float(v), 6) for v in scores.mae[m.name]]
        entries[m.name] = entry
    return entries


def comparison_tables(scores: bm.Scores, wanted: tuple[str, ...]) -> dict:
    """Friedman test over ``wanted`` and the reductions of DO-EKFRes and DO-EKF against the rest."""
    means = {m: float(scores.rmse[m].mean()) if m in scores.rmse else None for m in wanted}
    return {
        "friedman": bm.friedman_table(scores, wanted),
        "reductions_pct": {
            ref: {m: bm.reduction_pct(means[ref], means[m]) for m in wanted if m != ref}
            for ref in (bm.DO_EKFRES, bm.DO_EKF)
            if ref in wanted
        },
    }
