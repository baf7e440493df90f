"""Statistics of section 2.5: comparing SOC estimators over the same scenarios.

Scores are errors (lower is better) in a ``(n_blocks, n_methods)`` array: one row per
scenario (the block), one column per method. Rank 1 is the lowest error.

- Friedman test (``scipy.stats.friedmanchisquare``, which corrects for ties) and Kendall's
  coefficient of concordance ``W = chi2 / (n (k - 1))``, which uses the same tie correction.
- Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, two-sided, zero differences dropped)
  on paired scores, with Holm's step-down correction over the family of comparisons made
  (scipy has no Holm; statsmodels is not worth a dependency for six lines).
- Matched-pairs rank-biserial correlation (Kerby 2014): ``(T+ - T-) / (T+ + T-)`` over the
  ranks of the non-zero absolute differences; positive when the first method errs less.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class FriedmanResult:
    """Friedman chi-square, its p-value, Kendall's W and the mean rank of each method."""

    methods: tuple[str, ...]
    chi2: float
    p_value: float
    kendall_w: float
    mean_ranks: tuple[float, ...]
    n_blocks: int

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PairwiseResult:
    """One Wilcoxon comparison of ``method`` against ``other`` (differences ``other - method``)."""

    method: str
    other: str
    reduction_pct: float
    rank_biserial: float
    statistic: float
    p_value: float
    p_holm: float
    n_pairs: int

    def to_dict(self) -> dict:
        return asdict(self)


def _scores(scores: np.ndarray) -> np.ndarray:
    scores = np.asarray(scores, dtype=np.float64)
    if scores.ndim != 2:
        raise ValueError(f"scores must be (n_blocks, n_methods), got shape {scores.shape}")
    if not np.all(np.isfinite(scores)):
        raise ValueError("scores must be finite")
    return scores


def mean_ranks(scores: np.ndarray) -> np.ndarray:
    """Mean rank of each method over the blocks (1 = lowest error; ties share the mean rank)."""
    return stats.rankdata(_scores(scores), axis=1).mean(axis=0)


def friedman(scores: np.ndarray, methods: tuple[str, ...] | list[str]) -> FriedmanResult:
    """Friedman test and Kendall's W over blocks; needs at least 3 methods and 2 blocks."""
    scores = _scores(scores)
    n, k = scores.shape
    if k != len(methods):
        raise ValueError(f"{k} score columns but {len(methods)} method names")
    if k < 3 or n < 2:
        raise ValueError(f"the Friedman test needs >= 3 methods and >= 2 blocks, got {k} and {n}")
    chi2, p_value = stats.friedmanchisquare(*scores.T)
    return FriedmanResult(
        methods=tuple(methods),
        chi2=float(chi2),
        p_value=float(p_value),
        kendall_w=float(chi2 / (n * (k - 1))),
        mean_ranks=tuple(float(r) for r in mean_ranks(scores)),
        n_blocks=n,
    )


def holm(p_values: np.ndarray | list[float]) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values, in the input order, capped at 1."""
    p = np.asarray(p_values, dtype=np.float64)
    m = len(p)
    order = np.argsort(p, kind="stable")
    stepped = np.maximum.accumulate((m - np.arange(m)) * p[order])
    adjusted = np.empty(m)
    adjusted[order] = np.minimum(stepped, 1.0)
    return adjusted


def rank_biserial(errors_a: np.ndarray, errors_b: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation of ``b - a``: +1 when ``a`` errs less in every pair."""
    diff = np.asarray(errors_b, dtype=np.float64) - np.asarray(errors_a, dtype=np.float64)
    diff = diff[diff != 0.0]
    if diff.size == 0:
        return 0.0
    ranks = stats.rankdata(np.abs(diff))
    return float((ranks[diff > 0].sum() - ranks[diff < 0].sum()) / ranks.sum())


def wilcoxon_p(errors_a: np.ndarray, errors_b: np.ndarray) -> tuple[float, float]:
    """Two-sided Wilcoxon signed-rank statistic and p-value; ``(0, 1)`` when all pairs tie."""
    diff = np.asarray(errors_b, dtype=np.float64) - np.asarray(errors_a, dtype=np.float64)
    if not np.any(diff != 0.0):
        return 0.0, 1.0
    result = stats.wilcoxon(errors_a, errors_b)
    return float(result.statistic), float(result.pvalue)


def pairwise_against(
    scores: np.ndarray, methods: tuple[str, ...] | list[str], method: str
) -> list[PairwiseResult]:
    """``method`` against every other column: reduction of the mean, r_rb, Wilcoxon and Holm p."""
    scores = _scores(scores)
    methods = list(methods)
    if method not in methods:
        raise ValueError(f"method {method!r} is not among {methods}")
    mine = scores[:, methods.index(method)]
    others = [m for m in methods if m != method]
    raw = []
    for other in others:
        theirs = scores[:, methods.index(other)]
        statistic, p_value = wilcoxon_p(mine, theirs)
        reduction = 100.0 * (1.0 - mine.mean() / theirs.mean()) if theirs.mean() > 0 else float("nan")
        raw.append((other, reduction, rank_biserial(mine, theirs), statistic, p_value))
    adjusted = holm([r[4] for r in raw]) if raw else np.array([])
    return [
        PairwiseResult(method, other, float(red), r_rb, stat, p, float(p_adj), len(mine))
        for (other, red, r_rb, stat, p), p_adj in zip(raw, adjusted, strict=True)
    ]
