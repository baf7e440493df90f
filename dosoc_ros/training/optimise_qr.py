"""DO-EKF: offline optimisation of the EKF noise covariances (section 2.3.2).

Adam on ``theta`` (log q_SOC, log q_Vrc, log r, and for the SOH-adaptive form three more)
with forward finite differences: each epoch is one batched filter pass over the training
sequences once at ``theta`` and once per perturbed ``theta + h e_i``, all as rows of one
batch, plus a pass over the validation sequences. ``grad="exact"`` replaces the differences
with autograd through the same EKF kernel run on torch tensors. The ``theta`` with the lowest
validation RMSE is kept; training stops after ``patience`` epochs without an improvement
larger than ``min_delta``. The result also holds the validation RMSE of the paper's theta0,
so that a fit which ends where it started says so.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from array_api_compat import array_namespace

from dosoc_ros.cell.ecm import EffectiveParams
from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation.ekf import BatchEkf, iterate_ekf
from dosoc_ros.estimation.filter_config import FilterConfig
from dosoc_ros.estimation.noise import THETA0, NoiseModel


@dataclass(frozen=True)
class AdamSettings:
    """Optimiser settings; the defaults are the paper's."""

    learning_rate: float = 0.035
    beta1: float = 0.9
    beta2: float = 0.999
    eps: float = 1e-8
    max_epochs: int = 160
    patience: int = 25
    min_delta: float = 1e-6
    fd_step: float = 1e-4


#: Relative validation gain over theta0 below which a fit is reported as having found nothing.
MIN_USEFUL_GAIN = 0.02


@dataclass
class QrResult:
    """Best ``theta`` and the optimisation history, with the validation RMSE of the paper's theta0
    (the plain EKF the fit must beat) and of the optimiser's start."""

    theta: np.ndarray
    val_rmse: float
    train_rmse: float
    best_epoch: int
    epochs: int
    seconds: float
    history: list[dict] = field(default_factory=list)
    theta0_val_rmse: float = float("nan")

    @property
    def gain_over_theta0(self) -> float:
        """Relative validation RMSE reduction against theta0 (positive: the fit is better)."""
        return 1.0 - self.val_rmse / self.theta0_val_rmse if self.theta0_val_rmse > 0.0 else 0.0

    @property
    def theta_shift(self) -> float:
        """Largest move of any entry of ``theta`` from the optimiser's start (log space)."""
        start = np.asarray(self.history[0]["theta"]) if self.history else self.theta
        return float(np.max(np.abs(np.asarray(self.theta) - start)))

    def found_nothing(self, min_gain: float = MIN_USEFUL_GAIN) -> bool:
        """Whether the fit is less than ``min_gain`` better than theta0 on validation."""
        return self.gain_over_theta0 < min_gain


GRAD_METHODS = ("fd", "exact")
INIT_METHODS = ("theta0", "grid")
#: Coarse grid for ``init="grid"``: log q_SOC, log q_Vrc, log r.
GRID_AXES = (np.linspace(-24.0, -8.0, 9), np.linspace(-20.0, -8.0, 7), np.linspace(-12.0, 4.0, 9))
GRID_MAX_SEQUENCES = 32
_MAX_ROWS = 8192


def initial_theta(adaptive: bool) -> np.ndarray:
    """The paper's theta0, with zero SOH slopes for the adaptive form."""
    return np.r_[THETA0, np.zeros(3)] if adaptive else np.array(THETA0)


def sequence_rmse(ekf: BatchEkf, batch: SequenceBatch, theta) -> np.ndarray:
    """Per-sequence SOC RMSE for per-row ``theta`` (numpy, or torch to keep gradients)."""
    xp = array_namespace(theta)
    truth = xp.asarray(batch.soc_true)
    mask = xp.asarray(batch.mask, dtype=truth.dtype)
    sq = xp.zeros(batch.n_sequences, dtype=truth.dtype)
    for k, out in enumerate(iterate_ekf(ekf, batch, theta=theta)):
        sq = sq + mask[:, k] * (out.soc - truth[:, k]) ** 2
    return xp.sqrt(sq / xp.asarray(batch.length, dtype=truth.dtype))


