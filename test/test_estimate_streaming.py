"""``dosoc estimate`` in bounded memory gives, row for row and byte for byte, what the whole-file
path gave: every record padded into one batch and run by ``Pipeline.run`` (the code it replaced,
kept here as the reference). Tiny chunk, block and group sizes force every boundary the
streaming path has (time-step chunks, spool blocks, the pairwise charge sum, length groups)."""

from __future__ import annotations

import numpy as np
import pytest
from test_estimate_cli import scenario_columns, write_csv

from dosoc_ros.cli import main
from dosoc_ros.commands import estimate, estimate_run
from dosoc_ros.data import csv_stream, nasa
from dosoc_ros.data.csv_stream import Spool, _pairwise_sum
from dosoc_ros.data.csv_table import RecordSet, read_table, split_records, write_estimates
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.data.screening import SampleScreen, ScreenLimits
from dosoc_ros.estimation.pipeline import PipelineOutput
from dosoc_ros.paths import params_dir

SYN = params_dir() / "synthetic"
NASA_CELL = str(params_dir() / "nasa" / "cell.yaml")


def _per_row(time_s, recs: RecordSet, out: PipelineOutput, cycle) -> dict[str, np.ndarray]:
    """The whole-file path's spreading of per-sample results over all rows (held through rejected rows)."""
    n = len(time_s)
    values = {name: np.full(n, np.nan) for name in ("soc_ekf", "soc", "soc_std", "innovation_v")}
    source = {"soc_ekf": out.ekf.soc, "soc": out.soc, "soc_std": out.ekf.soc_std}
    cycle = np.zeros(n) if cycle is None else cycle
    for seq, rows in enumerate(recs.rows):
        in_record = np.flatnonzero(cycle == cycle[rows[0]])
        pos = np.searchsorted(rows, in_record, side="right") - 1
        covered = pos >= 0
        for name, arr in source.items():
            values[name][in_record[covered]] = arr[seq, pos[covered]]
        values["innovation_v"][rows] = out.ekf.innovation_v[seq, : len(rows)]
    return {"time_s": time_s, **values}


def whole_file(tmp_path, src, args: list[str]) -> bytes:
    """The output the whole-file path writes for ``dosoc estimate src ARGS``."""
    parsed = _parse(["estimate", str(src), "-o", str(tmp_path / "ref.csv"), *args])
    pipeline = estimate.load_estimate_pipeline(parsed)
    table = read_table(src)
    recs = split_records(
        table, pipeline.profile.capacity_ah, estimate.screen_limits(pipeline.profile, parsed)
    )
    out = pipeline.run(SequenceBatch.from_records(recs.records))
    columns = _per_row(table.columns["time_s"], recs, out, table.columns.get("cycle"))
    return write_estimates(tmp_path / "ref.csv", columns).read_bytes()


def _parse(argv):
    from dosoc_ros.cli import build_parser

    return build_parser().parse_args(argv)


def streamed(tmp_path, src, args: list[str]) -> bytes:
    out = tmp_path / "out.csv"
    assert main(["estimate", str(src), "-o", str(out), *args]) == 0
    return out.read_bytes()


@pytest.fixture
def tiny_chunks(monkeypatch):
    """Chunks of a few steps, small spool blocks and sums, groups of two records."""
    monkeypatch.setattr(estimate_run, "CHUNK_CELLS", 37)
    monkeypatch.setattr(estimate_run, "MAX_CHUNK_STEPS", 53)
    monkeypatch.setattr(estimate_run, "MAX_GROUP_RECORDS", 2)
    monkeypatch.setattr(csv_stream, "BLOCK_ROWS", 41)
    monkeypatch.setattr(csv_stream, "SUM_BLOCK", 64)


def nasa_columns(n_cycles: int = 4) -> dict[str, np.ndarray]:
    cycles = nasa.load_cell("B0006")[:n_cycles]
    cols = {
        k: np.concatenate([getattr(r, k) for r in cycles])
        for k in ("time_s", "current_a", "voltage_v", "temperature_c")
    }
    cols["time_s"] = cols["time_s"] + np.repeat(np.arange(n_cycles) * 1e5, [len(r) for r in cycles])
    cols["cycle"] = np.concatenate([np.full(len(r), i + 1) for i, r in enumerate(cycles)])
    return cols


