"""``dosoc benchmark nasa``: leave-one-battery-out over the four NASA cells (the paper's Table 3).

Per fold, everything an estimator learns comes from the three training cells: the cell
profile, Q/R and residual model are read from ``params/nasa/folds/<TESTCELL>/`` (made by
``scripts/train_params.sh``). A missing profile or Q/R file is fitted here on the fold's
training cells with the project's tools (:func:`identify_profile`, :func:`optimise_qr`) and
marked so; a missing residual model is reported missing. The held-out cell's cycles are
only evaluated. Every method starts a cycle from the record's known initial SOC (1: each
NASA discharge follows a completed charge). Coulomb counting uses ``Q_eff`` = the previous
cycle's measured capacity (the causal SOH) or the nominal 2.0 Ah. Per-cycle RMSE is
averaged per battery, then macro-averaged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import paper_results as paper
from dosoc_ros.evaluation import uncertainty as unc
from dosoc_ros.evaluation.targets import COULOMB_PREVIOUS, nasa_targets
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.files import load_yaml_mapping
from dosoc_ros.provenance import provenance
from dosoc_ros.training.identify import DEFAULT_TAUS_S, identify_profile
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr

#: SOC bounds of the NASA filters: the reference runs from 1 down to 0, so nothing is clipped.
NASA_SOC_BOUNDS = (0.0, 1.0)
COULOMB_NOMINAL = f"{bm.COULOMB} (nominal capacity)"
COULOMB_FORECAST = f"{bm.COULOMB} (forecast capacity)"
METHOD_ORDER = (
    bm.EKF,
    bm.DO_EKF,
    bm.DO_EKFRES,
    COULOMB_PREVIOUS,
    COULOMB_FORECAST,
    COULOMB_NOMINAL,
    bm.SAGE_HUSA,
    bm.MI_ELM,
)


@dataclass(frozen=True)
class NasaSettings:
    """Sizes of a run; :meth:`quick_run` keeps every ``cycle_stride``-th cycle and trains briefly."""

    cells: tuple[str, ...] = nasa.CELLS
    cycle_stride: int = 1
    qr_epochs: int = AdamSettings.max_epochs
    #: Start of a Q/R fit made here: the grid, as ``scripts/train_params.sh`` (``--init grid``).
    qr_init: str = "grid"
    identify_taus: int = len(DEFAULT_TAUS_S)
    quick: bool = False

    @classmethod
    def full(cls) -> NasaSettings:
        return cls()

    @classmethod
    def quick_run(cls) -> NasaSettings:
        return cls(cycle_stride=24, qr_epochs=2, qr_init="theta0", identify_taus=3, quick=True)


def _thin(records: list[Record], stride: int) -> list[Record]:
    return records[::stride] if stride > 1 else records


def _fold_profile(
    folder: Path, fold: nasa.LoboFold, settings: NasaSettings, quiet: bool
) -> tuple[CellProfile, str, float | None]:
    path = folder / "cell.yaml"
    if path.is_file():
        return CellProfile.load(path), bm.repo_relative(path), None
    bm.log(f"benchmark: {path} missing, identifying a profile on {', '.join(fold.train_cells)}", quiet)
    taus = np.geomspace(DEFAULT_TAUS_S[0], DEFAULT_TAUS_S[-1], settings.identify_taus)
    result, seconds = timed(
        lambda: identify_profile(
            _thin(fold.fit, settings.cycle_stride),
            nasa.NOMINAL_CAPACITY_AH,
            taus_s=taus,
            name=f"lobo-{fold.test_cell}",
            activation_k=0.0,  # as the shipped recipe: temperature follows SOC on these cells
        )
    )
    return result.profile, "identified by the benchmark (not shipped)", seconds


def _fold_qr(
    folder: Path, profile: CellProfile, fold: nasa.LoboFold, settings: NasaSettings, quiet: bool
) -> tuple[FilterConfig, str, float | None]:
    path = folder / "qr.yaml"
    if path.is_file():
        return (
            FilterConfig.load(path),
            bm.repo_relative(path),
            load_yaml_mapping(path, "Q/R file").get("seconds"),
        )
    bm.log(
        f"benchmark: {path} missing, optimising Q/R ({settings.qr_epochs} epochs from {settings.qr_init})",
        quiet,
    )
    result, seconds = timed(
        lambda: optimise_qr(
            profile,
            _thin(fold.fit, settings.cycle_stride),
            _thin(fold.val, settings.cycle_stride),
            config=FilterConfig(soc_bounds=NASA_SOC_BOUNDS),
            settings=AdamSettings(max_epochs=settings.qr_epochs),
            init=settings.qr_init,
        )
    )
    config = FilterConfig(NoiseModel(result.theta), NASA_SOC_BOUNDS)
    return config, "optimised by the benchmark (not shipped)", seconds


def fold_methods(params: Path, fold: nasa.LoboFold, settings: NasaSettings, quiet: bool):
    """The compared methods of one fold, all fitted on the fold's training cells only."""
    folder = params / "nasa" / "folds" / fold.test_cell
    profile, profile_source, identify_seconds = _fold_profile(folder, fold, settings, quiet)
    config, qr_source, qr_seconds = _fold_qr(folder, profile, fold, settings, quiet)
    theta0 = FilterConfig(NoiseModel.paper_default(), config.soc_bounds, config.p0)
    n_theta = int(config.noise.theta.shape[-1])
    fit = SequenceBatch.from_records(_thin(fold.fit, settings.cycle_stride))
    val = SequenceBatch.from_records(_thin(fold.val, settings.cycle_stride))
    causal = profile.replace(capacity_ah=nasa.NOMINAL_CAPACITY_AH, k_q_age=1.0, k_q_low_t=0.0)
    counting = FilterConfig(soc_bounds=(0.0, 1.0))
    methods = [
        bm.pipeline_method(bm.EKF, Pipeline(profile, theta0), "theta0 (paper)", 0),
        bm.pipeline_method(bm.DO_EKF, Pipeline(profile, config), qr_source, n_theta, qr_seconds),
        bm.load_residual_method(folder / "residual.pt", config, lambda res: Pipeline(profile, config, res)),
        bm.coulomb_method(COULOMB_PREVIOUS, causal, counting, "Q_eff = previous cycle's capacity, SOC0 = 1"),
        bm.coulomb_method(
            COULOMB_FORECAST,
            causal,
            counting,
            "Q_eff = previous cycle's capacity moved by the profile's SOH forecast, SOC0 = 1",
            forecast=True,
        ),
        bm.coulomb_method(COULOMB_NOMINAL, causal.replace(k_q_age=0.0), counting, "Q_eff = 2.0 Ah, SOC0 = 1"),
        bm.sage_husa_method(profile, theta0),
        bm.mi_elm_method(fit, val, soc_bounds=NASA_SOC_BOUNDS),
    ]
    sources = {
        "cell_profile": profile_source,
        "identify_seconds": identify_seconds,
        "qr": qr_source,
        "theta": [float(x) for x in config.noise.theta],
    }
    return methods, sources


