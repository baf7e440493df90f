"""Friedman, Kendall's W, Wilcoxon, Holm and rank-biserial against hand-computed and scipy values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from dosoc_ros.evaluation import stats


def test_friedman_of_identical_rankings_by_hand():
    # Four blocks, each ranking the methods 1, 2, 3: rank sums 4, 8, 12, so
    # chi2 = 12 / (n k (k + 1)) * sum(R^2) - 3 n (k + 1) = 0.25 * 224 - 48 = 8 and W = 8 / (4 * 2) = 1.
    scores = np.array([[0.1, 0.2, 0.3], [1.0, 2.0, 3.0], [0.5, 0.6, 0.9], [0.01, 0.02, 0.05]])
    result = stats.friedman(scores, ("a", "b", "c"))
    assert result.chi2 == pytest.approx(8.0)
    assert result.kendall_w == pytest.approx(1.0)
    assert result.mean_ranks == pytest.approx((1.0, 2.0, 3.0))
    assert result.p_value == pytest.approx(np.exp(-8.0 / 2.0))  # chi2 survival with 2 dof
    assert result.n_blocks == 4


def test_friedman_matches_scipy_and_w_is_a_proportion():
    rng = np.random.default_rng(3)
    for _ in range(20):
        scores = rng.gamma(2.0, 1.0, (30, 5)) + np.array([0.0, 0.3, 0.1, 0.6, 0.2])
        result = stats.friedman(scores, list("abcde"))
        chi2, p = sps.friedmanchisquare(*scores.T)
        assert result.chi2 == pytest.approx(chi2)
        assert result.p_value == pytest.approx(p)
        assert 0.0 <= result.kendall_w <= 1.0
        assert sum(result.mean_ranks) == pytest.approx(5 * 6 / 2)


def test_friedman_of_unrelated_rankings_gives_small_w():
    # Every method takes every rank equally often: no concordance at all.
    scores = np.array([[1, 2, 3], [2, 3, 1], [3, 1, 2]] * 4, dtype=float)
    result = stats.friedman(scores, ("a", "b", "c"))
    assert result.chi2 == pytest.approx(0.0)
    assert result.kendall_w == pytest.approx(0.0)
    assert result.p_value == pytest.approx(1.0)


def test_friedman_refuses_too_few_methods_and_bad_scores():
    with pytest.raises(ValueError, match="needs >= 3 methods"):
        stats.friedman(np.ones((5, 2)), ("a", "b"))
    with pytest.raises(ValueError, match="finite"):
        stats.friedman(np.array([[1.0, np.nan, 2.0], [1.0, 2.0, 3.0]]), ("a", "b", "c"))
    with pytest.raises(ValueError, match="method names"):
        stats.friedman(np.ones((5, 3)), ("a", "b"))


def test_holm_by_hand():
    # Sorted: 0.005 x 4 = 0.02, 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 = 0.04 -> max so far 0.06.
    adjusted = stats.holm([0.01, 0.04, 0.03, 0.005])
    np.testing.assert_allclose(adjusted, [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(stats.holm([0.5, 0.6]), [1.0, 1.0])
    np.testing.assert_allclose(stats.holm([0.02]), [0.02])


def test_holm_is_monotone_and_never_below_raw():
    rng = np.random.default_rng(0)
    p = rng.uniform(0.0, 0.2, 12)
    adjusted = stats.holm(p)
    order = np.argsort(p)
    assert np.all(adjusted >= p)
    assert np.all(np.diff(adjusted[order]) >= 0.0)
    assert np.all(adjusted <= 1.0)


def test_rank_biserial_by_hand():
    # b - a = [1, 2, 3, -1]; ranks of |d|: 1.5, 3, 4, 1.5; T+ = 8.5, T- = 1.5; r = 7 / 10.
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([2.0, 4.0, 6.0, 3.0])
    assert stats.rank_biserial(a, b) == pytest.approx(0.7)
    assert stats.rank_biserial(b, a) == pytest.approx(-0.7)
    assert stats.rank_biserial(a, a + 1.0) == pytest.approx(1.0)
    assert stats.rank_biserial(a, a) == 0.0


def test_rank_biserial_agrees_with_the_wilcoxon_statistic():
    rng = np.random.default_rng(1)
    a = rng.normal(1.0, 0.3, 30)
    b = a + rng.normal(0.2, 0.3, 30)
    t_small = sps.wilcoxon(a, b).statistic  # min(T+, T-) for the two-sided test
    total = 30 * 31 / 2
    r = stats.rank_biserial(a, b)
    assert r > 0.0
    assert (1.0 - r) * total / 2.0 == pytest.approx(t_small)


def test_pairwise_against_combines_wilcoxon_holm_and_reduction():
    rng = np.random.default_rng(2)
    best = rng.uniform(0.5, 1.0, 30)
    scores = np.column_stack([best, best + rng.uniform(0.1, 0.5, 30), best * 1.001 + rng.normal(0, 0.05, 30)])
    rows = stats.pairwise_against(scores, ("mine", "worse", "similar"), "mine")
    assert [r.other for r in rows] == ["worse", "similar"]
    raw = [sps.wilcoxon(best, scores[:, j]).pvalue for j in (1, 2)]
    np.testing.assert_allclose([r.p_value for r in rows], raw)
    np.testing.assert_allclose([r.p_holm for r in rows], stats.holm(raw))
    worse = rows[0]
    assert worse.rank_biserial == pytest.approx(1.0)
    assert worse.reduction_pct == pytest.approx(100.0 * (1.0 - best.mean() / scores[:, 1].mean()))
    assert worse.p_holm < 1e-6
    assert rows[1].p_holm > worse.p_holm
    assert worse.n_pairs == 30


def test_pairwise_with_all_ties_reports_no_difference():
    scores = np.ones((6, 2))
    (row,) = stats.pairwise_against(scores, ("a", "b"), "a")
    assert row.p_value == 1.0 and row.rank_biserial == 0.0
    with pytest.raises(ValueError, match="not among"):
        stats.pairwise_against(scores, ("a", "b"), "c")
