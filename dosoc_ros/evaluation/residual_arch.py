"""The streaming residual network against the paper's BiLSTM on every benchmark, and the BiLSTM in int8.

Each variant is a copy of the parameter tree whose ``residual.pt`` files are that variant's
networks: the paper's BiLSTM, the same BiLSTM with int8 dynamic quantization
(:mod:`~dosoc_ros.evaluation.residual_int8`), and the streaming GRU (``train residual --arch
gru``); where a folder has none of a variant's, its DO-EKFRes is reported missing. The
benchmarks then run on each tree with their own code
(:func:`~dosoc_ros.evaluation.benchmark_synthetic.run_synthetic`,
:func:`~dosoc_ros.evaluation.benchmark_nasa.run_nasa`,
:func:`~dosoc_ros.evaluation.benchmark_panasonic.run_panasonic`), so the cell profiles, Q/R
files, data and statistics are the same for every variant and only the residual network
differs. A folder's ``residual.pt`` is its shipped network of either architecture; the other
one lies beside it (``residual_gru.pt``, ``residual_bilstm.pt``).

Run as ``python scripts/compare_residual_arch.py -o results/residual_arch``; it writes
``comparison.json`` and ``comparison.md``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation.residual_int8 import write_int8
from dosoc_ros.files import atomic_write_text
from dosoc_ros.provenance import provenance

BILSTM = "bilstm"
INT8 = "bilstm_int8"
GRU = "gru"
#: Variants in report order, with their labels.
VARIANTS = {
    BILSTM: "BiLSTM (paper), float32",
    INT8: "BiLSTM (paper), int8 dynamic quantization",
    GRU: "streaming GRU (train residual --arch gru)",
}
#: Where a folder keeps the network of the other architecture than its ``residual.pt``'s.
STREAMING_FILE = "residual_gru.pt"
BILSTM_FILE = "residual_bilstm.pt"
#: The benchmarks' parameter folders.
FOLDERS = {
    "synthetic": ["synthetic"],
    "nasa": [f"nasa/folds/{cell}" for cell in ("B0005", "B0006", "B0007", "B0018")],
    "panasonic": ["panasonic_18650pf"],
}


def _arch_of(path: Path) -> str | None:
    from dosoc_ros.estimation.residual import load_residual

    return load_residual(path).arch if path.is_file() else None


def variant_file(folder: Path, variant: str) -> Path | None:
    """The file of ``folder`` holding the variant's network (the BiLSTM for int8), or ``None``.

    ``residual.pt`` is the folder's shipped network, whichever its architecture; the other
    architecture's lies beside it as ``residual_gru.pt`` or ``residual_bilstm.pt``.
    """
    shipped = folder / "residual.pt"
    wanted, other = ("gru", STREAMING_FILE) if variant == GRU else ("bilstm", BILSTM_FILE)
    if (folder / other).is_file():
        return folder / other
    return shipped if _arch_of(shipped) == wanted else None


def variant_tree(params: Path, root: Path, variant: str) -> Path:
    """A copy of ``params`` under ``root / variant`` whose every ``residual.pt`` is the variant's
    network (removed where the folder has none, so the benchmark reports DO-EKFRes missing)."""
    tree = root / variant
    shutil.copytree(params, tree)
    for model in sorted(tree.rglob("residual.pt")):
        source = variant_file(params / model.parent.relative_to(tree), variant)
        if source is None:
            model.unlink()
        elif variant == INT8:
            write_int8(source, model)
        else:
            shutil.copyfile(source, model)
    return tree


def _model_info(params: Path, folder: str, variant: str) -> dict:
    """Where the variant's network of ``folder`` comes from, and what its validation gate decided."""
    from dosoc_ros.estimation.residual import load_residual

    path = variant_file(params / folder, variant)
    if path is None:
        return {"file": f"params/{folder}: none", "available": False}
    model = load_residual(path)
    gate = model.metadata.get("training", {}).get("validation_gate") or {}
    name = f"params/{folder}/{path.name}"
    return {
        "file": name + (" (quantized at load)" if variant == INT8 else ""),
        "available": True,
        "arch": model.arch,
        "gate_kept": gate.get("kept"),
        "training_seconds": model.training_seconds,
    }