def run_nasa(params: Path, settings: NasaSettings, quiet: bool = False) -> bm.BenchmarkRun:
    """All LOBO folds; returns Table 3 (per battery and macro) with the paper's numbers beside."""
    evaluations = []
    folds = {}
    method_info: dict[str, dict] = {}
    spreads = {}
    for cell in settings.cells:
        fold = nasa.lobo_fold(cell)
        methods, sources = fold_methods(params, fold, settings, quiet)
        test = SequenceBatch.from_records(_thin(fold.test, settings.cycle_stride))
        bm.log(f"benchmark: fold {cell}: evaluating on {test.n_sequences} cycles", quiet)
        scores = bm.evaluate(methods, test)
        spreads[cell] = unc.sequence_scores(methods, test, scores)
        evaluations.append((cell, test, scores))
        folds[cell] = {
            **sources,
            "train_cells": list(fold.train_cells),
            "n_fit": len(_thin(fold.fit, settings.cycle_stride)),
            "n_val": len(_thin(fold.val, settings.cycle_stride)),
            "n_test": test.n_sequences,
            "test_cycles": list(test.names),
            "methods": {m.name: bm.method_entry(m) for m in methods},
        }
        for m in methods:
            method_info.setdefault(m.name, {"available": True})["available"] &= m.available
    report = {
        "benchmark": "nasa",
        "quick": settings.quick,
        "provenance": provenance(),
        "data": {"cells": list(settings.cells), "cycle_stride": settings.cycle_stride},
        "folds": folds,
        "methods": method_info,
        "table3": table3(evaluations),
        "cycle_statistics": cycle_statistics(evaluations),
        "uncertainty": unc.grouped_table(spreads),
        "settings": {**settings.__dict__, "cells": list(settings.cells)},
        "paper": {"table3": paper.NASA, "measured_baselines_macro_pct": paper.NASA_MEASURED_BASELINES},
    }
    report["targets"] = nasa_targets(report)
    return bm.BenchmarkRun(report, evaluations)


