"""DO-EKFRes as one pipeline: estimator -> causal features -> residual correction.

The estimator is any registered one (:mod:`dosoc_ros.estimation.registry`; the DO-EKF by
default). :meth:`Pipeline.run` processes whole batches offline (tools, benchmarks, ``dosoc
estimate``); :class:`OnlineEstimator` processes one sample at a time for N cells (the
nodes). Both call the same estimator step, :meth:`FeatureState.step` and residual
model, and the correction is applied only once a full window of samples of the
current record exists (and, for a model that says ``min_filter_soc_std``, only where the
filter's own SOC std is at least that), so both give the same numbers for the same samples. The residual
network is the paper's windowed BiLSTM or a streaming one that carries its state per cell
(:mod:`~dosoc_ros.estimation.residual_streaming`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation import estimator as est
from dosoc_ros.estimation.capacity import CapacitySettings, RestCapacityEstimator
from dosoc_ros.estimation.estimator import EkfOutput, Estimator
from dosoc_ros.estimation.features import N_FEATURES, FeatureState, compute_features
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.registry import DEFAULT_ESTIMATOR, make_estimator

#: The cell selection of a one-cell window (:meth:`FeatureWindow._step_one`).
_FIRST_CELL = np.array([0])


class ResidualCorrector(Protocol):
    """What the pipeline needs of a residual model (see ``estimation.residual``); a model may
    also say ``min_filter_soc_std`` (:func:`held_where_known`), 0 when it does not."""

    window: int

    def correct(self, windows: np.ndarray) -> np.ndarray:
        """Corrections ``(n,)`` for feature windows ``(n, window, 14)``, already clipped."""
        ...


def hold_floor(residual: ResidualCorrector | None) -> float:
    """The filter SOC std below which ``residual``'s correction is held at zero (0: never)."""
    return float(getattr(residual, "min_filter_soc_std", 0.0))


def held_where_known(correction: np.ndarray, ekf_out: EkfOutput, floor: float) -> np.ndarray:
    """``correction``, set to zero in place where the filter's own SOC std
    (``ekf_out.filter_soc_std``, read only when ``floor`` is above 0) is below ``floor``.

    A filter that knows its SOC to better than the residual network's error (a known start,
    counted since) gains nothing from a correction; the network, trained mostly where the
    filter is unsure, can only pull it off. An estimator without a filter std (NaN) is not held.
    """
    if floor > 0.0:
        correction[ekf_out.filter_soc_std < floor] = 0.0
    return correction


@dataclass(frozen=True)
class PipelineOutput:
    """Offline results, each ``(n_sequences, n_steps)``; ``soc`` is the final estimate."""

    ekf: EkfOutput
    correction: np.ndarray
    soc: np.ndarray
    features: np.ndarray


class Pipeline:
    """A cell profile, filter settings, an estimator name and an optional residual model."""

    def __init__(
        self,
        profile: CellProfile,
        config: FilterConfig,
        residual: ResidualCorrector | None = None,
        estimator: str = DEFAULT_ESTIMATOR,
        capacity: CapacitySettings | None = None,
    ):
        self.profile = profile
        #: Online capacity (:mod:`.capacity`) of each record in :meth:`run`; None: the records' SOH.
        self.capacity = capacity
        self.config = config
        self.residual = residual
        self.estimator = estimator
        make_estimator(estimator, profile, config)  # an unknown name fails here, not at the first sample

    def make_estimator(self) -> Estimator:
        """A fresh estimator of this pipeline's kind, for its profile and settings."""
        return make_estimator(self.estimator, self.profile, self.config)

    def run(
        self, batch: SequenceBatch, soc0: np.ndarray | None = None, batch_size: int = 4096
    ) -> PipelineOutput:
        """Estimate every sample of every sequence of ``batch`` (with the profile's SOH forecast)."""
        batch = batch.forecast(self.profile)
        tracker = (
            None if self.capacity is None else RestCapacityEstimator(self.profile, batch.soh, self.capacity)
        )
        ekf_out = est.run(self.make_estimator(), batch, soc0=soc0, capacity=tracker)
        features = compute_features(batch, ekf_out)
        correction = np.zeros_like(ekf_out.soc)
        if self.residual is not None:
            correction = self.held(self._corrections(features, batch.mask, batch_size), ekf_out)
        lo, hi = self.config.soc_bounds
        return PipelineOutput(ekf_out, correction, np.clip(ekf_out.soc + correction, lo, hi), features)

    def held(self, correction: np.ndarray, ekf_out: EkfOutput) -> np.ndarray:
        """``correction`` held at zero where the filter knows better (:func:`held_where_known` at
        the residual's ``min_filter_soc_std``): every offline door applies it through here."""
        return held_where_known(correction, ekf_out, hold_floor(self.residual))

    def _corrections(self, features: np.ndarray, mask: np.ndarray, batch_size: int) -> np.ndarray:
        """The residual's corrections of every sample; the model's own whole-run path when it has one
        (chunked windows on every core, or whole records for a streaming network)."""
        correct_run = getattr(self.residual, "correct_run", None)
        if correct_run is not None:
            return correct_run(features, mask)
        w = self.residual.window
        correction = np.zeros(mask.shape)
        if features.shape[1] < w:
            return correction
        windows = np.lib.stride_tricks.sliding_window_view(features, w, axis=1)
        windows = np.moveaxis(windows, -1, 2)
        seq, end = np.nonzero(mask[:, w - 1 :])
        for start in range(0, len(seq), batch_size):
            s, e = seq[start : start + batch_size], end[start : start + batch_size]
            correction[s, e + w - 1] = self.residual.correct(np.ascontiguousarray(windows[s, e]))
        return correction

    def online(self, n_cells: int) -> OnlineEstimator:
        return OnlineEstimator(self, n_cells)


