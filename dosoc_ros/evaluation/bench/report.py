"""The bench result as JSON and as a Markdown table with targets and the paper's figures."""

from __future__ import annotations

import json
from pathlib import Path

from dosoc_ros.evaluation.bench.targets import check_all
from dosoc_ros.files import atomic_write_text

JSON_NAME = "bench.json"
MARKDOWN_NAME = "bench.md"

#: Rows of the figures table: label, path in ``figures``, unit.
ROWS = (
    ("EKF step, 1 cell", ("ekf_step_us_per_cell_sample", "1"), "us/cell-sample"),
    ("EKF step, 64 cells", ("ekf_step_us_per_cell_sample", "64"), "us/cell-sample"),
    ("EKF step, 1024 cells", ("ekf_step_us_per_cell_sample", "1024"), "us/cell-sample"),
    ("residual (BiLSTM), 1 cell", ("residual_ms_per_step", "1"), "ms/step"),
    ("residual (BiLSTM), 64 cells", ("residual_ms_per_step", "64"), "ms/step"),
    ("residual (BiLSTM), 1024 cells", ("residual_ms_per_step", "1024"), "ms/step"),
    ("residual (BiLSTM), 1024 cells, all cores", ("residual_ms_per_step_all_cores", "1024"), "ms/step"),
    ("streaming residual, 1 cell", ("streaming_residual_ms_per_step", "1"), "ms/step"),
    ("streaming residual, 64 cells", ("streaming_residual_ms_per_step", "64"), "ms/step"),
    ("streaming residual, 1024 cells", ("streaming_residual_ms_per_step", "1024"), "ms/step"),
    (
        "offline DO-EKFRes, BiLSTM (Pipeline.run, every core)",
        ("offline_pipeline_us_per_sample",),
        "us/sample",
    ),
    ("offline DO-EKFRes, BiLSTM, one thread", ("offline_pipeline_one_thread_us_per_sample",), "us/sample"),
    ("offline DO-EKFRes, BiLSTM, LSTM in bfloat16", ("offline_pipeline_bf16_us_per_sample",), "us/sample"),
    ("offline DO-EKFRes, BiLSTM int8", ("offline_pipeline_int8_us_per_sample",), "us/sample"),
    ("offline DO-EKFRes, streaming residual", ("offline_pipeline_streaming_us_per_sample",), "us/sample"),
    ("train qr", ("train_qr_s",), "s"),
)


def _at(figures: dict, path: tuple[str, ...]) -> dict | None:
    node = figures
    for key in path:
        node = node.get(key) if isinstance(node, dict) else None
    return node if isinstance(node, dict) else None


