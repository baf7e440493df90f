"""Markdown and JSON reports of a benchmark run, with the paper's numbers beside ours.

The JSON file holds everything (per-scenario errors, test statistics, timings, sources,
provenance); the Markdown file renders the tables the paper prints, so README can paste it.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation import benchmark_panasonic as pan
from dosoc_ros.evaluation import paper_results as paper
from dosoc_ros.evaluation.benchmark_nasa import METHOD_ORDER as NASA_ORDER
from dosoc_ros.files import atomic_write_text

DASH = "—"
NASA_PAPER_MACRO = {name: {"rmse_pct": v[0]} for name, v in paper.NASA["macro"].items()}

#: Columns of the synthetic method tables (paper Tables 1 and 4).
SYNTHETIC_METHOD_COLUMNS = [
    "Method",
    "RMSE ± std (%)",
    "MAE (%)",
    "Avg. rank",
    "Paper RMSE ± std (%)",
    "Paper MAE (%)",
    "Paper rank",
]


def fmt(value: float | None, digits: int = 3) -> str:
    """A number with fixed decimals, or a dash when there is none."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return DASH
    return f"{value:.{digits}f}"


def fmt_sig(value: float | None, digits: int = 3) -> str:
    """A number with ``digits`` significant digits (timings span nanoseconds to seconds)."""
    if value is None:
        return DASH
    return f"{value:,.0f}" if abs(value) >= 10 ** (digits - 1) else f"{value:.{digits}g}"


def fmt_p(value: float | None) -> str:
    """A p-value with 3 significant digits; one below double precision shows as a bound."""
    if value is None:
        return DASH
    return "< 1e-300" if value < 1e-300 else f"{value:.3g}"


def _p_clause(value: float) -> str:
    shown = fmt_p(value)
    return f"p {shown}" if shown.startswith("<") else f"p = {shown}"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


#: A JSON list of numbers only (``null`` where one is undefined), as ``json.dumps(indent=...)``
#: spreads it over many lines.
_NUMBER = r"(?:-?[\d.eE+-]+|null)"
_NUMBER_LIST = re.compile(rf"\[\s+((?:{_NUMBER},\s+)*{_NUMBER})\s+\]")


