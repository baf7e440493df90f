"""``dosoc benchmark panasonic``: the Panasonic 18650PF test drives at five temperatures, two starts.

Everything an estimator learns comes from the fit set (Cycle 1-4 and NN at every
temperature, :func:`dosoc_ros.data.panasonic.fit_files`): the cell profile, Q/R and residual
model are read from ``params/panasonic_18650pf/`` (``cell.yaml``, ``qr.yaml``, ``residual.pt``).
A missing profile or Q/R file is fitted here on the fit set with the project's tools
as the shipped files were made (:func:`identify_profile` on Cycle 1-4, scored on nothing else;
:func:`optimise_qr` on Cycle 1-4 from both starts, selected on NN from both starts) and marked
so; a missing residual model is reported missing.

The test files (US06 and HWFET at each temperature) are only evaluated, each twice:

- FULL: from the file's first row with ``soc0 = 1`` known (every test follows a CC-CV charge);
- MID: from 20 % of its rows with no SOC hint, so a filter must find its SOC from the voltage.

Coulomb counting runs twice, from the reference SOC at the record's first sample (an oracle
no estimator has) and from the EKF's own start (``soc0 = 1`` for FULL, the OCV of the first
sample for MID), with ``Q_eff`` from the same cell profile as the filters. The reference SOC
counts against the nominal 2.9 Ah (the convention of the published results on this set).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import panasonic
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import NoiseModel
from dosoc_ros.estimation.pipeline import Pipeline
from dosoc_ros.estimation.registry import make_estimator
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import paper_results as paper
from dosoc_ros.evaluation import uncertainty as unc
from dosoc_ros.evaluation.targets import COULOMB_EKF_START, COULOMB_ORACLE, panasonic_targets
from dosoc_ros.evaluation.timing import timed
from dosoc_ros.files import load_yaml_mapping
from dosoc_ros.provenance import provenance
from dosoc_ros.training.identify import DEFAULT_TAUS_S, identify_profile
from dosoc_ros.training.optimise_qr import AdamSettings, optimise_qr

PARAMS_FOLDER = "panasonic_18650pf"
#: SOC bounds of the filters: the records start full (1.0), so nothing may clip it.
PANASONIC_SOC_BOUNDS = (0.0, 1.0)
METHOD_ORDER = (bm.DO_EKF, bm.EKF, bm.DO_EKFRES, bm.SAGE_HUSA, COULOMB_ORACLE, COULOMB_EKF_START)
#: How the report names the two starts.
START_LABELS = {panasonic.START_FULL: "FULL", panasonic.START_MID: "MID"}
#: Key of the all-temperature rows of the tables.
ALL = "all"
#: Per-record scores, in report units, in the order the tables show them.
RECORD_METRICS = (
    "rmse_pct",
    "mae_pct",
    "max_error_pct",
    "time_to_2pct_s",
    "coverage_2sigma_pct",
    "nees",
)
#: The profile of the fit set that selects the Q/R (validation); the other fit profiles train it.
VALIDATION_PROFILE = "NN"


@dataclass(frozen=True)
class PanasonicSettings:
    """Sizes of a run; :meth:`quick_run` takes two temperatures, one short US06 record each."""

    temperatures_c: tuple[float, ...] = panasonic.TEMPERATURES_C
    test_profiles: tuple[str, ...] = panasonic.TEST_PROFILES
    #: Each test record cut to its first this many samples (None: whole records).
    max_samples: int | None = None
    fit_profiles: tuple[str, ...] = panasonic.FIT_PROFILES
    #: A fit made here keeps every this-many-th row of the fit records (1: all of them).
    fit_row_stride: int = 1
    qr_epochs: int = AdamSettings.max_epochs
    #: Start of a Q/R fit made here: the grid, as the shipped file was made (``--init grid``).
    qr_init: str = "grid"
    identify_taus: int = len(DEFAULT_TAUS_S)
    quick: bool = False

    @classmethod
    def full(cls) -> PanasonicSettings:
        return cls()

    @classmethod
    def quick_run(cls) -> PanasonicSettings:
        return cls(
            temperatures_c=(25.0, -20.0),
            test_profiles=("US06",),
            max_samples=300,
            fit_profiles=("Cycle_1", VALIDATION_PROFILE),
            fit_row_stride=20,
            qr_epochs=2,
            qr_init="theta0",
            identify_taus=3,
            quick=True,
        )


def temperature_key(temperature_c: float) -> str:
    """``25``, ``-20``: how the report keys a temperature."""
    return f"{temperature_c:g}"


def _cut(record: Record, max_samples: int | None) -> Record:
    """The first ``max_samples`` samples of a record (all of them for None)."""
    if max_samples is None or len(record) <= max_samples:
        return record
    arrays = ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    return replace(record, **{k: getattr(record, k)[:max_samples].copy() for k in arrays})


def _thin_rows(record: Record, stride: int) -> Record:
    """Every ``stride``-th row of a record (a quick fit only; the filters then integrate longer steps)."""
    if stride <= 1:
        return record
    arrays = ("time_s", "current_a", "voltage_v", "temperature_c", "soc_true")
    return replace(record, **{k: getattr(record, k)[::stride].copy() for k in arrays})


def evaluation_records(settings: PanasonicSettings) -> list[Record]:
    """The test files at the settings' temperatures, FULL then MID, each cut to ``max_samples``."""
    files = [
        f
        for f in panasonic.evaluation_files()
        if f.ambient_c in settings.temperatures_c and any(f.is_profile(p) for p in settings.test_profiles)
    ]
    return [
        _cut(panasonic.load_file(f, start), settings.max_samples) for start in panasonic.STARTS for f in files
    ]