@dataclass(frozen=True)
class OnlineOutput:
    """One sample's estimates for every cell."""

    ekf: EkfOutput
    correction: np.ndarray
    soc: np.ndarray
    window_full: np.ndarray


class FeatureWindow:
    """Causal features of the last ``window`` samples of each cell's record, and their correction.

    The half of :class:`OnlineEstimator` after the EKF. The residual node uses it on its own,
    fed with the EKF outputs the EKF node publishes, so both nodes together compute what
    :meth:`Pipeline.run` computes offline. The correction is zero until a window is full.

    With a streaming residual network (``residual.streaming``) each cell also carries the
    network's state from the start of its record, advanced with every accepted sample, and
    the window is only the warm-up: corrections start once ``window`` samples are in. A state
    that turns non-finite (a bad input) restarts from zeros, so one bad sample cannot disable
    a cell's correction for the rest of the record.
    """

    #: Whether a single cell takes :meth:`_step_one` (a test sets it False to compare the paths).
    one_cell_shortcut = True

    def __init__(self, residual: ResidualCorrector | None, n_cells: int):
        self.residual = residual
        self.n_cells = n_cells
        self.features = FeatureState.zeros(n_cells)
        self.length = residual.window if residual is not None else 1
        self.streaming = bool(getattr(residual, "streaming", False))
        self.floor = hold_floor(residual)
        self.state = residual.initial_state(n_cells) if self.streaming else None
        # A ring without np.roll (which copies every window each sample): each sample is
        # written at ``head`` and ``head + length``, so a cell's last ``length`` samples are
        # always the contiguous slice ``[head, head + length)`` of its row, oldest first.
        self._ring = np.zeros((n_cells, 2 * self.length, N_FEATURES))
        self.head = np.zeros(n_cells, dtype=np.int64)
        self.filled = np.zeros(n_cells, dtype=np.int64)

    @property
    def window(self) -> np.ndarray:
        """Every cell's last ``length`` feature rows, oldest first, ``(n_cells, length, 14)``."""
        return self.windows_of(np.arange(self.n_cells))

    def windows_of(self, cells: np.ndarray) -> np.ndarray:
        """The windows of the given cells, oldest sample first (a view when they are aligned)."""
        heads = self.head[cells]
        if len(cells) == self.n_cells and np.all(heads == heads[0]):
            return self._ring[:, heads[0] : heads[0] + self.length]
        return self._ring[np.asarray(cells)[:, None], heads[:, None] + np.arange(self.length)]

    def reset(self, which: np.ndarray) -> None:
        """Begin a new record for the cells in ``which``: features and window start empty."""
        which = np.asarray(which, dtype=bool)
        self.features.reset(which)
        self.filled[which] = 0
        if self.state is not None:
            self.state[which] = 0.0

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        ekf_out: EkfOutput,
        active: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(correction, window_full)`` per cell after one sample of the ``active`` cells.

        The residual model runs once per call: on the windows of every full, active cell, or
        (streaming) one step of every active cell.
        """
        feats = self.features.step(voltage_v, current_a, temperature_c, dt_s, soh, ekf_out, active)
        if self.n_cells == 1 and self.one_cell_shortcut:
            correction, full = self._step_one(feats, bool(active[0]))
        else:
            correction, full = self._step_many(feats, active)
        return held_where_known(correction, ekf_out, self.floor), full

    def _step_many(self, feats: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` of any number of cells, after the features."""
        cells = np.flatnonzero(active)
        self._push(feats, cells)
        full = self.filled >= self.length
        correction = np.zeros(len(full))
        if self.streaming:
            self._stream(feats, cells, full, correction)
        elif self.residual is not None and np.any(full & active):
            idx = np.flatnonzero(full & active)
            correction[idx] = self.residual.correct(self.windows_of(idx))
        return correction, full

    def _step_one(self, feats: np.ndarray, active: bool) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step` of a single cell by plain indexing: the same values without the cell
        selections' numpy calls (each costs tens of microseconds in a node woken from sleep)."""
        correction = np.zeros(1)
        if active:
            self._push(feats, _FIRST_CELL)
        full = self.filled >= self.length
        if not active or self.residual is None:
            return correction, full
        if self.streaming:
            raw, state = self.residual.raw_step(feats, self.state)
            self.state[0] = state[0] if np.isfinite(state).all() else 0.0
            if full[0]:
                correction[0] = self.residual.checked(raw)[0]
        elif full[0]:
            correction[0] = self.residual.correct(self.windows_of(_FIRST_CELL))[0]
        return correction, full

    def _push(self, feats: np.ndarray, cells: np.ndarray) -> None:
        """Append the feature rows of ``cells`` to their rings (one cell by plain indexing)."""
        if len(cells) == 1 and self.n_cells == 1:
            pos = int(self.head[0])
            self._ring[0, pos] = self._ring[0, pos + self.length] = feats[0]
            self.head[0] = (pos + 1) % self.length
            self.filled[0] = min(int(self.filled[0]) + 1, self.length)
            return
        pos = self.head[cells]
        self._ring[cells, pos] = feats[cells]
        self._ring[cells, pos + self.length] = feats[cells]
        self.head[cells] = (pos + 1) % self.length
        self.filled[cells] = np.minimum(self.filled[cells] + 1, self.length)

    def _stream(self, feats: np.ndarray, cells: np.ndarray, full: np.ndarray, correction: np.ndarray) -> None:
        """Advance the streaming state of ``cells``; write the corrections of those past the warm-up."""
        if cells.size == 0:
            return
        raw, state = self.residual.raw_step(feats[cells], self.state[cells])
        if not np.isfinite(state).all():
            state[~np.isfinite(state).all(axis=1)] = 0.0
        self.state[cells] = state
        due = full[cells]
        correction[cells[due]] = self.residual.checked(raw[due])


class OnlineEstimator:
    """The pipeline for ``n_cells`` live streams: a filter, feature memory and window each."""

    def __init__(self, pipeline: Pipeline, n_cells: int):
        self.pipeline = pipeline
        self.n_cells = n_cells
        self.estimator = pipeline.make_estimator()
        self.windows = FeatureWindow(pipeline.residual, n_cells)
        self.started = np.zeros(n_cells, dtype=bool)

    @property
    def features(self) -> FeatureState:
        return self.windows.features

    @property
    def window(self) -> np.ndarray:
        return self.windows.window

    @property
    def filled(self) -> np.ndarray:
        return self.windows.filled

    def start_record(
        self,
        which: np.ndarray,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        rested: np.ndarray | bool = True,
    ) -> None:
        """Begin a new record (a discharge cycle) for the cells in ``which``, at their ``soh``.

        ``known`` marks cells whose ``soc0`` is known rather than guessed from the OCV (they
        start with the small variance ``p0_known_soc``).
        """
        which = np.asarray(which, dtype=bool)
        shape = (self.n_cells,)
        soc0, known, rested = (np.broadcast_to(x, shape) for x in (soc0, known, rested))
        if self.started.any():
            self.estimator.start(soc0, known, soh, which, rested)
        else:
            self.estimator.start(np.where(which, soc0, 0.5), known & which, soh, rested=rested)
        self.windows.reset(which)
        self.started |= which

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> OnlineOutput:
        """Advance the cells where ``active`` (default all) with one accepted sample each."""
        if not self.started.all():
            raise RuntimeError("start_record() must be called for every cell before step()")
        active = np.ones(self.n_cells, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        ekf_out = self.estimator.step(current_a, voltage_v, temperature_c, dt_s, soh, active)
        correction, full = self.windows.step(current_a, voltage_v, temperature_c, dt_s, soh, ekf_out, active)
        lo, hi = self.pipeline.config.soc_bounds
        return OnlineOutput(ekf_out, correction, np.clip(ekf_out.soc + correction, lo, hi), full)


def load_pipeline(
    cell_path: str,
    qr_path: str | None = None,
    residual_path: str | None = None,
    estimator: str = DEFAULT_ESTIMATOR,
) -> Pipeline:
    """The pipeline described by a cell profile, an optional Q/R file and residual model file.

    Without a Q/R file the filter uses the paper's theta0; without a residual model the
    pipeline's SOC is the estimator's SOC.
    """
    profile = CellProfile.load(cell_path)
    config = FilterConfig.load(qr_path) if qr_path else FilterConfig()
    residual = None
    if residual_path:
        from dosoc_ros.estimation.residual import load_residual  # torch only when needed

        residual = load_residual(residual_path)
    return Pipeline(profile, config, residual, estimator)
