"""PNG figures of the benchmarks: the paper's Figures 8, 9 and 10, SOC and error traces.

Small on purpose (about 100 dpi, a few tens of kB each): they are committed with the results.
Drawn with matplotlib's object API (no pyplot, no global backend state) and written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.evaluation import benchmark as bm
from dosoc_ros.evaluation.benchmark_nasa import COULOMB_FORECAST, COULOMB_NOMINAL, METHOD_ORDER
from dosoc_ros.evaluation.benchmark_panasonic import ALL, START_LABELS
from dosoc_ros.evaluation.benchmark_panasonic import METHOD_ORDER as PANASONIC_ORDER
from dosoc_ros.evaluation.targets import (
    COULOMB_EKF_START,
    COULOMB_ORACLE,
    COULOMB_PREVIOUS,
    PANASONIC_COVERAGE_PCT,
)
from dosoc_ros.files import atomic_write_bytes

DPI = 100
COLOURS = {
    bm.EKF: "tab:red",
    bm.DO_EKF: "tab:blue",
    bm.DO_EKFRES: "tab:green",
    bm.SAGE_HUSA: "tab:purple",
    bm.MI_ELM: "tab:orange",
    bm.COULOMB: "tab:gray",
    COULOMB_PREVIOUS: "tab:gray",
    COULOMB_NOMINAL: "tab:brown",
    COULOMB_FORECAST: "tab:olive",
    COULOMB_ORACLE: "tab:cyan",
    COULOMB_EKF_START: "tab:gray",
}
SYNTHETIC_ORDER = (bm.EKF, bm.DO_EKF, bm.DO_EKFRES, bm.MI_ELM, bm.SAGE_HUSA, bm.COULOMB)


def _figure(
    width_in: float, height_in: float, rows: int = 1, cols: int = 1, **kwargs
) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(width_in, height_in))
    return fig, fig.subplots(rows, cols, squeeze=False, **kwargs)


def _legend_below(fig: Figure, ax) -> None:
    """One legend under the whole figure, so it never hides data."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(len(labels), 4), fontsize=8
    )


def _save(fig: Figure, path: Path) -> str:
    """Render, reduce to a 256-colour palette (a third of the size, same look) and write atomically."""
    rendered = io.BytesIO()
    fig.savefig(rendered, format="png", dpi=DPI, bbox_inches="tight")
    rendered.seek(0)
    buffer = io.BytesIO()
    Image.open(rendered).convert("RGB").quantize(256).save(buffer, format="PNG", optimize=True)
    atomic_write_bytes(path, buffer.getvalue())
    return path.name


def _present(scores: bm.Scores, order: tuple[str, ...]) -> list[str]:
    return [m for m in order if m in scores.rmse]


