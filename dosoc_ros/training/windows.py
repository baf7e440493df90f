"""Causal training windows for the residual network, drawn from DO-EKF runs of records.

A window ending at sample ``k`` holds the features of samples ``k - W + 1 .. k`` of one
record, and its target is ``clip(SOC_true[k] - SOC_DO[k], -c, c)``: exactly what
:meth:`Pipeline.run` feeds the network at sample ``k``. The features are computed once
per record set by the shared pipeline; windows are views gathered per mini-batch, so a
full stride-1 epoch never materialises all windows at once.

A streaming network trains on whole records instead (:meth:`WindowSet.records`): every
sample from the ``window``-th on is a target, the same samples the windows end at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.pipeline import Pipeline


@dataclass(frozen=True)
class WindowSet:
    """Features ``(n_seq, n_steps, 14)`` float32, targets ``(n_seq, n_steps)`` and valid lengths."""

    features: np.ndarray
    target: np.ndarray
    length: np.ndarray
    window: int

    @classmethod
    def from_records(
        cls, records: list[Record], profile: CellProfile, config: FilterConfig, window: int, clip: float
    ) -> WindowSet:
        """Run the DO-EKF over ``records`` (all need ``soc_true``) and keep features and targets."""
        missing = [r.name for r in records if r.soc_true is None]
        if missing:
            raise ValueError(f"records without soc_true cannot train the residual network: {missing[:5]}")
        batch = SequenceBatch.from_records(records)
        out = Pipeline(profile, config).run(batch)
        target = np.clip(batch.soc_true - out.ekf.soc, -clip, clip)
        return cls(out.features.astype(np.float32), target.astype(np.float32), batch.length, window)

    @property
    def n_windows(self) -> int:
        """Windows at stride 1 (every sample with ``window`` samples of its record behind it)."""
        return int(np.maximum(self.length - self.window + 1, 0).sum())

    def ends(self, stride: int = 1, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(sequence, end sample)`` of every ``stride``-th window of each record.

        With ``rng`` each record starts at a random offset in ``[0, stride)``, so successive
        epochs see different windows and together cover all of them.
        """
        seqs, ends = [], []
        for seq, n in enumerate(self.length):
            offset = int(rng.integers(stride)) if rng is not None else 0
            e = np.arange(self.window - 1 + offset, n, stride)
            seqs.append(np.full(len(e), seq))
            ends.append(e)
        if not seqs:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(seqs).astype(np.int64), np.concatenate(ends).astype(np.int64)

    def gather(self, seq: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Windows ``(n, window, 14)`` and targets ``(n,)`` for the given ends."""
        offsets = np.arange(-self.window + 1, 1)
        steps = end[:, None] + offsets[None, :]
        return self.features[seq[:, None], steps], self.target[seq, end]

    def samples(self) -> np.ndarray:
        """Feature rows of every sample inside some window ``(n, 14)``: what the scaling is fitted on."""
        used = np.where(self.length >= self.window, self.length, 0)
        mask = np.arange(self.features.shape[1])[None, :] < used[:, None]
        return self.features[mask]

    def due(self) -> np.ndarray:
        """``(n_seq, n_steps)``: samples with ``window`` samples of their record behind them."""
        steps = np.arange(self.features.shape[1])[None, :]
        return (steps >= self.window - 1) & (steps < self.length[:, None])

    def records(self, seq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Features ``(n, T, 14)``, targets ``(n, T)`` and the due mask of records ``seq``, cut to the
        longest of them (``T``)."""
        n_steps = int(self.length[seq].max())
        return self.features[seq, :n_steps], self.target[seq, :n_steps], self.due()[seq, :n_steps]
