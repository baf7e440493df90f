"""NASA PCoE data: counts, causal SOH, reference SOC, LOBO folds, Coulomb baseline."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data import nasa
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.coulomb import coulomb_count


@pytest.fixture(scope="module")
def all_cycles():
    return {cell: nasa.load_cell(cell) for cell in nasa.CELLS}


def test_counts(all_cycles):
    assert sum(len(c) for c in all_cycles.values()) == 636
    assert sum(len(r) for c in all_cycles.values() for r in c) == 185_721
    assert [len(all_cycles[c]) for c in nasa.CELLS] == [168, 168, 168, 132]


def test_current_sign_and_reference(all_cycles):
    rec = all_cycles["B0005"][0]
    assert np.median(rec.current_a) == pytest.approx(2.0, abs=0.05)  # discharge is positive
    assert rec.soc_true[0] == 1.0 and rec.soc_true[-1] == pytest.approx(0.0, abs=0.01)
    assert np.all(np.diff(rec.soc_true) <= 1e-3)


def test_causal_soh(all_cycles):
    cycles = all_cycles["B0006"]
    assert cycles[0].soh == 1.0
    for prev, cur in itertools.pairwise(cycles):
        assert cur.soh == pytest.approx(prev.meta["capacity_ah"] / 2.0)


def test_lobo_fold_is_chronological_and_excludes_test_cell():
    fold = nasa.lobo_fold("B0007")
    assert fold.train_cells == ("B0005", "B0006", "B0018")
    assert all(r.meta["cell"] != "B0007" for r in fold.fit + fold.val)
    assert len(fold.test) == 168
    for cell in fold.train_cells:
        fit = [r.meta["cycle"] for r in fold.fit if r.meta["cell"] == cell]
        val = [r.meta["cycle"] for r in fold.val if r.meta["cell"] == cell]
        assert max(fit) < min(val)
        assert len(fit) == round(0.8 * (len(fit) + len(val)))


def test_coulomb_counting_with_previous_capacity_is_the_design_baseline(all_cycles):
    records = [r for c in nasa.CELLS for r in all_cycles[c]]
    batch = SequenceBatch.from_records(records)
    profile = CellProfile.from_dict(
        {
            "capacity_ah": 2.0,
            "r0_ohm": 0.05,
            "r1_ohm": 0.05,
            "c1_farad": 1000.0,
            "temp_coeff_v_per_c": 0.0,
            "t_ref_c": 25.0,
            "ocv_soc": [0.0, 1.0],
            "ocv_v": [3.0, 4.2],
        }
    )
    per_cycle = metrics.per_sequence(batch, coulomb_count(batch, profile))
    macro, _ = metrics.macro_average(per_cycle, [r.meta["cell"] for r in records])
    assert 100 * macro == pytest.approx(0.399, abs=0.001)


def test_unknown_cell_is_named():
    with pytest.raises(ValueError, match="B9999"):
        nasa.lobo_fold("B9999")


def test_absolute_time_runs_on_across_cycles_and_holds_the_rests(all_cycles):
    """Each cycle's start stamp plus its own time: the gaps between cycles are the rests."""
    cycles = all_cycles["B0005"][:5]
    starts_s = nasa.cycle_start_ns("B0005")
    for previous, cycle in itertools.pairwise(cycles):
        before, now = nasa.absolute_time_s(previous), nasa.absolute_time_s(cycle)
        assert now[0] == pytest.approx(starts_s[cycle.meta["cycle"]] / 1e9 + cycle.time_s[0], abs=1e-3)
        assert now[0] - before[-1] == pytest.approx(cycle.rest_before_s, abs=1e-3)
        np.testing.assert_allclose(np.diff(now), np.diff(cycle.time_s), atol=2e-3)