def fit_records(settings: PanasonicSettings) -> list[Record]:
    """The fit files at the settings' temperatures and profiles, from a full start."""
    files = [
        f
        for f in panasonic.fit_files()
        if f.ambient_c in settings.temperatures_c and any(f.is_profile(p) for p in settings.fit_profiles)
    ]
    return [_thin_rows(panasonic.load_file(f), settings.fit_row_stride) for f in files]


def split_fit(records: list[Record]) -> tuple[list[Record], list[Record]]:
    """The fit set's training (Cycle 1-4) and validation (NN) records, from a full start."""
    val = [r for r in records if r.meta["profile"] == VALIDATION_PROFILE]
    return [r for r in records if r.meta["profile"] != VALIDATION_PROFILE], val


def qr_split(records: list[Record]) -> tuple[list[Record], list[Record]]:
    """Training and validation records of the Q/R fit, each from a full and a mid start, as the
    test set is run: a Q/R fitted on full starts alone learns to trust the count and to ignore
    the voltage that a mid start needs."""
    train, val = split_fit(records)
    return train + [panasonic.mid_start(r) for r in train], val + [panasonic.mid_start(r) for r in val]


def _profile(
    folder: Path, records: Callable[[], list[Record]], settings: PanasonicSettings, quiet: bool
) -> tuple[CellProfile, str, float | None]:
    path = folder / "cell.yaml"
    if path.is_file():
        return CellProfile.load(path), bm.repo_relative(path), None
    fit, _ = split_fit(records())
    bm.log(f"benchmark: {path} missing, identifying a profile on {len(fit)} fit-set records", quiet)
    taus = np.geomspace(DEFAULT_TAUS_S[0], DEFAULT_TAUS_S[-1], settings.identify_taus)
    result, seconds = timed(
        lambda: identify_profile(fit, panasonic.NOMINAL_CAPACITY_AH, taus_s=taus, name="panasonic-18650pf")
    )
    return result.profile, f"identified by the benchmark on {len(fit)} fit-set records (not shipped)", seconds


def _qr(
    folder: Path,
    profile: CellProfile,
    records: Callable[[], list[Record]],
    settings: PanasonicSettings,
    quiet: bool,
) -> tuple[FilterConfig, str, float | None]:
    path = folder / "qr.yaml"
    if path.is_file():
        return (
            FilterConfig.load(path),
            bm.repo_relative(path),
            load_yaml_mapping(path, "Q/R file").get("seconds"),
        )
    train, val = qr_split(records())
    bm.log(
        f"benchmark: {path} missing, optimising Q/R on {len(train)} records, selected on {len(val)} "
        f"({settings.qr_epochs} epochs from {settings.qr_init})",
        quiet,
    )
    result, seconds = timed(
        lambda: optimise_qr(
            profile,
            train,
            val,
            config=FilterConfig(soc_bounds=PANASONIC_SOC_BOUNDS),
            settings=AdamSettings(max_epochs=settings.qr_epochs),
            init=settings.qr_init,
        )
    )
    config = FilterConfig(NoiseModel(result.theta), PANASONIC_SOC_BOUNDS)
    return (
        config,
        f"optimised by the benchmark on {len(train)}/{len(val)} fit-set records (not shipped)",
        seconds,
    )


