"""Peak memory of ``dosoc estimate`` on a large measurement CSV (issue 10, item 10).

The file mixes one long record with many short ones, the shape that padding every record to
the longest one made expensive (a 2.4 MB file with one 100k-row record and 99 short ones took
2.7 GB). ``dosoc estimate`` runs in a child process started by a small fresh interpreter, which
reads the child's peak resident set size from the kernel's accounting of that child alone
(``os.wait4``), so nothing the calling process holds counts. Target: 2 million rows under 300 MB.

Run ``python -m dosoc_ros.evaluation.bench.estimate_memory`` (``--help`` for the sizes); from
Python, :func:`measure` returns the figures and :func:`estimate_peak_rss_mb` the peak alone.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.paths import params_dir

#: The issue's target for a 2-million-row file, MB of peak resident memory.
TARGET_PEAK_RSS_MB = 300.0
#: The cell profile the file is made for and estimated with (the synthetic benchmark's).
CELL_FILE = params_dir() / "synthetic" / "cell.yaml"
#: Seconds between samples, and the rest between records (time runs on from one to the next).
SAMPLE_PERIOD_S = 1.0
REST_BETWEEN_RECORDS_S = 600.0
#: Amplitude (A) of the charge-neutral square wave on the mean current, and its period (samples).
PULSE_A = 0.5
PULSE_PERIOD = 120


@dataclass(frozen=True)
class FileShape:
    """A measurement file: ``n_rows`` in all, one record of ``long_rows``, the rest in ``short_rows``."""

    n_rows: int = 2_000_000
    long_rows: int = 200_000
    short_rows: int = 10_000

    def record_lengths(self) -> list[int]:
        """Rows of every record, the long one first."""
        rest = max(self.n_rows - self.long_rows, 0)
        lengths = [min(self.long_rows, self.n_rows)] + [self.short_rows] * (rest // self.short_rows)
        if rest % self.short_rows:
            lengths.append(rest % self.short_rows)
        return [n for n in lengths if n > 0]


#: Rows generated and written at once, so that this process stays small: a child's peak RSS
#: counts what it shared with its parent when it was forked.
WRITE_BLOCK_ROWS = 100_000


def record_blocks(profile: CellProfile, n: int, start_s: float) -> Iterator[dict[str, np.ndarray]]:
    """One discharge from 95 to 15 % SOC over ``n`` samples, in blocks: a pulsed current (positive
    on discharge) and the voltage of the profile's OCV less the R0 drop, at 25 degC."""
    mean_a = 0.8 * profile.capacity_ah * 3600.0 / (n * SAMPLE_PERIOD_S)
    discharged_as = 0.0
    for lo in range(0, n, WRITE_BLOCK_ROWS):
        k = np.arange(lo, min(lo + WRITE_BLOCK_ROWS, n))
        current_a = mean_a + np.where((k // (PULSE_PERIOD // 2)) % 2 == 0, PULSE_A, -PULSE_A)
        current_a[k == 0] = 0.0  # the record starts at rest
        charge_as = discharged_as + np.cumsum(current_a) * SAMPLE_PERIOD_S
        discharged_as = float(charge_as[-1])
        soc = np.clip(0.95 - charge_as / (3600.0 * profile.capacity_ah), 0.0, 1.0)
        temperature_c = np.full(len(k), 25.0)
        yield {
            "time_s": start_s + k * SAMPLE_PERIOD_S,
            "current_a": current_a,
            "voltage_v": profile.ocv_surface.value(soc, temperature_c) - profile.r0_ohm * current_a,
            "temperature_c": temperature_c,
        }


def write_file(path: Path, shape: FileShape, profile: CellProfile | None = None) -> Path:
    """Write the measurement CSV of ``shape`` (columns ``time_s, current_a, voltage_v,
    temperature_c, cycle``), a block of rows at a time."""
    profile = profile or CellProfile.load(CELL_FILE)
    start_s = 0.0
    with open(path, "w") as fh:
        fh.write("time_s,current_a,voltage_v,temperature_c,cycle\n")
        for cycle, n in enumerate(shape.record_lengths(), start=1):
            for cols in record_blocks(profile, n, start_s):
                table = np.column_stack([*cols.values(), np.full(len(cols["time_s"]), cycle)])
                np.savetxt(fh, table, fmt=("%.1f", "%.5f", "%.5f", "%.2f", "%d"), delimiter=",")
            start_s += (n - 1) * SAMPLE_PERIOD_S + REST_BETWEEN_RECORDS_S
    return path


#: Run by a fresh interpreter between this process and ``dosoc estimate``: it starts the command
#: given and prints the exit code, peak RSS (KiB) and wall seconds of that child alone.
LAUNCHER = """
import os, subprocess, sys, time
start = time.perf_counter()
child = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL)
_, status, usage = os.wait4(child.pid, 0)
print(os.waitstatus_to_exitcode(status), usage.ru_maxrss, time.perf_counter() - start)
"""


def peak_rss_mb(input_csv: Path, output_csv: Path, extra_args: tuple[str, ...] = ()) -> tuple[float, float]:
    """Peak resident memory (MB) and wall seconds of one ``dosoc estimate`` child process.

    The kernel's peak for a child also covers the memory of the process it was forked from
    (with vfork, that process's own peak), so a large caller (a benchmark suite that ran torch
    models) would be measured instead; a small fresh interpreter starts the child and reports it.
    """
    command = [sys.executable, "-m", "dosoc_ros.cli", "estimate", str(input_csv), "-o", str(output_csv)]
    command += ["--cell", str(CELL_FILE), *extra_args]
    done = subprocess.run([sys.executable, "-c", LAUNCHER, *command], capture_output=True, text=True)
    fields = done.stdout.split()
    if done.returncode != 0 or len(fields) != 3 or fields[0] != "0":
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"dosoc estimate failed (exit {fields[0] if fields else '?'}): {last}")
    return int(fields[1]) / 1024.0, float(fields[2])  # ru_maxrss is in KiB on Linux


def measure(shape: FileShape | None = None, workdir: Path | None = None) -> dict:
    """Write a file of ``shape`` (default: 2 million rows), estimate it, and report the peak RSS
    against :data:`TARGET_PEAK_RSS_MB` with the file's size and the run's wall time."""
    shape = shape or FileShape()
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        src = write_file(Path(tmp) / "large.csv", shape)
        size_mb = src.stat().st_size / 1e6
        rss_mb, seconds = peak_rss_mb(src, Path(tmp) / "soc.csv")
    return {
        "rows": shape.n_rows,
        "records": len(shape.record_lengths()),
        "longest_record_rows": max(shape.record_lengths()),
        "file_mb": round(size_mb, 1),
        "peak_rss_mb": round(rss_mb, 1),
        "seconds": round(seconds, 1),
        "target_mb": TARGET_PEAK_RSS_MB,
        "meets_target": rss_mb < TARGET_PEAK_RSS_MB,
    }


def estimate_peak_rss_mb(shape: FileShape | None = None) -> float:
    """The benchmark's figure alone: peak RSS (MB) of ``dosoc estimate`` on the 2-million-row file."""
    return float(measure(shape)["peak_rss_mb"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=FileShape.n_rows, help="rows in all")
    parser.add_argument("--long-rows", type=int, default=FileShape.long_rows, help="rows of the long record")
    parser.add_argument(
        "--short-rows", type=int, default=FileShape.short_rows, help="rows of each other record"
    )
    args = parser.parse_args(argv)
    result = measure(FileShape(args.rows, args.long_rows, args.short_rows))
    status = "meets" if result["meets_target"] else "MISSES"
    print(
        f"dosoc estimate on {result['rows']:,} rows ({result['records']} records, the longest "
        f"{result['longest_record_rows']:,} rows, {result['file_mb']} MB): peak RSS "
        f"{result['peak_rss_mb']} MB in {result['seconds']} s; {status} the target of "
        f"{TARGET_PEAK_RSS_MB:.0f} MB"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