def _num(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"


def figures_table(figures: dict) -> list[str]:
    """The timing figures: median, interquartile range, range and repeats."""
    lines = [
        "| figure | median | IQR | min - max | repeats | unit |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, path, unit in ROWS:
        f = _at(figures, path)
        if f is None:
            lines.append(f"| {label} | missing | | | | {unit} |")
            continue
        lines.append(
            f"| {label} | {_num(f['median'])} | {_num(f['q1'])} - {_num(f['q3'])} | "
            f"{_num(f['min'])} - {_num(f['max'])} | {f['repeats']} | {unit} |"
        )
    return lines


def _latency_row(label: str, f: dict) -> str:
    blocks = f"{_num(f.get('p99_block_min'))} - {_num(f.get('p99_block_max'))} ({f.get('blocks', 0)} blocks)"
    return (
        f"| {label} (ms) | {_num(f.get('p50'))} | {_num(f.get('p99'))} | {blocks} | "
        f"{_num(f.get('max'))} | {f.get('samples', 0)} ({f['lost']}) |"
    )


def _size_label(ros: dict, size: str) -> str:
    return "1 cell" if size == "cell" else f"{ros['pack_cells']}-cell pack"


def latency_rows(ros: dict) -> list[str]:
    """Every 10 Hz run in the order it ran: each size's floor runs between its pipelines."""
    lines = [
        "| ROS end to end, 10 Hz | p50 | p99 | p99 per block (min - max) | max | samples (lost) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    pipelines = ros.get("pipelines", {})
    floor_runs = ros.get("floor_runs_10hz_ms", {})
    for size in ("cell", "pack"):
        names = [n for n in floor_runs if n.startswith(f"floor_{size}_")]
        timed = [n for n, p in pipelines.items() if (p["cells"] == 1) == (size == "cell")]
        for i, name in enumerate(names):
            lines.append(_latency_row(f"floor, {_size_label(ros, size)} ({i + 1})", floor_runs[name]))
            if i < len(timed):
                lines.append(_latency_row(pipelines[timed[i]]["label"], ros["latency_10hz_ms"][timed[i]]))
    return lines


def floor_rows(ros: dict) -> list[str]:
    """Each pipeline's p50 and p99 over its floor's (the floor runs right before and after it)."""
    if "ratio_to_floor" not in ros:
        return []
    lines = [
        "| pipeline / floor | p50 ratio | p99 ratio | floor p50 (ms) | floor p99 (ms) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, pipeline in ros["pipelines"].items():
        ratio, floor = ros["ratio_to_floor"][name], ros["floor_10hz_ms"][name]
        ratios = f"{_num(ratio['p50'])} | {_num(ratio['p99'])}"
        lines.append(
            f"| {pipeline['label']} | {ratios} | {_num(floor['pooled'].get('p50'))} | {_num(floor['p99'])} |"
        )
    return [
        "",
        "The floor: the same probe, QoS and messages through two relay processes that only copy "
        "them; each pipeline over the floor runs right before and after it. The floor p50 pools both "
        "runs; the floor p99 is the median of their block p99s, so a burst of other work in one "
        "floor block cannot make a pipeline pass (the pipeline's p99 pools all its blocks). Two nodes: "
        "ekf_node + residual_node, two DDS hops like the floor; one process: estimator_node, one hop "
        "(its target is a p99 below the two-hop floor's).",
        "",
        *lines,
    ]


def ros_table(ros: dict) -> list[str]:
    """Latency percentiles with the floor, the sustained rate and peak RSS; the error when ROS did not run."""
    if "error" in ros:
        return ["ROS end to end: **not measured**:", "", "```", ros["error"], "```"]
    rate = ros["cell_max_rate_hz"]
    lines = [*latency_rows(ros), *floor_rows(ros)]
    lines += [
        "",
        f"Highest single-cell rate with no sample lost over {rate['duration_s']:g} s "
        f"({rate.get('label', '1 cell')}): **{_num(rate['value'])} Hz**.",
        "",
        "| node process | peak RSS (MiB) |",
        "| --- | --- |",
    ]
    lines += [f"| {k} | {_num(v)} |" for k, v in ros["peak_rss_mb"].items() if k != "max"]
    lines += [f"| {k} (floor) | {_num(v)} |" for k, v in ros.get("relay_rss_mb", {}).items()]
    return lines


def _ratio(target: dict) -> str:
    """How far from the limit: measured / limit for upper limits, limit / measured for lower ones."""
    if target["ratio"] is None:
        return "-"
    if target["op"] == ">=":
        return f"limit / measured = {target['ratio']:.2f}"
    return f"measured / limit = {target['ratio']:.2f}"


def targets_table(targets: list[dict]) -> list[str]:
    """One row per target: measured, limit, pass/miss and by how much."""
    lines = ["| target | measured | limit | status | by how much |", "| --- | --- | --- | --- | --- |"]
    for t in targets:
        ratio = _ratio(t)
        lines.append(
            f"| {t['target']} | {_num(t['value'])} {t['unit']} | {t['op']} {_num(t['limit'])} {t['unit']} | "
            f"{t['status']} | {ratio} |"
        )
    return lines


def paper_table(paper: list[dict]) -> list[str]:
    """The paper's figures beside the measured ones, with the speed-up."""
    lines = ["| figure | paper | here | paper / here |", "| --- | --- | --- | --- |"]
    for p in paper:
        speedup = "-" if p["speedup"] is None else f"{p['speedup']:.1f}x"
        lines.append(
            f"| {p['name']} | {_num(p['paper'])} {p['unit']} | {_num(p['value'])} {p['unit']} | {speedup} |"
        )
    return lines


def machine_line(m: dict) -> str:
    """Cores, threads and load: what the figures depend on."""
    return (
        f"Machine: {m['cpu_count']} cores (os.cpu_count), torch {m['torch']} with {m['torch_threads']} "
        f"thread(s) (all-cores row: {m['torch_threads_all_cores']}), load average "
        f"{m['load_average_1min']:.2f} at start, {m['platform']}, Python {m['python']}. Each figure is "
        "the median over repeats with its spread; timings depend on the machine's load."
    )


#: Residual networks of the accuracy table: key in ``synthetic_rmse_pct``, label.
ACCURACY_ROWS = (
    ("bilstm", "BiLSTM (paper), float32"),
    ("bilstm_bf16", "BiLSTM (paper), LSTM in bfloat16"),
    ("bilstm_int8", "BiLSTM (paper), int8 dynamic quantization"),
    ("streaming", "streaming residual"),
)


def accuracy_table(figures: dict, details: dict) -> list[str]:
    """The offline runs' SOC RMSE per residual network, and its difference to the BiLSTM's."""
    rmse = figures.get("synthetic_rmse_pct")
    if not rmse:
        return []
    n = details.get("offline_pipeline", {}).get("scenarios", "?")
    lines = [
        f"Accuracy of the offline runs above: mean per-scenario SOC RMSE on {n} synthetic final-validation "
        "scenarios (all 30: the synthetic benchmark's DO-EKFRes figure).",
        "",
        "| residual network | RMSE (%) | minus BiLSTM (pp) |",
        "| --- | --- | --- |",
    ]
    for key, label in ACCURACY_ROWS:
        if key in rmse:
            lines.append(f"| {label} | {rmse[key]:.4f} | {rmse[key] - rmse['bilstm']:+.4f} |")
    return [*lines, ""]


def markdown(result: dict) -> str:
    """The whole report: figures, accuracy, ROS, targets, the paper."""
    title = "# dosoc bench" + (
        " (quick run: sizes cut for CI, figures not meaningful)" if result["quick"] else ""
    )
    lines = [title, "", machine_line(result["machine"]), "", *figures_table(result["figures"]), ""]
    lines += accuracy_table(result["figures"], result.get("details", {}))
    lines += ros_table(result["figures"].get("ros", {"error": "absent"}))
    lines += ["", "## Targets", "", *targets_table(result["targets"])]
    lines += ["", "## The paper", "", *paper_table(result["paper"])]
    return "\n".join(lines) + "\n"


def complete(result: dict) -> dict:
    """``result`` with its target and paper rows."""
    targets, paper = check_all(result["figures"])
    return {**result, "targets": targets, "paper": paper}


def write_report(result: dict, out_dir: Path) -> list[Path]:
    """Write ``bench.json`` and ``bench.md`` into ``out_dir``, each atomically."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        atomic_write_text(out_dir / JSON_NAME, json.dumps(result, indent=1, allow_nan=False) + "\n"),
        atomic_write_text(out_dir / MARKDOWN_NAME, markdown(result)),
    ]