def bad_rows(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """NaN, a repeated time, a voltage and a current out of range, a rejected first row."""
    cols = {k: v.astype(float).copy() for k, v in cols.items()}
    cols["voltage_v"][[0, 50, 51]] = [np.nan, np.nan, 9.0]
    cols["time_s"][80] = cols["time_s"][79]
    cols["current_a"][120] = 500.0
    return cols


def with_gaps(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Gaps longer than MAX_DT_S before row 53 (a tiny chunk's first step: the previous chunk's
    last time and current carried over) and row 200."""
    cols = {k: v.astype(float).copy() for k, v in cols.items()}
    cols["time_s"][53:] += 300.0
    cols["time_s"][200:] += 90.0
    return cols


CASES = {
    "synthetic, one record": (lambda: scenario_columns()[1], ["--cell", str(SYN / "cell.yaml")]),
    "synthetic, bad rows, Q/R": (
        lambda: bad_rows(scenario_columns()[1]),
        ["--cell", str(SYN / "cell.yaml"), "--qr", str(SYN / "qr.yaml")],
    ),
    "NASA cycles, causal SOH": (lambda: bad_rows(nasa_columns()), ["--cell", NASA_CELL]),
    "synthetic, gaps": (lambda: with_gaps(scenario_columns()[1]), ["--cell", str(SYN / "cell.yaml")]),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("chunked", [False, True], ids=["default sizes", "tiny chunks"])
def test_streamed_output_equals_the_whole_file_path(tmp_path, case, chunked, request):
    if chunked:
        request.getfixturevalue("tiny_chunks")
    make, args = CASES[case]
    src = write_csv(tmp_path / "in.csv", make())
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)


def test_records_of_mixed_length_in_groups_and_soc0_equal_the_whole_file_path(tmp_path, tiny_chunks):
    cols = nasa_columns(5)
    lengths = np.bincount(cols["cycle"].astype(int))[1:]
    keep = np.concatenate([np.arange(n) < (n if i % 2 else n // 5) for i, n in enumerate(lengths)])
    cols = {k: v[keep] for k, v in cols.items()}
    cols["soc0"] = np.where(np.r_[True, np.diff(cols["cycle"]) != 0], 1.0, np.nan)
    cols["soh"] = np.full(len(cols["cycle"]), np.nan)
    cols["soh"][cols["cycle"] == 3] = 0.93
    src = write_csv(tmp_path / "in.csv", cols)
    args = ["--cell", NASA_CELL]
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)


def test_interleaved_cycles_are_one_record_each_as_before(tmp_path, tiny_chunks):
    cols = nasa_columns(2)
    half = len(cols["cycle"]) // 4
    idx = np.r_[
        np.arange(half), np.flatnonzero(cols["cycle"] == 2), np.arange(half, np.sum(cols["cycle"] == 1))
    ]
    cols = {k: v[idx] for k, v in cols.items()}
    src = write_csv(tmp_path / "in.csv", cols)
    args = ["--cell", NASA_CELL]
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)


def two_scenarios(tmp_path):
    cols = {k: np.concatenate([v, v]) for k, v in scenario_columns(0)[1].items()}
    n = len(cols["time_s"]) // 2
    cols["time_s"][n:] += cols["time_s"][n - 1] + 10.0
    cols["cycle"] = np.r_[np.ones(n), np.full(n, 2)]
    return write_csv(tmp_path / "in.csv", cols)


def residual_args(model: str) -> list[str]:
    return ["--cell", str(SYN / "cell.yaml"), "--qr", str(SYN / "qr.yaml"), "--residual", str(SYN / model)]


@pytest.mark.parametrize("model", ["residual.pt", "residual_gru.pt"])
def test_residual_models_give_the_whole_file_path_estimates(tmp_path, model):
    src = two_scenarios(tmp_path)
    assert streamed(tmp_path, src, residual_args(model)) == whole_file(tmp_path, src, residual_args(model))


def test_a_held_model_is_held_by_dosoc_estimate_as_by_the_whole_file_path(tmp_path, tiny_chunks):
    import json

    import torch

    from dosoc_ros.estimation.residual import METADATA_ENTRY

    extra = {METADATA_ENTRY: ""}
    module = torch.jit.load(str(SYN / "residual_gru.pt"), _extra_files=extra)
    held = tmp_path / "held.pt"
    meta = {**json.loads(extra[METADATA_ENTRY]), "min_filter_soc_std": 0.026}
    torch.jit.save(module, str(held), _extra_files={METADATA_ENTRY: json.dumps(meta)})
    src = two_scenarios(tmp_path)
    args = [*residual_args("residual_gru.pt")[:-1], str(held)]
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)
    out = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    unheld = streamed(tmp_path, src, residual_args("residual_gru.pt"))
    assert unheld != (tmp_path / "ref.csv").read_bytes()
    assert np.any(out["soc"] == out["soc_ekf"]) and np.any(out["soc"] != out["soc_ekf"])


def test_a_bilstm_over_chunk_boundaries_differs_by_float32_rounding_only(tmp_path, tiny_chunks, monkeypatch):
    monkeypatch.setattr(estimate_run, "RESIDUAL_WHOLE_CELLS", 0)
    src = two_scenarios(tmp_path)
    streamed(tmp_path, src, residual_args("residual.pt"))
    whole_file(tmp_path, src, residual_args("residual.pt"))
    new, ref = (np.genfromtxt(tmp_path / f, delimiter=",", names=True) for f in ("out.csv", "ref.csv"))
    np.testing.assert_array_equal(new["soc_ekf"], ref["soc_ekf"])
    np.testing.assert_allclose(new["soc"], ref["soc"], rtol=0, atol=1e-8)
    assert np.any(new["soc"] != new["soc_ekf"])


def test_online_capacity_gives_the_whole_file_path_estimates(tmp_path, tiny_chunks):
    src = write_csv(tmp_path / "in.csv", nasa_columns(3))
    args = ["--cell", NASA_CELL, "--online-capacity"]
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)


@pytest.mark.parametrize("n", [1, 7, 64, 65, 129, 1000, 4097, 100_003])
@pytest.mark.parametrize("block", [8, 128, 1000])
def test_charge_is_summed_in_numpys_order(tmp_path, monkeypatch, n, block):
    monkeypatch.setattr(csv_stream, "SUM_BLOCK", block)
    values = np.random.default_rng(n).random(n) * 3.0
    spool = Spool(tmp_path / "s.f64", 1)
    spool.append(values[:, None])
    assert _pairwise_sum(lambda lo, hi: spool.read(lo, hi)[:, 0], 0, n) == float(np.sum(values))
    spool.close()


@pytest.mark.parametrize("seed", range(6))
def test_the_block_screen_is_the_sample_screen(seed):
    rng = np.random.default_rng(seed)
    n = 300
    time_s = np.cumsum(rng.uniform(0.5, 1.5, n))
    if seed % 2:  # repeated and backward times send the block down the sample-by-sample path
        time_s[rng.integers(0, n, 5)] = time_s[rng.integers(0, n, 5)]
    cols = [time_s, rng.normal(0, 8, n), rng.normal(3.7, 1.5, n), rng.normal(25, 40, n)]
    for col in cols:
        col[rng.integers(0, n, 4)] = rng.choice([np.nan, np.inf, -np.inf])
    limits = ScreenLimits(2.5, 4.5, 15.0, -20.0, 60.0)
    one, block = SampleScreen(limits), SampleScreen(limits)
    expected = [one.check(*sample) is None for sample in zip(*cols, strict=True)]
    got = np.concatenate([block.check_block(*(c[lo : lo + 64] for c in cols)) for lo in range(0, n, 64)])
    np.testing.assert_array_equal(got, expected)
    assert block.rejected == one.rejected and block.accepted == one.accepted
    assert block.last_time_s == one.last_time_s


def test_the_default_screen_keeps_the_deepest_dips_of_real_data(tmp_path, capsys):
    """NASA B0007 cycle 24 dips to 1.74 V under load: data, not a fault, so nothing is skipped."""
    cycle = nasa.load_cell("B0007")[23]
    assert cycle.voltage_v.min() < 1.75
    cols = {k: getattr(cycle, k) for k in ("time_s", "current_a", "voltage_v", "temperature_c")}
    src = write_csv(tmp_path / "in.csv", cols)
    args = ["--cell", NASA_CELL]
    assert streamed(tmp_path, src, args) == whole_file(tmp_path, src, args)
    assert "skipped" not in capsys.readouterr().err