def grid_start(ekf: BatchEkf, batch: SequenceBatch, adaptive: bool) -> np.ndarray:
    """The best point of :data:`GRID_AXES` on (up to 32 of) the training sequences."""
    pick = np.unique(
        np.linspace(0, batch.n_sequences - 1, min(GRID_MAX_SEQUENCES, batch.n_sequences)).astype(int)
    )
    sub = batch.take(pick)
    grid = np.stack(np.meshgrid(*GRID_AXES, indexing="ij"), axis=-1).reshape(-1, 3)
    per_chunk = max(1, _MAX_ROWS // len(pick))
    scores = []
    for start in range(0, len(grid), per_chunk):
        chunk = grid[start : start + per_chunk]
        rows = sub.take(np.tile(np.arange(len(pick)), len(chunk)))
        rmse = sequence_rmse(ekf, rows, np.repeat(chunk, len(pick), axis=0))
        scores.append(rmse.reshape(len(chunk), len(pick)).mean(axis=1))
    best = grid[int(np.argmin(np.concatenate(scores)))]
    return np.r_[best, np.zeros(3)] if adaptive else best


class RepeatedRunProfile:
    """A cell profile that remembers the ECM parameters it gave for each (temperature, SOH) row.

    The optimiser filters the same records once per epoch, so every step asks again for the
    parameters it asked for an epoch before; the answers are the profile's own, bit for bit.
    Everything else is the wrapped profile's.
    """

    def __init__(self, profile: CellProfile):
        self._profile = profile
        self._memo: dict[tuple, EffectiveParams] = {}

    def __getattr__(self, name: str):
        return getattr(self._profile, name)

    def effective(self, temperature_c, soh, xp=np) -> EffectiveParams:
        if xp is not np:
            return self._profile.effective(temperature_c, soh, xp)
        temperature_c, soh = np.asarray(temperature_c, dtype=np.float64), np.asarray(soh, dtype=np.float64)
        key = (temperature_c.shape, temperature_c.tobytes(), soh.shape, soh.tobytes())
        params = self._memo.get(key)
        if params is None:
            params = self._memo[key] = self._profile.effective(temperature_c, soh)
        return params


class FiniteDifferencePass:
    """An epoch's rows in one batch, built once: training at theta and at each ``theta + h e_i``,
    validation at theta; each call is a single filter pass over all of them.
    """

    def __init__(self, train: SequenceBatch, val: SequenceBatch, n_params: int, step: float):
        self.n_train, self.n_val, self.k, self.step = train.n_sequences, val.n_sequences, n_params, step
        self.batch = SequenceBatch.concat([train.take(np.tile(np.arange(self.n_train), n_params + 1)), val])
        self._filters: tuple[BatchEkf, BatchEkf] | None = None

    def __call__(self, ekf: BatchEkf, theta: np.ndarray) -> tuple[float, np.ndarray, float]:
        """Training loss, its forward-difference gradient and the validation RMSE at ``theta``."""
        rows = np.vstack([theta, theta + self.step * np.eye(self.k)])
        per_row = np.vstack([np.repeat(rows, self.n_train, 0), np.repeat(theta[None], self.n_val, 0)])
        rmse = sequence_rmse(self._repeating(ekf), self.batch, per_row)
        n_fd = (self.k + 1) * self.n_train
        losses = rmse[:n_fd].reshape(self.k + 1, self.n_train).mean(axis=1)
        return float(losses[0]), (losses[1:] - losses[0]) / self.step, float(rmse[n_fd:].mean())

    def _repeating(self, ekf: BatchEkf) -> BatchEkf:
        """``ekf`` on a :class:`RepeatedRunProfile` of its profile, kept from epoch to epoch."""
        if self._filters is None or self._filters[0] is not ekf:
            repeating = copy.copy(ekf)
            repeating.profile = RepeatedRunProfile(ekf.profile)
            self._filters = (ekf, repeating)
        return self._filters[1]


def _exact_losses(ekf, train: SequenceBatch, theta: np.ndarray) -> tuple:
    """Training loss and its exact gradient by autograd through the same EKF kernel in torch."""
    import torch

    leaf = torch.tensor(theta, dtype=torch.float64, requires_grad=True)
    loss = sequence_rmse(ekf, train, leaf.expand(train.n_sequences, -1)).mean()
    loss.backward()
    return float(loss.detach()), leaf.grad.numpy().copy()


def optimise_qr(
    profile: CellProfile,
    train: list[Record],
    val: list[Record],
    adaptive: bool = False,
    config: FilterConfig | None = None,
    settings: AdamSettings | None = None,
    theta0: np.ndarray | None = None,
    grad: str = "fd",
    init: str = "theta0",
    progress: Callable[[dict], None] | None = None,
) -> QrResult:
    """Fit ``theta`` on ``train``, selecting by RMSE on ``val`` (both need ``soc_true``).

    ``grad``: ``"fd"`` (the paper's forward differences) or ``"exact"`` (autograd).
    ``init``: ``"theta0"`` (the paper's start) or ``"grid"`` (best point of a coarse grid).
    """
    settings = settings or AdamSettings()
    config = config or FilterConfig()
    if grad not in GRAD_METHODS:
        raise ValueError(f"grad must be one of {GRAD_METHODS}, got {grad!r}")
    if init not in INIT_METHODS:
        raise ValueError(f"init must be one of {INIT_METHODS}, got {init!r}")
    for name, records in (("training", train), ("validation", val)):
        if not records:
            raise ValueError(f"optimise_qr: no {name} records")
        missing = [r.name for r in records if r.soc_true is None]
        if missing:
            raise ValueError(f"optimise_qr: {name} records without soc_true: {missing[:5]}")
    train_batch = SequenceBatch.from_records(train).forecast(profile)
    val_batch = SequenceBatch.from_records(val).forecast(profile)
    ekf = BatchEkf.from_config(
        profile, dataclasses.replace(config, noise=NoiseModel(initial_theta(adaptive)))
    )
    start = time.perf_counter()
    if theta0 is not None:
        theta = np.array(theta0, dtype=np.float64)
    elif init == "grid":
        theta = grid_start(ekf, train_batch, adaptive)
    else:
        theta = initial_theta(adaptive)
    k = len(theta)
    fd_pass = FiniteDifferencePass(train_batch, val_batch, k, settings.fd_step) if grad == "fd" else None
    m, v = np.zeros(k), np.zeros(k)
    best = (np.inf, theta.copy(), np.inf, 0)
    stale, epoch = 0, 0
    history: list[dict] = []
    for epoch in range(1, settings.max_epochs + 1):
        if grad == "fd":
            train_loss, gradient, val_rmse = fd_pass(ekf, theta)
        else:
            train_loss, gradient = _exact_losses(ekf, train_batch, theta)
            val_rows = np.repeat(theta[None], val_batch.n_sequences, axis=0)
            val_rmse = float(sequence_rmse(ekf, val_batch, val_rows).mean())
        history.append(
            {"epoch": epoch, "theta": theta.tolist(), "train_rmse": train_loss, "val_rmse": val_rmse}
        )
        if progress is not None:
            progress(history[-1])
        if val_rmse < best[0] - settings.min_delta:
            best, stale = (val_rmse, theta.copy(), train_loss, epoch), 0
        else:
            stale += 1
            if stale >= settings.patience:
                break
        m = settings.beta1 * m + (1 - settings.beta1) * gradient
        v = settings.beta2 * v + (1 - settings.beta2) * gradient**2
        m_hat = m / (1 - settings.beta1**epoch)
        v_hat = v / (1 - settings.beta2**epoch)
        theta = theta - settings.learning_rate * m_hat / (np.sqrt(v_hat) + settings.eps)
    if theta0 is None and init == "theta0":
        theta0_val = history[0]["val_rmse"]
    else:
        rows = np.repeat(initial_theta(adaptive)[None], val_batch.n_sequences, axis=0)
        theta0_val = float(sequence_rmse(ekf, val_batch, rows).mean())
    return QrResult(
        theta=best[1],
        val_rmse=best[0],
        train_rmse=best[2],
        best_epoch=best[3],
        epochs=epoch,
        seconds=time.perf_counter() - start,
        history=history,
        theta0_val_rmse=theta0_val,
    )
