"""SOC traces of several estimators against a reference, matched by stamp and split into cycles.

A recorded live run holds, per estimator, the SOC it published for each measurement stamp.
:func:`make_report` keeps the stamps that the reference and every estimator have, in stamp
order, and splits them into discharge cycles where the stamps jump by more than
``cycle_gap_s`` (the rest between cycles); :class:`Report` gives the RMSE over all samples
and the mean of the per-cycle RMSEs, and :func:`plot_report` draws the traces.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.estimation.metrics import rmse
from dosoc_ros.files import FileFormatError, atomic_write_bytes
from dosoc_ros.units import NS_PER_S

#: A stamp gap longer than this separates two discharge cycles.
CYCLE_GAP_S = 600.0


@dataclass(frozen=True)
class Report:
    """Matched samples and the RMSE of each estimator against the reference SOC."""

    stamps_ns: np.ndarray
    truth: np.ndarray
    estimates: dict[str, np.ndarray]
    cycles: list[np.ndarray]

    def rmse(self, label: str) -> float:
        return rmse(self.estimates[label], self.truth)

    def mean_cycle_rmse(self, label: str) -> float:
        return float(np.mean([rmse(self.estimates[label][c], self.truth[c]) for c in self.cycles]))

    def table(self) -> str:
        lines = [f"{'estimator':<14} {'RMSE %':>8} {'mean per-cycle RMSE %':>22}"]
        for label in self.estimates:
            lines.append(
                f"{label:<14} {100 * self.rmse(label):8.3f} {100 * self.mean_cycle_rmse(label):22.3f}"
            )
        return "\n".join(lines)


def make_report(
    truth: dict[int, float], estimates: dict[str, dict[int, float]], cycle_gap_s: float = CYCLE_GAP_S
) -> Report:
    """Samples (SOC by stamp in ns) that the truth and every estimator have, split into cycles."""
    common = set(truth)
    for trace in estimates.values():
        common &= set(trace)
    if not common:
        raise FileFormatError("the recorded run holds no sample with the truth and every estimate")
    stamps = np.array(sorted(common), dtype=np.int64)
    matched = {label: np.array([trace[s] for s in stamps]) for label, trace in estimates.items()}
    breaks = np.flatnonzero(np.diff(stamps) > cycle_gap_s * NS_PER_S) + 1
    cycles = np.split(np.arange(len(stamps)), breaks)
    return Report(stamps, np.array([truth[s] for s in stamps]), matched, cycles)


def plot_report(report: Report, path: Path, title: str) -> Path:
    """SOC traces against discharge time (cycles placed end to end), as a PNG written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    elapsed_h = np.zeros(len(report.stamps_ns))
    offset = 0.0
    for cycle in report.cycles:
        t = (report.stamps_ns[cycle] - report.stamps_ns[cycle[0]]) / 3.6e12
        elapsed_h[cycle] = offset + t
        offset += t[-1] + 0.05
    fig, ax = plt.subplots(figsize=(12, 4.5), dpi=110)
    ax.plot(elapsed_h, 100 * report.truth, color="black", lw=1.6, label="reference (Coulomb counting)")
    for label, soc in report.estimates.items():
        ax.plot(elapsed_h, 100 * soc, lw=0.9, label=f"{label}: RMSE {100 * report.rmse(label):.2f} %")
    ax.set_xlabel("discharge time, cycles end to end (h)")
    ax.set_ylabel("SOC (%)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buffer.getvalue())
