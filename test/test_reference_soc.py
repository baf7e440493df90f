"""Training files without ``soc_true`` (a lab's test files): the reference SOC counted from a
known start (``--reference-soc0``), the fit it gives, and the refusals that name the problem."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from tiny_cells import cycle_columns, write_cycles

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.cli import main
from dosoc_ros.data.csv_table import read_table, split_records
from dosoc_ros.data.reference_soc import counted_reference, counted_soc
from dosoc_ros.files import FileFormatError


def write_csv(path, columns: dict[str, np.ndarray]):
    lines = [",".join(columns)] + [
        ",".join(f"{v:.9g}" for v in row) for row in zip(*columns.values(), strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def lab_file(path, ambient_c=25.0, cycles=2, seed=1, drop=("soc_true",), **extra):
    """A tiny synthetic test file as a lab writes it: no reference SOC column."""
    columns = {k: v for k, v in cycle_columns(ambient_c, cycles, seed).items() if k not in drop}
    return write_csv(path, {**columns, **extra})


def test_the_count_is_the_charge_over_the_capacity_from_the_start(tmp_path):
    record = split_records(read_table(write_cycles(tmp_path / "a.csv", 25.0)), 2.0).records[0]
    soc = counted_soc(record, 1.0, 2.0)
    charge_ah = np.sum(record.current_a[1:] * np.diff(record.time_s)) / 3600.0
    assert soc[0] == 1.0 and soc[-1] == pytest.approx(1.0 - charge_ah / 2.0, abs=1e-12)
    # the synthetic cell's own SOC runs on its q_eff, a little below the rating: within 0.05
    assert np.max(np.abs(soc - record.soc_true)) < 0.05


def test_a_count_beyond_the_range_names_the_record_and_what_to_give(tmp_path):
    record = split_records(read_table(write_cycles(tmp_path / "a.csv", 25.0)), 2.0).records[0]
    with pytest.raises(FileFormatError) as exc:
        counted_reference(record, 1.0, 1.0)
    message = str(exc.value)
    assert message.startswith("record a_c1: the reference SOC counted from 1 against 1 Ah reaches -0.7")
    assert (
        "(net 1.7" in message
        and "Ah discharged by then)" in message
        and "does not start at SOC 1" in message
        and "capacity is not the cell's" in message
    )
    # charge positive: the count climbs from a full start
    with pytest.raises(FileFormatError, match=r"reaches 1\.8"):
        counted_reference(dataclasses.replace(record, current_a=-record.current_a), 1.0, 2.0)


def test_identify_without_soc_true_asks_for_the_start_and_then_fits_what_the_reference_gives(
    tmp_path, capsys
):
    lab = lab_file(tmp_path / "lab.csv")
    out = tmp_path / "cell.yaml"
    assert main(["identify", "--train", str(lab), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "lab.csv: no soc_true column" in err and "--reference-soc0 1" in err

    assert main(["identify", "--train", str(lab), "--reference-soc0", "1", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert (
        "note: no soc_true in 1 file(s) (" in err
        and "counted from 1 (or the record's soc0) against 2 Ah" in err
    )
    assert "'reference_soc': {'counted_from': 1.0" in out.read_text()
    with_truth = tmp_path / "truth.yaml"
    assert (
        main(
            ["identify", "--train", str(write_cycles(tmp_path / "t.csv", 25.0, 2, 1)), "-o", str(with_truth)]
        )
        == 0
    )
    counted, truth = CellProfile.load(out), CellProfile.load(with_truth)
    assert counted.r0_ohm == pytest.approx(truth.r0_ohm, rel=0.05)
    soc = np.linspace(0.2, 0.9, 15)
    # the count runs on the rating, the truth on q_eff: their OCV differs by that 4 % of SOC at most
    ocv = [np.interp(soc, p.ocv_soc, p.ocv_v) for p in (counted, truth)]
    assert np.max(np.abs(ocv[0] - ocv[1])) < 0.02


def test_a_soc0_column_sets_each_record_start_and_auto_capacity_is_refused(tmp_path, capsys):
    n = len(cycle_columns(25.0, 1, 1)["time_s"])
    lab = lab_file(tmp_path / "lab.csv", cycles=1, soc0=np.r_[0.9, np.full(n - 1, np.nan)])
    record = split_records(read_table(lab), 2.0).records[0]
    assert counted_reference(record, 1.0, 2.0).soc_true[0] == pytest.approx(0.9)
    args = ["identify", "--train", str(lab), "--reference-soc0", "1", "-o", str(tmp_path / "c.yaml")]
    assert main([*args, "--capacity-ah", "auto"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--capacity-ah auto" in err and "give the capacity in Ah" in err


def test_a_record_counted_from_a_full_start_that_starts_under_load_is_warned_about(tmp_path, capsys):
    columns = {k: v for k, v in cycle_columns(25.0, 1, 1).items() if k != "soc_true"}
    assert abs(columns["current_a"][0]) < 0.05  # the test file starts rested: no warning
    assert main(["identify", "--train", str(write_csv(tmp_path / "a.csv", columns)), "--reference-soc0", "1",
                 "-o", str(tmp_path / "a.yaml")]) == 0  # fmt: skip
    assert "start under load" not in capsys.readouterr().err
    loaded = int(np.argmax(np.abs(columns["current_a"]) > 0.5)) + 50
    cut = write_csv(tmp_path / "cut.csv", {k: v[loaded:] for k, v in columns.items()})
    main(["identify", "--train", str(cut), "--reference-soc0", "1", "-o", str(tmp_path / "c.yaml")])
    err = capsys.readouterr().err
    assert "warning: 1 record(s) (cut_c1) start under load, where --reference-soc0 1 counts them from" in err