def table3(evaluations: list[tuple[str, SequenceBatch, bm.Scores]]) -> dict:
    """Per battery: mean +- std over cycles of RMSE and mean MAE; then the macro average."""
    cells: dict[str, dict] = {}
    per_cycle: dict[str, dict[str, list]] = {}
    for cell, _, scores in evaluations:
        rows = {}
        for name in METHOD_ORDER:
            if name not in scores.rmse:
                continue
            rmse, mae = 100.0 * scores.rmse[name], 100.0 * scores.mae[name]
            rows[name] = {
                "rmse_mean_pct": float(rmse.mean()),
                "rmse_std_pct": float(rmse.std(ddof=1)) if len(rmse) > 1 else 0.0,
                "mae_mean_pct": float(mae.mean()),
                "per_cycle_rmse_pct": [round(float(v), 6) for v in rmse],
            }
            per_cycle.setdefault(name, {"rmse": [], "mae": [], "groups": []})
            per_cycle[name]["rmse"] += list(rmse)
            per_cycle[name]["mae"] += list(mae)
            per_cycle[name]["groups"] += [cell] * len(rmse)
        cells[cell] = rows
    macro = {}
    n_cells = len(evaluations)
    for name, data in per_cycle.items():
        if len(set(data["groups"])) < n_cells:
            continue
        rmse_macro, _ = metrics.macro_average(np.array(data["rmse"]), data["groups"])
        mae_macro, _ = metrics.macro_average(np.array(data["mae"]), data["groups"])
        stds = [cells[c][name]["rmse_std_pct"] for c in cells]
        macro[name] = {
            "rmse_mean_pct": rmse_macro,
            "rmse_std_pct": float(np.mean(stds)),
            "mae_mean_pct": mae_macro,
        }
    return {"cells": cells, "macro": macro}


def cycle_statistics(evaluations: list[tuple[str, SequenceBatch, bm.Scores]]) -> dict:
    """Friedman ranks and Wilcoxon/Holm over all held-out cycles pooled (descriptive: cycles of
    one battery are not independent, and four batteries are too few for inference)."""
    names = [n for n in METHOD_ORDER if all(n in s.rmse for _, _, s in evaluations)]
    pooled = bm.Scores(tuple(c for _, b, _ in evaluations for c in b.names))
    for name in names:
        pooled.rmse[name] = np.concatenate([s.rmse[name] for _, _, s in evaluations])
        pooled.mae[name] = np.concatenate([s.mae[name] for _, _, s in evaluations])
    reference = bm.DO_EKFRES if bm.DO_EKFRES in names else bm.DO_EKF
    return {
        "n_cycles": len(pooled.names),
        "friedman": bm.friedman_table(pooled, tuple(names)),
        "pairwise": bm.pairwise_table(pooled, reference, tuple(names)),
    }