def synthetic_rows(report: dict) -> dict:
    """DO-EKFRes and DO-EKF of one synthetic report: accuracy, test against the DO-EKF, cost."""
    methods, timing = report["methods"], report["table6"]
    res = methods[bm.DO_EKFRES]
    versus = next((c for c in report["table5"]["comparisons"] if c["other"] == bm.DO_EKF), None)
    row = {"available": res["available"], "do_ekf_rmse_pct": methods[bm.DO_EKF]["rmse"]["mean_pct"]}
    if not res["available"]:
        return row
    return {
        **row,
        "rmse_pct": res["rmse"]["mean_pct"],
        "rmse_std_pct": res["rmse"]["std_pct"],
        "mae_pct": res["mae"]["mean_pct"],
        "reduction_vs_do_ekf_pct": versus["reduction_pct"] if versus else None,
        "p_holm_vs_do_ekf": versus["p_holm"] if versus else None,
        "batched_us_per_sample": timing[bm.DO_EKFRES]["batched_us_per_sample"],
        "streaming_us_per_sample": timing[bm.DO_EKFRES]["streaming_us_per_sample"],
        "trainable_parameters": res["trainable_parameters"],
        "source": res["source"],
    }


def nasa_rows(report: dict) -> dict:
    """DO-EKFRes and DO-EKF RMSE per held-out battery and macro of one NASA report."""
    table = report["table3"]
    cells = {cell: rows for cell, rows in table["cells"].items()}

    def rmse(rows: dict, method: str) -> float | None:
        entry = rows.get(method)
        return None if entry is None else entry.get("rmse_mean_pct")

    return {
        "do_ekfres_rmse_pct": {cell: rmse(rows, bm.DO_EKFRES) for cell, rows in cells.items()},
        "do_ekf_rmse_pct": {cell: rmse(rows, bm.DO_EKF) for cell, rows in cells.items()},
        "macro_do_ekfres_rmse_pct": rmse(table["macro"], bm.DO_EKFRES),
        "macro_do_ekf_rmse_pct": rmse(table["macro"], bm.DO_EKF),
        "sources": {cell: f["methods"][bm.DO_EKFRES].get("source") for cell, f in report["folds"].items()},
    }


def panasonic_rows(report: dict) -> dict:
    """DO-EKFRes and DO-EKF RMSE per start (FULL, MID) and temperature of one Panasonic report."""
    out: dict = {"source": report["methods"][bm.DO_EKFRES].get("source")}
    for start, by_temperature in report["tables"].items():
        out[start] = {
            temperature: {
                method: rows[method]["rmse_pct"] if method in rows else None
                for method in (bm.DO_EKF, bm.DO_EKFRES)
            }
            for temperature, rows in by_temperature.items()
        }
    return out


def run_benchmarks(
    params: Path, benchmarks: tuple[str, ...], quick: bool, log: Callable[[str], None]
) -> dict:
    """Every variant on every benchmark; the extracted rows and each variant's model files."""
    from dosoc_ros.evaluation.benchmark_nasa import NasaSettings, run_nasa
    from dosoc_ros.evaluation.benchmark_panasonic import PanasonicSettings, run_panasonic
    from dosoc_ros.evaluation.benchmark_synthetic import SyntheticSettings, run_synthetic

    synthetic = SyntheticSettings.quick_run() if quick else SyntheticSettings.full()
    nasa = NasaSettings.quick_run() if quick else NasaSettings.full()
    panasonic = PanasonicSettings.quick_run() if quick else PanasonicSettings.full()
    runners = {
        "synthetic": (lambda tree: run_synthetic(tree, synthetic, True), synthetic_rows),
        "nasa": (lambda tree: run_nasa(tree, nasa, True), nasa_rows),
        "panasonic": (lambda tree: run_panasonic(tree, panasonic, True), panasonic_rows),
    }
    out: dict = {"benchmarks": {}, "models": {}}
    with tempfile.TemporaryDirectory(prefix="dosoc_residual_arch_") as tmp:
        for variant in VARIANTS:
            tree = variant_tree(params, Path(tmp), variant)
            for name in benchmarks:
                run, rows = runners[name]
                log(f"residual_arch: {variant} on {name}")
                out["benchmarks"].setdefault(name, {})[variant] = rows(run(tree).report)
                models = out["models"].setdefault(variant, {})
                models.update({f: _model_info(params, f, variant) for f in FOLDERS[name]})
    return out