def write_json(report: dict, path: Path) -> Path:
    """Indented JSON with each list of numbers on one line (per-scenario errors stay readable)."""
    text = json.dumps(report, indent=1, default=_json_default)
    text = _NUMBER_LIST.sub(lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
    return atomic_write_text(path, text + "\n")


def _header(report: dict, title: str) -> list[str]:
    prov = report["provenance"]
    lines = [
        f"# {title}",
        "",
        f"Written by `{prov['command']}` (dosoc_ros {prov['dosoc_ros_version']}, revision "
        f"`{prov['git_revision']}`, {prov['created_utc']}). Errors are SOC percentage points.",
    ]
    if report["quick"]:
        lines += [
            "",
            "**Quick mode**: a small, briefly trained version for tests; not the benchmark's numbers.",
        ]
    return lines


def _targets(report: dict) -> list[str]:
    rows = [[t["target"], t["value"] or DASH, t["status"]] for t in report["targets"]]
    return ["", "## Targets", "", *table(["Target", "Measured", "Status"], rows)]


def _friedman_line(friedman: dict, label: str, unit: str = "scenarios") -> str:
    result = friedman["result"]
    if result is None:
        missing = ", ".join(friedman["missing"]) or "none"
        return f"{label}: not computed ({friedman['reason']}; missing: {missing})."
    return (
        f"{label} over {', '.join(result['methods'])} ({result['n_blocks']} {unit}): "
        f"chi2 = {result['chi2']:.4f}, {_p_clause(result['p_value'])}, "
        f"Kendall's W = {result['kendall_w']:.3f}."
    )


def _ranks(friedman: dict) -> dict[str, float]:
    result = friedman["result"]
    return {} if result is None else dict(zip(result["methods"], result["mean_ranks"], strict=True))


def _synthetic_method_rows(
    report: dict, methods: tuple[str, ...], rank_key: str, ranks: dict
) -> list[list[str]]:
    rows = []
    for name in methods:
        entry = report["methods"][name]
        ours = paper.SYNTHETIC.get(name, {})
        if entry["available"]:
            rmse = f"{fmt(entry['rmse']['mean_pct'])} ± {fmt(entry['rmse']['std_pct'])}"
            mae = fmt(entry["mae"]["mean_pct"])
        else:
            rmse, mae = f"missing ({entry['source']})", DASH
        paper_rmse = f"{fmt(ours['rmse_pct'])} ± {fmt(ours['rmse_std_pct'])}" if ours else DASH
        rows.append(
            [
                name,
                rmse,
                mae,
                fmt(ranks.get(name), 2),
                paper_rmse,
                fmt(ours.get("mae_pct")),
                fmt(ours.get(rank_key), 2),
            ]
        )
    return rows


def _reduction_line(reductions: dict, reference: str, paper_numbers: dict[str, float]) -> str:
    """Our reductions of ``reference`` against the methods the paper reports one for."""
    parts = []
    for other, paper_value in paper_numbers.items():
        value = reductions.get(reference, {}).get(other)
        shown = f"{fmt(value, 1)} %" if value is not None else "missing"
        parts.append(f"{shown} vs {other} (paper {paper_value} %)")
    return f"RMSE reduction of {reference}: " + "; ".join(parts) + "."


def _paper_reduction(numbers: dict, method: str) -> float:
    """The paper's reduction of ``method`` against the EKF, from its printed RMSEs (one decimal)."""
    return round(float(bm.reduction_pct(numbers[method]["rmse_pct"], numbers[bm.EKF]["rmse_pct"])), 1)


def _pairwise(section: dict, title: str, with_paper: bool, unit: str = "scenario") -> list[str]:
    lines = ["", f"## {title}", ""]
    if not section["comparisons"]:
        return [*lines, f"Not computed: {section['reason']}."]
    header = ["Comparison", "RMSE reduction (%)", "r_rb", "Wilcoxon p", "Holm-adjusted p"]
    if with_paper:
        header += ["Paper reduction (%)", "Paper r_rb", "Paper Holm p"]
    rows = []
    for c in section["comparisons"]:
        row = [
            f"{c['method']} vs {c['other']}",
            fmt(c["reduction_pct"], 1),
            fmt(c["rank_biserial"]),
            fmt_p(c["p_value"]),
            fmt_p(c["p_holm"]),
        ]
        if with_paper:
            ref = paper.PAIRWISE.get(c["other"], {})
            row += [fmt(ref.get("reduction_pct"), 1), fmt(ref.get("rank_biserial")), fmt_p(ref.get("p_holm"))]
        rows.append(row)
    note = (
        f"Two-sided Wilcoxon signed-rank tests on per-{unit} RMSE, Holm correction over these "
        f"{len(rows)} comparisons; r_rb > 0 means {section['reference']} errs less."
    )
    return [*lines, *table(header, rows), "", note]


def _timing(report: dict) -> list[str]:
    lines = ["", "## Table 6: online cost and trainable parameters", ""]
    header = [
        "Method",
        "Streaming ms/scenario",
        "Streaming µs/sample",
        "Batched µs/sample",
        "Trainable parameters",
        "Paper ms/scenario",
        "Paper µs/sample",
        "Paper parameters",
    ]
    rows = []
    for name, row in report["table6"].items():
        ours = paper.SYNTHETIC.get(name, {})
        params = row.get("trainable_parameters")
        if not row["available"]:
            rows.append([name, "missing", DASH, DASH, DASH, *_paper_timing(ours)])
            continue
        rows.append(
            [
                name,
                fmt_sig(row["streaming_ms_per_scenario"]),
                fmt_sig(row["streaming_us_per_sample"]),
                fmt_sig(row["batched_us_per_sample"]),
                DASH if params is None else f"{params:,}",
                *_paper_timing(ours),
            ]
        )
    settings = report["settings"]
    note = (
        f"Medians over {settings['timing_repeats']} repeat(s). Streaming: one record, one sample at a time, "
        f"through the nodes' code path ({settings['stream_records']} record(s)"
        + ("" if settings["stream_samples"] is None else f", first {settings['stream_samples']} samples")
        + "). Batched: all evaluated records at once. Measured on this machine while other work ran; "
        "figures, not guarantees."
    )
    return [*lines, *table(header, rows), "", note, *_offline(report)]


def _paper_timing(ours: dict) -> list[str]:
    if not ours:
        return [DASH, DASH, DASH]
    return [
        f"{ours['ms_per_scenario']:g}",
        f"{ours['us_per_sample']:g}",
        f"{ours['trainable_parameters']:,}",
    ]


def _offline(report: dict) -> list[str]:
    methods = report["methods"]
    do, res, elm = methods[bm.DO_EKF], methods[bm.DO_EKFRES], methods[bm.MI_ELM]
    rows = [
        [
            "Q/R optimisation (DO-EKF)",
            fmt(do["offline_seconds"], 1),
            fmt(paper.OFFLINE_SECONDS["qr_optimisation"]),
        ],
        [
            "Residual network training",
            fmt(res["offline_seconds"], 1) if res["available"] else "missing",
            fmt(paper.OFFLINE_SECONDS["residual_training"]),
        ],
        ["MI-ELM fit", fmt(elm["offline_seconds"], 1), DASH],
    ]
    return ["", "Offline cost (s):", "", *table(["Step", "Here (s)", "Paper (s)"], rows)]


def _sources(methods: dict) -> list[str]:
    rows = [[name, entry["source"]] for name, entry in methods.items()]
    return ["", "## Where each method's parameters came from", "", *table(["Method", "Source"], rows)]


def _figures(files: list[str]) -> list[str]:
    return ["", "## Figures", "", *[f"![{Path(f).stem}]({f})" for f in files]]


#: Columns of the uncertainty tables (synthetic and NASA).
UNCERTAINTY_COLUMNS = ["2σ coverage (%)", "NEES", "Max error (%)", "Worst max error (%)"]
UNCERTAINTY_NOTE = (
    "2σ coverage: the share of samples whose error lies within twice the standard deviation the "
    "method reports (about 95 % for an honest one); NEES: the mean of error² / variance (about 1; "
    "above 1: overconfident). Both are means over {unit}s. Max error: the largest |error| of a "
    "{unit}, averaged over {unit}s, and its worst. DO-EKFRes is scored against the DO-EKF's standard "
    "deviation, the band published with it; a dash: the method reports no covariance (MI-ELM)."
)


def _uncertainty_cells(row: dict) -> list[str]:
    return [
        fmt(row["coverage_2sigma_pct"], 1),
        fmt_sig(row["nees_mean"]),
        fmt(row["max_error_pct"]),
        fmt(row["max_error_worst_pct"]),
    ]


def _uncertainty(section: dict | None, order: tuple[str, ...], unit: str) -> list[str]:
    """The coverage / NEES table of the synthetic benchmark (one row per method)."""
    if not section:
        return []
    rows = [[name, *_uncertainty_cells(section[name])] for name in order if name in section]
    return [
        "",
        "## Uncertainty: 2σ coverage, NEES and largest error",
        "",
        *table(["Method", *UNCERTAINTY_COLUMNS], rows),
        "",
        UNCERTAINTY_NOTE.format(unit=unit),
    ]


def _nasa_uncertainty(section: dict | None) -> list[str]:
    """The coverage / NEES table of the NASA benchmark, per held-out battery and macro."""
    if not section:
        return []
    rows = []
    groups = [*section["cells"].items(), ("LOBO macro", section["macro"])]
    for label, methods in groups:
        rows += [[label, name, *_uncertainty_cells(methods[name])] for name in NASA_ORDER if name in methods]
    return [
        "",
        "## Uncertainty: 2σ coverage, NEES and largest error",
        "",
        *table(["Battery", "Method", *UNCERTAINTY_COLUMNS], rows),
        "",
        UNCERTAINTY_NOTE.format(unit="cycle")
        + " The macro row averages the batteries (its worst max error is the worst of them).",
    ]


def synthetic_markdown(report: dict, figures: list[str]) -> str:
    data = report["data"]
    table1, table4 = report["table1"], report["table4"]
    lines = [
        *_header(report, f"Synthetic benchmark: {data['n_final_val']} final-validation scenarios"),
        "",
        f"Algorithm 1 data, seed {data['seed']}: {data['n_train']} training, "
        f"{data['n_internal_val']} internal validation, {data['n_final_val']} final validation scenarios "
        "(evaluated only). Estimator cell: "
        f"`{data['cell_profile']}`.",
        *_targets(report),
        "",
        "## Table 1: EKF, DO-EKF and DO-EKFRes",
        "",
        *table(
            SYNTHETIC_METHOD_COLUMNS,
            _synthetic_method_rows(report, bm.TABLE1_METHODS, "rank_table1", _ranks(table1["friedman"])),
        ),
        "",
        _friedman_line(table1["friedman"], "Friedman test"),
        "",
        _reduction_line(table1["reductions_pct"], bm.DO_EKFRES, {bm.EKF: 48.8, bm.DO_EKF: 26.8}),
        _reduction_line(
            table1["reductions_pct"], bm.DO_EKF, {bm.EKF: _paper_reduction(paper.SYNTHETIC, bm.DO_EKF)}
        ),
        "",
        "## Table 4: all compared methods",
        "",
        *table(
            SYNTHETIC_METHOD_COLUMNS,
            _synthetic_method_rows(
                report, (*bm.TABLE4_METHODS, bm.COULOMB), "rank_table4", _ranks(table4["friedman"])
            ),
        ),
        "",
        _friedman_line(table4["friedman"], "Friedman test")
        + f" Paper (five-way): chi2 = {paper.FRIEDMAN_TABLE4['chi2']}, "
        f"p < {paper.FRIEDMAN_TABLE4['p_value_below']}."
        " Coulomb counting is not in the paper's comparison and is not ranked.",
        *_uncertainty(report.get("uncertainty"), (*bm.TABLE4_METHODS, bm.COULOMB), "scenario"),
        *_pairwise(report["table5"], "Table 5: DO-EKFRes against each method", with_paper=True),
        *_pairwise(
            report["table5_do_ekf"], "Table 5b: DO-EKF against each baseline (not in the paper)", False
        ),
        *_timing(report),
        *_sources(report["methods"]),
        *_figures(figures),
    ]
    return "\n".join(lines) + "\n"


def _nasa_rows(label: str, rows: dict, paper_rows: dict) -> list[list[str]]:
    out = []
    for name in NASA_ORDER:
        if name not in rows and name not in paper_rows:
            continue
        ours = rows.get(name)
        ref = paper_rows.get(name)
        out.append(
            [
                label,
                name,
                f"{fmt(ours['rmse_mean_pct'])} ± {fmt(ours['rmse_std_pct'])}" if ours else "missing",
                fmt(ours["mae_mean_pct"]) if ours else DASH,
                f"{fmt(ref[0])} ± {fmt(ref[1])}" if ref else DASH,
                fmt(ref[2]) if ref else DASH,
            ]
        )
    return out


def nasa_markdown(report: dict, figures: list[str]) -> str:
    t3 = report["table3"]
    rows = []
    for cell, cell_rows in t3["cells"].items():
        rows += _nasa_rows(cell, cell_rows, paper.NASA.get(cell, {}))
    rows += _nasa_rows("LOBO macro", t3["macro"], paper.NASA["macro"])
    macro = {name: v["rmse_mean_pct"] for name, v in t3["macro"].items()}
    reductions = {
        ref: {
            other: bm.reduction_pct(macro.get(ref), macro.get(other))
            for other in (bm.EKF, bm.DO_EKF)
            if other != ref
        }
        for ref in (bm.DO_EKFRES, bm.DO_EKF)
    }
    measured = "; ".join(f"{k}: {v} %" for k, v in paper.NASA_MEASURED_BASELINES.items())
    stats = report["cycle_statistics"]
    lines = [
        *_header(report, "NASA PCoE benchmark: leave-one-battery-out over B0005, B0006, B0007, B0018"),
        "",
        "Per fold, the cell profile, Q/R and residual model come from the three training cells only; the "
        "held-out cell's cycles are only evaluated. RMSE is mean ± standard deviation over the held-out "
        "cycles; the macro row averages the four batteries (its ± is the mean of their standard deviations).",
        *_targets(report),
        "",
        "## Table 3: battery-wise RMSE and MAE",
        "",
        *table(
            ["Battery", "Method", "RMSE ± std (%)", "MAE (%)", "Paper RMSE ± std (%)", "Paper MAE (%)"], rows
        ),
        "",
        _reduction_line(reductions, bm.DO_EKFRES, {bm.EKF: 49.25, bm.DO_EKF: 9.68}),
        _reduction_line(reductions, bm.DO_EKF, {bm.EKF: _paper_reduction(NASA_PAPER_MACRO, bm.DO_EKF)}),
        "",
        f"Causal baselines measured for this project before any estimator existed (DESIGN.md): {measured}.",
        *_nasa_uncertainty(report.get("uncertainty")),
        "",
        "## Cycle-level statistics (descriptive)",
        "",
        "Cycles of one battery are not independent and four batteries are too few for inference "
        "(section 2.5), so these pool all held-out cycles only to describe consistency.",
        "",
        _friedman_line(stats["friedman"], "Friedman test", unit="cycles"),
        *_pairwise(
            stats["pairwise"],
            f"Wilcoxon tests over held-out cycles: {stats['pairwise']['reference']} against each method",
            False,
            unit="cycle",
        ),
        *_fold_sources(report["folds"]),
        *_figures(figures),
    ]
    return "\n".join(lines) + "\n"


def _fold_sources(folds: dict) -> list[str]:
    rows = []
    for cell, fold in folds.items():
        res = fold["methods"][bm.DO_EKFRES]
        rows.append(
            [
                cell,
                ", ".join(fold["train_cells"]),
                f"{fold['n_fit']}/{fold['n_val']}/{fold['n_test']}",
                fold["cell_profile"],
                fold["qr"],
                res["source"],
            ]
        )
    header = ["Held out", "Trained on", "Cycles fit/val/test", "Cell profile", "Q/R", "Residual model"]
    return ["", "## Per-fold parameters", "", *table(header, rows)]


#: Columns of the Panasonic tables after the method (or start) columns.
PANASONIC_COLUMNS = [
    "RMSE (%)",
    "MAE (%)",
    "Max error (%)",
    "Time to 2 % (s)",
    "2σ coverage (%)",
    "NEES",
]


def _settle_cell(row: dict) -> str:
    """Mean seconds to within 2 %, or how many records never got there."""
    if row["never_settled"]:
        return f"never on {row['never_settled']}/{row['n_records']}"
    return fmt(row["time_to_2pct_s"], 0)


def _panasonic_cells(row: dict) -> list[str]:
    return [
        fmt(row["rmse_pct"]),
        fmt(row["mae_pct"]),
        fmt(row["max_error_pct"]),
        _settle_cell(row),
        fmt(row["coverage_2sigma_pct"], 1),
        fmt_sig(row["nees"]),
    ]


def _temperature_label(key: str) -> str:
    return "all temperatures" if key == pan.ALL else f"{key} degC"


def _panasonic_summary(report: dict) -> list[str]:
    """The judged method per temperature and start (means over the files at each)."""
    method = report["subject"]
    rows = []
    for start in pan.START_LABELS:
        for key, methods in report["tables"][start].items():
            if method in methods:
                rows.append(
                    [_temperature_label(key), pan.START_LABELS[start], *_panasonic_cells(methods[method])]
                )
    return [
        "",
        f"## Summary: {method} per temperature",
        "",
        *table(["Temperature", "Start", *PANASONIC_COLUMNS], rows),
    ]


def _panasonic_start_table(report: dict, start: str) -> list[str]:
    """Every method at every temperature from one start."""
    rows = []
    for key, methods in report["tables"][start].items():
        rows += [[_temperature_label(key), name, *_panasonic_cells(methods[name])] for name in methods]
    label = pan.START_LABELS[start]
    what = "from the file's start, soc0 = 1" if start == "full" else "from 20 % of the rows, no SOC hint"
    return [
        "",
        f"## {label} start ({what}): every method, means over files",
        "",
        *table(["Temperature", "Method", *PANASONIC_COLUMNS], rows),
    ]


def _panasonic_published(report: dict) -> list[str]:
    names = [n for n in (bm.DO_EKF, bm.DO_EKFRES) if report["methods"].get(n, {}).get("available")]
    header = ["Published", "Model", "Condition", "Published MAE (%)"]
    header += [f"{n} {pan.START_LABELS[s]} MAE (%)" for n in names for s in pan.START_LABELS]
    rows = []
    for entry in report["published_beside_ours"]:
        ours = [fmt(entry["ours_mae_pct"][s].get(n)) for n in names for s in pan.START_LABELS]
        rows.append([entry["source"], entry["model"], entry["condition"], fmt(entry["mae_pct"]), *ours])
    note = (
        "Ours: mean MAE over the test files at that temperature. The published networks were trained "
        "and tested on the authors' own splits of the set (other drive cycles among them), so these "
        "are figures for orientation, not one experiment; all count SOC against the nominal 2.9 Ah."
    )
    return ["", "## Published results on this set", "", *table(header, rows), "", note]


def _panasonic_records(report: dict) -> list[str]:
    names = [n for n in pan.METHOD_ORDER if report["methods"].get(n, {}).get("available")]
    rows = [
        [
            name,
            pan.START_LABELS[r["start"]],
            f"{r['ambient_c']:g}",
            fmt(r["duration_s"] / 60.0, 0),
            *[fmt(r["methods"][n]["rmse_pct"]) for n in names],
        ]
        for name, r in report["records"].items()
    ]
    return [
        "",
        "## RMSE (%) of every test record",
        "",
        *table(["Record", "Start", "degC", "Minutes", *names], rows),
    ]


def _panasonic_parameters(report: dict) -> list[str]:
    p = report["parameters"]
    rows = [
        ["Cell profile", p["cell_profile"]],
        [
            "Q/R (DO-EKF)",
            f"{p['qr']} (theta {[round(x, 3) for x in p['theta']]}, SOC bounds {p['soc_bounds']})",
        ],
        ["Residual model", report["methods"][bm.DO_EKFRES]["source"]],
    ]
    lines = ["", "## Parameters", "", *table(["What", "Source"], rows)]
    if p["fitted_here"]:
        lines += ["", "Some parameters were fitted by this run on the fit set, not read from shipped files."]
    return lines


def panasonic_markdown(report: dict, figures: list[str]) -> str:
    data = report["data"]
    temps = ", ".join(f"{t:g}" for t in data["temperatures_c"])
    lines = [
        *_header(report, "Panasonic 18650PF benchmark: test drives at five temperatures, full and mid start"),
        "",
        f"{data['dataset']}. Fit set (everything an estimator learns): Cycle 1-4 and NN at {temps} degC. "
        f"Test set (only evaluated): {len(data['test_files'])} files, {' and '.join(data['test_profiles'])} "
        "at each temperature, "
        f"{data['n_records']} records: each file from its start with soc0 = 1 known (FULL; every test "
        f"follows a CC-CV charge) and from {100 * data['mid_start_fraction']:g} % of its rows with no SOC "
        f"hint (MID). Reference: {data['reference']}. Errors are against that reference at every sample; "
        "time to 2 %: from the record's first sample until the error stays within 2 points to its end.",
        *_targets(report),
        *_panasonic_summary(report),
        *_panasonic_published(report),
        *_panasonic_start_table(report, "full"),
        *_panasonic_start_table(report, "mid"),
        "",
        UNCERTAINTY_NOTE.format(unit="file").split(" Max error:")[0]
        + " Coulomb (oracle start) starts at the reference SOC, which no estimator knows on a MID start.",
        *_panasonic_records(report),
        *_panasonic_parameters(report),
        *_sources(report["methods"]),
        *_figures(figures),
    ]
    return "\n".join(lines) + "\n"


MARKDOWN = {"synthetic": synthetic_markdown, "nasa": nasa_markdown, "panasonic": panasonic_markdown}


def write_report(run: bm.BenchmarkRun, out_dir: Path, figures: list[str]) -> list[Path]:
    """``benchmark.json`` and ``benchmark.md`` in ``out_dir``; returns the paths written."""
    report = {**run.report, "figures": figures}
    render = MARKDOWN[report["benchmark"]]
    return [
        write_json(report, out_dir / "benchmark.json"),
        atomic_write_text(out_dir / "benchmark.md", render(report, figures)),
    ]