def oracle_start(batch: SequenceBatch) -> SequenceBatch:
    """The batch with each record's reference SOC at its first sample given as a known start."""
    return replace(batch, soc0=batch.soc_true[:, 0].copy())


def build_methods(params: Path, settings: PanasonicSettings, quiet: bool) -> tuple[list[bm.Method], dict]:
    """The compared methods, with parameters from ``params`` or fitted here on the fit set."""
    folder = params / PARAMS_FOLDER
    cache: list[list[Record]] = []

    def records() -> list[Record]:  # read once, and only when something must be fitted
        if not cache:
            cache.append(fit_records(settings))
        return cache[0]

    profile, profile_source, identify_seconds = _profile(folder, records, settings, quiet)
    config, qr_source, qr_seconds = _qr(folder, profile, records, settings, quiet)
    theta0 = FilterConfig(NoiseModel.paper_default(), config.soc_bounds, config.p0, config.p0_known_soc)
    n_theta = int(config.noise.theta.shape[-1])
    methods = [
        bm.pipeline_method(bm.DO_EKF, Pipeline(profile, config), qr_source, n_theta, qr_seconds),
        bm.pipeline_method(bm.EKF, Pipeline(profile, theta0), "theta0 (paper)", 0),
        bm.load_residual_method(folder / "residual.pt", config, lambda res: Pipeline(profile, config, res)),
        bm.sage_husa_method(profile, theta0),
        bm.estimator_method(
            COULOMB_ORACLE,
            lambda: make_estimator("coulomb", profile, config),
            "Q_eff from the cell profile at the measured temperature; SOC0 = the reference SOC at the "
            "record's first sample (an oracle)",
            prepare=oracle_start,
        ),
        bm.coulomb_method(
            COULOMB_EKF_START,
            profile,
            config,
            "Q_eff from the cell profile at the measured temperature; SOC0 = the EKF's start "
            "(1 for FULL, the OCV of the first sample for MID)",
        ),
    ]
    sources = {
        "cell_profile": profile_source,
        "identify_seconds": identify_seconds,
        "qr": qr_source,
        "qr_seconds": qr_seconds,
        "theta": [float(x) for x in config.noise.theta],
        "soc_bounds": list(config.soc_bounds),
        "fitted_here": identify_seconds is not None or "by the benchmark" in qr_source,
    }
    return methods, sources


def record_rows(
    records: list[Record], batch: SequenceBatch, scores: bm.Scores, spreads: dict
) -> dict[str, dict]:
    """Per test record: what it is and every method's scores in report units."""
    rows = {}
    for i, record in enumerate(records):
        n = int(batch.length[i])
        methods = {}
        for name in scores.rmse:
            s = spreads[name]
            methods[name] = {
                "rmse_pct": 100.0 * float(scores.rmse[name][i]),
                "mae_pct": 100.0 * float(scores.mae[name][i]),
                "max_error_pct": 100.0 * float(s["max_error"][i]),
                "time_to_2pct_s": unc.finite_or_none(s["time_to_2pct_s"][i]),
                "coverage_2sigma_pct": unc.finite_or_none(100.0 * s["coverage"][i]),
                "nees": unc.finite_or_none(s["nees"][i]),
            }
        rows[record.name] = {
            "file": record.meta["file"],
            "ambient_c": record.meta["ambient_c"],
            "profile": record.meta["profile"],
            "start": record.meta["start"],
            "first_row": record.meta["first_row"],
            "n_samples": n,
            "duration_s": float(batch.time_s[i, n - 1] - batch.time_s[i, 0]),
            "soc_true_first": float(batch.soc_true[i, 0]),
            "methods": methods,
        }
    return rows


