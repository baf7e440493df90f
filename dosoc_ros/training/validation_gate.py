"""The consistency test of the residual network's validation gate, chosen so that it can pass.

The gate keeps a network only if it lowers the validation SOC RMSE consistently. With many
validation records that is a one-sided Wilcoxon signed-rank test over the records' RMSE, the
rule the shipped models were gated by. But its smallest possible p is ``0.5 ** n`` for ``n``
records (0.25 for two), so with few records it can never pass and zeroes every network
however much it helps. Below :data:`MIN_WILCOXON_RECORDS` records the gate therefore tests
blocks of consecutive samples instead: each record is cut into blocks of about
``block_samples`` samples, and a paired bootstrap (blocks drawn with replacement within each
record, the same draws for both estimators) gives the one-sided p that the mean per-record
RMSE is not lowered. Blocks stand for independent stretches of a drive, so there must be at
least :data:`MIN_BLOCKS` of them; with fewer, no test can tell a gain from chance and
:func:`gate_problem` says so before any training.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Records from which the gate uses the Wilcoxon test over records (the synthetic set has 24).
MIN_WILCOXON_RECORDS = 10
#: Fewest blocks the bootstrap over blocks needs.
MIN_BLOCKS = 10
#: Bootstrap replicates; the smallest p the bootstrap can give is 1 / (replicates + 1).
BOOTSTRAP_REPLICATES = 2000
WILCOXON = "wilcoxon"
BLOCK_BOOTSTRAP = "block_bootstrap"


def consistency_test_for(n_records: int) -> str:
    """The consistency test the gate uses for ``n_records`` validation records."""
    return WILCOXON if n_records >= MIN_WILCOXON_RECORDS else BLOCK_BOOTSTRAP


def block_bounds(length: int, block_samples: int) -> list[np.ndarray]:
    """Sample indices of a record's ``length // block_samples`` blocks (at least one), nearly equal."""
    return np.array_split(np.arange(length), max(1, length // block_samples))


def count_blocks(lengths: list[int], block_samples: int) -> int:
    """How many blocks records of these lengths give."""
    return sum(max(1, n // block_samples) for n in lengths)


def gate_problem(lengths: list[int], block_samples: int, max_p: float) -> str | None:
    """Why the gate's consistency test could never pass on records of these lengths (None: it can)."""
    if max_p >= 1.0:
        return None  # the consistency test is off
    n = len(lengths)
    if consistency_test_for(n) == WILCOXON:
        if 0.5**n < max_p:
            return None
        return f"{n} records cannot give a Wilcoxon p below {max_p:g} (the smallest is {0.5**n:.2g})"
    blocks = count_blocks(lengths, block_samples)
    if blocks >= MIN_BLOCKS and max_p > 1.0 / (BOOTSTRAP_REPLICATES + 1):
        return None
    return (
        f"{n} record(s) of {sum(lengths):,} samples hold {blocks} block(s) of {block_samples} samples; "
        f"the gate's consistency test needs {MIN_WILCOXON_RECORDS} records (Wilcoxon over records) or "
        f"{MIN_BLOCKS} blocks (bootstrap over blocks): add validation files, give a smaller --val-block, "
        "or --max-val-p 1 to gate on the mean gain alone"
    )


def gate_note(lengths: list[int], block_samples: int) -> str | None:
    """One line saying that few records are tested by blocks (None when the Wilcoxon test is used)."""
    if consistency_test_for(len(lengths)) == WILCOXON:
        return None
    return (
        f"{len(lengths)} validation record(s), fewer than the {MIN_WILCOXON_RECORDS} a Wilcoxon test over "
        f"records needs: the validation gate tests {count_blocks(lengths, block_samples)} blocks of about "
        f"{block_samples} samples by a paired bootstrap instead"
    )


@dataclass(frozen=True)
class BlockErrors:
    """Per-block sums of squared error of two estimators, with each block's record and size."""

    record: np.ndarray
    sse_a: np.ndarray
    sse_b: np.ndarray
    count: np.ndarray

    @classmethod
    def from_errors(
        cls, errors_a: list[np.ndarray], errors_b: list[np.ndarray], block_samples: int
    ) -> BlockErrors:
        """Cut each record's error series (same lengths for ``a`` and ``b``) into blocks."""
        rows = []
        for r, (ea, eb) in enumerate(zip(errors_a, errors_b, strict=True)):
            for idx in block_bounds(len(ea), block_samples):
                rows.append((r, np.sum(ea[idx] ** 2), np.sum(eb[idx] ** 2), len(idx)))
        record, sse_a, sse_b, count = (np.array(c) for c in zip(*rows, strict=True))
        return cls(record.astype(np.int64), sse_a, sse_b, count.astype(np.float64))

    @property
    def n_blocks(self) -> int:
        return len(self.count)

    def improved(self) -> int:
        """Blocks where ``a`` errs less than ``b``."""
        return int(np.sum(self.sse_a < self.sse_b))

    def bootstrap_p(self, rng: np.random.Generator, replicates: int = BOOTSTRAP_REPLICATES) -> float:
        """One-sided p that ``a`` does not lower the mean per-record RMSE below ``b``'s."""
        mean_a = np.zeros(replicates)
        mean_b = np.zeros(replicates)
        records = np.unique(self.record)
        for r in records:
            blocks = np.flatnonzero(self.record == r)
            draw = blocks[rng.integers(0, len(blocks), size=(replicates, len(blocks)))]
            n = self.count[draw].sum(axis=1)
            mean_a += np.sqrt(self.sse_a[draw].sum(axis=1) / n)
            mean_b += np.sqrt(self.sse_b[draw].sum(axis=1) / n)
        not_lower = np.sum(mean_a >= mean_b)
        return float((1 + not_lower) / (replicates + 1))


def wilcoxon_less_p(errors_a: np.ndarray, errors_b: np.ndarray) -> float:
    """One-sided Wilcoxon signed-rank p-value that ``errors_a`` are smaller; 1 when all pairs tie."""
    from scipy import stats  # here, so that the command line starts without scipy.stats

    diff = np.asarray(errors_b, dtype=np.float64) - np.asarray(errors_a, dtype=np.float64)
    if not np.any(diff != 0.0):
        return 1.0
    return float(stats.wilcoxon(errors_a, errors_b, alternative="less").pvalue)