def _pct(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def synthetic_table(rows: dict) -> list[str]:
    """DO-EKFRes per variant on the synthetic benchmark."""
    base = rows[BILSTM].get("rmse_pct")
    lines = [
        "| residual network | DO-EKFRes RMSE ± std (%) | MAE (%) | minus BiLSTM (pp) "
        "| reduction vs DO-EKF (%) | Holm p vs DO-EKF | batched us/sample | streaming us/sample "
        "| parameters |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for variant, label in VARIANTS.items():
        r = rows.get(variant, {})
        if not r.get("available"):
            lines.append(f"| {label} | missing | | | | | | | |")
            continue
        diff = None if base is None else r["rmse_pct"] - base
        lines.append(
            f"| {label} | {_pct(r['rmse_pct'])} ± {_pct(r['rmse_std_pct'])} | {_pct(r['mae_pct'])} | "
            f"{'—' if diff is None else f'{diff:+.4f}'} | {_pct(r['reduction_vs_do_ekf_pct'], 1)} | "
            f"{r['p_holm_vs_do_ekf']:.3g} | {r['batched_us_per_sample']:.1f} | "
            f"{r['streaming_us_per_sample']:.0f} | {_parameters(rows, variant)} |"
        )
    do_ekf = rows[BILSTM]["do_ekf_rmse_pct"]
    return [*lines, "", f"DO-EKF alone: {do_ekf:.3f} %."]


def _parameters(rows: dict, variant: str) -> str:
    """Trainable parameters; the int8 network has the BiLSTM's (torch does not list packed int8 weights)."""
    if variant == INT8:
        return f"{rows[BILSTM].get('trainable_parameters')} (int8)"
    return str(rows[variant]["trainable_parameters"])


def nasa_table(rows: dict) -> list[str]:
    """DO-EKFRes per variant and held-out battery on NASA, with the DO-EKF beside."""
    cells = list(rows[BILSTM]["do_ekf_rmse_pct"])
    lines = [
        f"| residual network | {' | '.join(cells)} | LOBO macro | macro minus DO-EKF (pp) |",
        "| --- |" + " --- |" * (len(cells) + 2),
    ]
    ekf = rows[BILSTM]
    lines.append(
        f"| DO-EKF (no residual) | {' | '.join(_pct(ekf['do_ekf_rmse_pct'][c]) for c in cells)} | "
        f"{_pct(ekf['macro_do_ekf_rmse_pct'])} | |"
    )
    for variant, label in VARIANTS.items():
        r = rows.get(variant)
        if r is None:
            continue
        macro, base = r["macro_do_ekfres_rmse_pct"], r["macro_do_ekf_rmse_pct"]
        diff = "—" if macro is None or base is None else f"{macro - base:+.4f}"
        per_cell = " | ".join(_pct(r["do_ekfres_rmse_pct"][c]) for c in cells)
        lines.append(f"| {label} | {per_cell} | {_pct(macro)} | {diff} |")
    return lines


def panasonic_table(rows: dict) -> list[str]:
    """DO-EKFRes per variant, start and temperature on Panasonic, with the DO-EKF beside."""
    base = rows[next(iter(rows))]
    columns = [(start, t) for start in ("full", "mid") for t in base.get(start, {})]
    head = " | ".join(f"{start.upper()} {t if t == 'all' else t + ' degC'}" for start, t in columns)
    lines = [f"| residual network | {head} |", "| --- |" + " --- |" * len(columns)]
    lines.append(
        "| DO-EKF (no residual) | "
        + " | ".join(_pct(base[start][t][bm.DO_EKF]) for start, t in columns)
        + " |"
    )
    for variant, label in VARIANTS.items():
        r = rows.get(variant)
        if r is not None:
            lines.append(
                f"| {label} | " + " | ".join(_pct(r[start][t][bm.DO_EKFRES]) for start, t in columns) + " |"
            )
    return lines


def models_table(models: dict) -> list[str]:
    """Each variant's network per folder: file, architecture, gate decision, training time."""
    lines = [
        "| residual network | folder | file | kept by the validation gate | training (s) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for variant, folders in models.items():
        for folder, info in folders.items():
            kept = {True: "yes", False: "no (corrects nothing)", None: "— (trained before the gate)"}
            gate = kept[info.get("gate_kept")] if info["available"] else "missing"
            seconds = info.get("training_seconds")
            lines.append(
                f"| {VARIANTS[variant]} | {folder} | {info['file']} | {gate} | "
                f"{'—' if seconds is None else f'{seconds:.0f}'} |"
            )
    return lines


def _load_note(result: dict) -> str:
    load = result.get("load_average_1min_at_start")
    if load is None:
        return ""
    return (
        f" Timings are from the same runs on the shared 2-core build machine (load average {load:.1f} "
        "at the start), so they compare the networks with each other, not with `dosoc bench`."
    )


def markdown(result: dict) -> str:
    """The comparison report."""
    lines = [
        "# Residual networks: the paper's BiLSTM, the same in int8, and a streaming GRU",
        "",
        f"Command: `{result['command']}`. Each variant's parameter tree differs from `params/` only in its "
        "`residual.pt` files; the benchmarks ran on each with their own code and "
        + ("**quick settings: figures not meaningful**" if result["quick"] else "full settings")
        + ". Errors are SOC percentage points."
        + _load_note(result),
        "",
    ]
    benchmarks = result["benchmarks"]
    if "synthetic" in benchmarks:
        lines += ["## Synthetic benchmark (30 final-validation scenarios)", ""]
        lines += synthetic_table(benchmarks["synthetic"])
        lines += [
            "",
            "batched: `Pipeline.run` over all 30 scenarios; streaming: one sample at a time through "
            "`OnlineEstimator` (the nodes' path), both from the benchmark's Table 6.",
            "",
        ]
    if "nasa" in benchmarks:
        lines += ["## NASA PCoE, leave-one-battery-out (DO-EKFRes RMSE, %)", ""]
        lines += [*nasa_table(benchmarks["nasa"]), ""]
    if "panasonic" in benchmarks:
        lines += [
            "## Panasonic 18650PF, held-out drive cycles (DO-EKFRes RMSE, %)",
            "",
            *panasonic_table(benchmarks["panasonic"]),
            "",
            "FULL: from a full charge; MID: from 20 % of each file's rows with no SOC hint (the benchmark's "
            "two starts).",
            "",
        ]
    lines += [
        "## The networks",
        "",
        *models_table(result["models"]),
    ]
    return "\n".join(lines) + "\n"


def write(result: dict, out_dir: Path) -> list[Path]:
    """``comparison.json`` and ``comparison.md`` in ``out_dir``, each atomically."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        atomic_write_text(out_dir / "comparison.json", json.dumps(result, indent=1, allow_nan=False) + "\n"),
        atomic_write_text(out_dir / "comparison.md", markdown(result)),
    ]


def compare(
    params: Path,
    out_dir: Path,
    benchmarks: tuple[str, ...],
    quick: bool,
    command: str,
    log: Callable[[str], None],
) -> list[Path]:
    """Run the comparison and write its report."""
    load = os.getloadavg()[0]
    result = {"command": command, "quick": quick, "load_average_1min_at_start": load}
    result |= run_benchmarks(params, benchmarks, quick, log)
    result["provenance"] = provenance()
    return write(result, out_dir)