def mean_row(rows: list[dict]) -> dict:
    """Means over records of one method's scores; a score undefined on any record is None.

    The time to 2 % is averaged over all records and None when one never settles
    (``never_settled`` counts them); coverage and NEES are None for a method without a covariance.
    """
    out: dict = {"n_records": len(rows)}
    for key in RECORD_METRICS:
        values = [r[key] for r in rows]
        out[key] = None if any(v is None for v in values) else float(np.mean(values))
    out["max_error_worst_pct"] = float(max(r["max_error_pct"] for r in rows))
    out["never_settled"] = sum(r["time_to_2pct_s"] is None for r in rows)
    return out


def tables(records: dict[str, dict], temperatures_c: tuple[float, ...]) -> dict:
    """Per start, per temperature (and over all temperatures), per method: the means over files."""
    out = {}
    for start in panasonic.STARTS:
        mine = [r for r in records.values() if r["start"] == start]
        groups = {temperature_key(t): [r for r in mine if r["ambient_c"] == t] for t in temperatures_c}
        groups[ALL] = mine
        out[start] = {
            key: {name: mean_row([r["methods"][name] for r in group]) for name in _names(group)}
            for key, group in groups.items()
            if group
        }
    return out


def _names(group: list[dict]) -> list[str]:
    """The methods every record of a group has, in the report's order."""
    return [n for n in METHOD_ORDER if all(n in r["methods"] for r in group)]


def run_panasonic(params: Path, settings: PanasonicSettings, quiet: bool = False) -> bm.BenchmarkRun:
    """Fit what is missing on the fit set, evaluate every method on the test set from both starts."""
    methods, sources = build_methods(params, settings, quiet)
    records = evaluation_records(settings)
    batch = SequenceBatch.from_records(records)
    bm.log(f"benchmark: evaluating {len(methods)} methods on {batch.n_sequences} test records", quiet)
    scores = bm.evaluate(methods, batch)
    spreads = unc.sequence_scores(methods, batch, scores)
    rows = record_rows(records, batch, scores, spreads)
    report = {
        "benchmark": "panasonic",
        "quick": settings.quick,
        "provenance": provenance(),
        "data": {
            "dataset": "Panasonic 18650PF (Kollmeyer, Mendeley Data, doi:10.17632/wykht8y7tg.1)",
            "reference": "soc_true = 1 + Ah / 2.9 (nominal capacity)",
            "temperatures_c": list(settings.temperatures_c),
            "test_profiles": list(settings.test_profiles),
            "test_files": sorted({r["file"] for r in rows.values()}),
            "fit_files": [f.file for f in panasonic.fit_files() if f.ambient_c in settings.temperatures_c],
            "mid_start_fraction": panasonic.MID_START_FRACTION,
            "max_samples": settings.max_samples,
            "n_records": batch.n_sequences,
        },
        "parameters": sources,
        "methods": {m.name: bm.method_entry(m) for m in methods},
        "records": rows,
        "tables": tables(rows, settings.temperatures_c),
        "settings": {
            **settings.__dict__,
            "temperatures_c": list(settings.temperatures_c),
            "test_profiles": list(settings.test_profiles),
            "fit_profiles": list(settings.fit_profiles),
        },
        "published": paper.PANASONIC,
    }
    report["subject"] = subject(report)
    report["published_beside_ours"] = published_beside_ours(report)
    report["targets"] = panasonic_targets(report)
    return bm.BenchmarkRun(report, [("panasonic", batch, scores)])


def subject(report: dict) -> str:
    """The method the targets judge: DO-EKFRes where it ran, else the DO-EKF."""
    return bm.DO_EKFRES if report["methods"].get(bm.DO_EKFRES, {}).get("available") else bm.DO_EKF


def published_beside_ours(report: dict) -> list[dict]:
    """Each published result with the same figure of every filter, from each start, beside it."""
    out = []
    for entry in paper.PANASONIC:
        key = temperature_key(entry["temperature_c"])
        ours = {}
        for start in panasonic.STARTS:
            table = report["tables"][start].get(key, {})
            ours[start] = {
                name: table[name]["mae_pct"] for name in (bm.DO_EKF, bm.DO_EKFRES) if name in table
            }
        out.append({**entry, "ours_mae_pct": ours})
    return out