def per_scenario_rmse(scores: bm.Scores, path: Path) -> str:
    """Figure 8: RMSE of each validation scenario for EKF, DO-EKF and DO-EKFRes."""
    fig, ax = _figure(7.5, 3.2)
    ax = ax[0, 0]
    x = np.arange(1, len(scores.names) + 1)
    for name in _present(scores, bm.TABLE1_METHODS):
        ax.plot(x, 100 * scores.rmse[name], "o-", ms=3, lw=1, color=COLOURS[name], label=name)
    ax.set_xlabel("validation scenario")
    ax.set_ylabel("RMSE (%)")
    ax.set_title("Per-scenario SOC RMSE (Figure 8)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def rmse_distribution(scores: bm.Scores, path: Path, order: tuple[str, ...] = SYNTHETIC_ORDER) -> str:
    """Figure 9: distribution of per-scenario RMSE, dots per scenario, diamonds at the mean."""
    names = _present(scores, order)
    fig, ax = _figure(7.5, 3.4)
    ax = ax[0, 0]
    data = [100 * scores.rmse[n] for n in names]
    ax.boxplot(data, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)
    for i, (name, values) in enumerate(zip(names, data, strict=True), start=1):
        ax.scatter(i + rng.uniform(-0.15, 0.15, len(values)), values, s=8, color=COLOURS[name], alpha=0.7)
        ax.scatter([i], [values.mean()], marker="D", s=36, color="black", zorder=3)
    ax.set_xticks(range(1, len(names) + 1), names, fontsize=8)
    ax.set_ylabel("RMSE (%)")
    ax.set_title("Per-scenario RMSE distributions (Figure 9; diamonds: mean)")
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


def friedman_ranks(friedman: dict, path: Path) -> str | None:
    """Figure 10: mean Friedman rank of each method (lower is better)."""
    result = friedman.get("result")
    if result is None:
        return None
    fig, ax = _figure(6.0, 3.0)
    ax = ax[0, 0]
    names, ranks = result["methods"], result["mean_ranks"]
    ax.bar(names, ranks, color=[COLOURS.get(n, "tab:gray") for n in names])
    for i, rank in enumerate(ranks):
        ax.text(i, rank + 0.05, f"{rank:.2f}", ha="center", fontsize=8)
    ax.set_ylabel("mean rank")
    ax.set_title(f"Friedman mean ranks (Figure 10), chi2 = {result['chi2']:.2f}")
    ax.tick_params(axis="x", labelsize=8)
    return _save(fig, path)


def traces(
    panels: list[tuple[str, SequenceBatch, bm.Scores, int]], order: tuple[str, ...], path: Path, title: str
) -> str:
    """SOC (top) and SOC error (bottom) over time for a few records, one column each."""
    fig, axes = _figure(3.6 * len(panels), 4.6, 2, len(panels), sharex="col")
    for col, (label, batch, scores, row) in enumerate(panels):
        n = int(batch.length[row])
        t_min = (batch.time_s[row, :n] - batch.time_s[row, 0]) / 60.0
        truth = batch.soc_true[row, :n]
        axes[0, col].plot(t_min, 100 * truth, color="black", lw=1.6, label="reference")
        for name in _present(scores, order):
            soc = scores.soc[name][row, :n]
            width = 1.6 if name == bm.DO_EKFRES else 0.9
            axes[0, col].plot(t_min, 100 * soc, lw=width, color=COLOURS[name], label=name)
            axes[1, col].plot(t_min, 100 * (soc - truth), lw=width, color=COLOURS[name])
        axes[0, col].set_title(label, fontsize=9)
        axes[1, col].set_xlabel("time (min)")
        axes[1, col].axhline(0.0, color="black", lw=0.6)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("SOC (%)")
    axes[1, 0].set_ylabel("SOC error (%)")
    _legend_below(fig, axes[0, 0])
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def synthetic_figures(run: bm.BenchmarkRun, out_dir: Path) -> list[str]:
    """Figures 8, 9, 10 and traces of the best, median and worst scenario (by EKF RMSE)."""
    _, batch, scores = run.evaluations[0]
    files = [
        per_scenario_rmse(scores, out_dir / "fig8_per_scenario_rmse.png"),
        rmse_distribution(scores, out_dir / "fig9_rmse_distribution.png"),
        friedman_ranks(run.report["table4"]["friedman"], out_dir / "fig10_friedman_ranks.png"),
    ]
    order = np.argsort(scores.rmse[bm.EKF])
    picks = [order[0], order[len(order) // 2], order[-1]]
    panels = [
        (f"{batch.names[i]} ({tag} EKF RMSE)", batch, scores, int(i))
        for i, tag in zip(picks, ("best", "median", "worst"), strict=True)
    ]
    files.append(
        traces(panels, SYNTHETIC_ORDER, out_dir / "soc_traces.png", "Synthetic validation scenarios")
    )
    return [f for f in files if f is not None]


def nasa_per_battery(report: dict, path: Path) -> str:
    """Table 3 as bars: RMSE of each method per held-out battery and the macro average (log scale)."""
    cells = report["table3"]["cells"]
    groups = [*cells, "macro"]
    names = [n for n in METHOD_ORDER if n in report["table3"]["macro"]]
    fig, ax = _figure(8.0, 3.4)
    ax = ax[0, 0]
    width = 0.8 / max(len(names), 1)
    for j, name in enumerate(names):
        values = [cells[c][name]["rmse_mean_pct"] for c in cells] + [
            report["table3"]["macro"][name]["rmse_mean_pct"]
        ]
        ax.bar(
            np.arange(len(groups)) + (j - (len(names) - 1) / 2) * width,
            values,
            width,
            color=COLOURS[name],
            label=name,
        )
    ax.set_xticks(range(len(groups)), groups)
    ax.set_yscale("log")
    ax.set_ylabel("RMSE (%)")
    ax.set_title("NASA LOBO: RMSE per held-out battery (Table 3)")
    ax.grid(alpha=0.3, axis="y", which="both")
    _legend_below(fig, ax)
    return _save(fig, path)


def nasa_per_cycle(run: bm.BenchmarkRun, path: Path) -> str:
    """Per-cycle RMSE along each held-out battery's life."""
    fig, axes = _figure(3.2 * len(run.evaluations), 3.0, 1, len(run.evaluations))
    for ax, (cell, _, scores) in zip(axes[0], run.evaluations, strict=True):
        for name in _present(scores, (bm.EKF, bm.DO_EKF, bm.DO_EKFRES, COULOMB_PREVIOUS, bm.MI_ELM)):
            ax.plot(
                100 * scores.rmse[name],
                lw=1.4 if name == bm.DO_EKFRES else 0.9,
                color=COLOURS[name],
                label=name,
            )
        ax.set_title(cell, fontsize=9)
        ax.set_xlabel("held-out cycle")
        ax.set_yscale("log")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("RMSE (%)")
    _legend_below(fig, axes[0, 0])
    return _save(fig, path)


def nasa_figures(run: bm.BenchmarkRun, out_dir: Path) -> list[str]:
    """Per-battery bars, per-cycle RMSE, and traces of the last held-out cycle of each battery."""
    panels = [
        (f"{batch.names[-1]} (held out)", batch, scores, batch.n_sequences - 1)
        for _, batch, scores in run.evaluations
    ]
    order = (bm.EKF, bm.DO_EKF, bm.DO_EKFRES, COULOMB_PREVIOUS, bm.SAGE_HUSA, bm.MI_ELM)
    return [
        nasa_per_battery(run.report, out_dir / "nasa_per_battery_rmse.png"),
        nasa_per_cycle(run, out_dir / "nasa_per_cycle_rmse.png"),
        traces(
            panels, order, out_dir / "nasa_traces.png", "NASA held-out cycles (last cycle of each battery)"
        ),
    ]


def _grouped_bars(ax, groups: list[str], values: dict[str, list[float]]) -> None:
    """Bars of each method side by side within each group; a missing value leaves a gap."""
    names = list(values)
    width = 0.8 / max(len(names), 1)
    for j, name in enumerate(names):
        heights = [np.nan if v is None else v for v in values[name]]
        x = np.arange(len(groups)) + (j - (len(names) - 1) / 2) * width
        ax.bar(x, heights, width, color=COLOURS[name], label=name)
    ax.set_xticks(range(len(groups)), groups, fontsize=8)
    ax.grid(alpha=0.3, axis="y", which="both")


def _group_labels(keys: list[str]) -> list[str]:
    """Ambient temperatures as tick labels (the axis says degC), and the all-temperature group."""
    return ["all" if k == ALL else k for k in keys]


def panasonic_error_per_temperature(report: dict, path: Path) -> str:
    """Mean RMSE over the test files at each temperature, per method, from each start (log scale)."""
    fig, axes = _figure(9.0, 3.4, 1, len(START_LABELS), sharey=True)
    for ax, (start, label) in zip(axes[0], START_LABELS.items(), strict=True):
        by_key = report["tables"][start]
        names = [n for n in PANASONIC_ORDER if all(n in m for m in by_key.values())]
        values = {n: [by_key[k][n]["rmse_pct"] for k in by_key] for n in names}
        _grouped_bars(ax, _group_labels(list(by_key)), values)
        ax.set_yscale("log")
        ax.set_title(f"{label} start", fontsize=9)
        ax.set_xlabel("ambient temperature (degC)", fontsize=8)
    axes[0, 0].set_ylabel("mean RMSE (%)")
    _legend_below(fig, axes[0, 0])
    fig.suptitle("Panasonic 18650PF: SOC RMSE per temperature", fontsize=10, y=1.02)
    return _save(fig, path)


def panasonic_coverage_nees(report: dict, path: Path) -> str:
    """2-sigma coverage (with the 85-99 % band) and NEES (log, 1 marked) per temperature and start."""
    fig, axes = _figure(9.0, 5.6, 2, len(START_LABELS), sharey="row")
    lo, hi = PANASONIC_COVERAGE_PCT
    for col, (start, label) in enumerate(START_LABELS.items()):
        by_key = report["tables"][start]
        names = [
            n
            for n in PANASONIC_ORDER
            if all(n in m and m[n]["coverage_2sigma_pct"] is not None for m in by_key.values())
        ]
        groups = _group_labels(list(by_key))
        coverage = {n: [by_key[k][n]["coverage_2sigma_pct"] for k in by_key] for n in names}
        nees = {n: [by_key[k][n]["nees"] for k in by_key] for n in names}
        _grouped_bars(axes[0, col], groups, coverage)
        axes[0, col].axhspan(lo, hi, color="tab:green", alpha=0.12, lw=0)
        axes[0, col].set_title(f"{label} start", fontsize=9)
        _grouped_bars(axes[1, col], groups, nees)
        axes[1, col].axhline(1.0, color="black", lw=0.8)
        axes[1, col].set_yscale("log")
        axes[1, col].set_xlabel("ambient temperature (degC)", fontsize=8)
    axes[0, 0].set_ylabel("2σ coverage (%)")
    axes[1, 0].set_ylabel("NEES")
    _legend_below(fig, axes[1, 0])
    title = f"Panasonic 18650PF: uncertainty (band: {lo:g}-{hi:g} % coverage; line: NEES 1)"
    fig.suptitle(title, fontsize=10, y=1.01)
    return _save(fig, path)


def _panasonic_panels(run: bm.BenchmarkRun, start: str, profile: str) -> list:
    """One trace panel per temperature: the first record of ``profile`` from ``start``."""
    _, batch, scores = run.evaluations[0]
    panels, seen = [], set()
    for name, record in run.report["records"].items():
        temperature = record["ambient_c"]
        if record["start"] != start or temperature in seen or not record["profile"].startswith(profile):
            continue
        seen.add(temperature)
        panels.append((f"{name} ({temperature:g} degC)", batch, scores, batch.names.index(name)))
    return panels


def panasonic_figures(run: bm.BenchmarkRun, out_dir: Path) -> list[str]:
    """SOC traces of one test drive per temperature from each start, RMSE and uncertainty per temperature."""
    files = []
    profile = run.report["settings"]["test_profiles"][0]
    for start, label in START_LABELS.items():
        panels = _panasonic_panels(run, start, profile)
        title = f"Panasonic 18650PF {profile}, {label} start"
        files.append(traces(panels, PANASONIC_ORDER, out_dir / f"panasonic_traces_{start}.png", title))
    files.append(panasonic_error_per_temperature(run.report, out_dir / "panasonic_rmse_per_temperature.png"))
    files.append(panasonic_coverage_nees(run.report, out_dir / "panasonic_coverage_nees.png"))
    return files
