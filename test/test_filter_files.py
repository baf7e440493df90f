"""The files a live estimator starts from, without ROS: profile and Q/R pair, pack count, residual model."""

from __future__ import annotations

import pytest
import yaml

from dosoc_ros.estimation.filter_files import load_filter_files, load_pack
from dosoc_ros.estimation.residual_loading import gate_note, load_checked_residual
from dosoc_ros.files import FileFormatError


def test_a_qr_file_for_another_profile_is_refused():
    with pytest.raises(FileFormatError, match="optimised for cell profile"):
        load_filter_files("params/synthetic/cell.yaml", "params/nasa/qr.yaml")
    assert load_filter_files("params/nasa/cell.yaml", "params/nasa/qr.yaml").profile.name


def test_a_pack_file_count_must_match_a_given_n_cells(tmp_path):
    pipeline = load_filter_files("params/synthetic/cell.yaml", "")
    assert load_pack("", "params/synthetic/cell.yaml", 4, pipeline).n_cells == 4
    pack = tmp_path / "pack.yaml"
    pack.write_text(yaml.safe_dump({"cells": [{}, {}]}))
    assert load_pack(str(pack), "params/synthetic/cell.yaml", 1, pipeline).n_cells == 2
    with pytest.raises(FileFormatError, match="lists 2 cells, parameter n_cells is 3"):
        load_pack(str(pack), "params/synthetic/cell.yaml", 3, pipeline)


def test_an_unusable_residual_model_gives_the_reason_not_an_error(tmp_path):
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"not a model")
    model, reason = load_checked_residual(str(bad))
    assert model is None and str(bad) in reason
    assert gate_note(None, str(bad)) is None
