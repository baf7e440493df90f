"""DO-EKF: offline optimisation of the EKF noise covariances (section 2.3.2).

Adam on ``theta`` (log q_SOC, log q_Vrc, log r, and for the SOH-adaptive form three more)
with forward finite differences. Each epoch is one batched filter pass: the training
sequences once at ``theta`` and once per perturbed ``theta + h e_i``, plus the validation
sequences at ``theta``, all as rows of one batch. The ``theta`` with the lowest
validation RMSE is kept; training stops after ``patience`` epochs without an improvement
larger than ``min_delta``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dosoc_ros.cell.profile import CellProfile
from dosoc_ros.data.records import Record, SequenceBatch
from dosoc_ros.estimation import metrics
from dosoc_ros.estimation.ekf import BatchEkf, run_ekf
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


@dataclass
class QrResult:
    """Best ``theta`` and the optimisation history."""

    theta: np.ndarray
    val_rmse: float
    train_rmse: float
    best_epoch: int
    epochs: int
    seconds: float
    history: list[dict] = field(default_factory=list)


def initial_theta(adaptive: bool) -> np.ndarray:
    """The paper's theta0, with zero SOH slopes for the adaptive form."""
    return np.r_[THETA0, np.zeros(3)] if adaptive else np.array(THETA0)


def optimise_qr(
    profile: CellProfile,
    train: list[Record],
    val: list[Record],
    adaptive: bool = False,
    config: FilterConfig | None = None,
    settings: AdamSettings | None = None,
    theta0: np.ndarray | None = None,
    progress: Callable[[dict], None] | None = None,
) -> QrResult:
    """Fit ``theta`` on ``train``, selecting by RMSE on ``val`` (both need ``soc_true``)."""
    settings = settings or AdamSettings()
    config = config or FilterConfig()
    for name, records in (("training", train), ("validation", val)):
        if not records:
            raise ValueError(f"optimise_qr: no {name} records")
        missing = [r.name for r in records if r.soc_true is None]
        if missing:
            raise ValueError(f"optimise_qr: {name} records without soc_true: {missing[:5]}")
    theta = np.array(initial_theta(adaptive) if theta0 is None else theta0, dtype=np.float64)
    k = len(theta)
    train_batch = SequenceBatch.from_records(train)
    val_batch = SequenceBatch.from_records(val)
    n_train = train_batch.n_sequences
    batch = SequenceBatch.concat([train_batch.take(np.tile(np.arange(n_train), k + 1)), val_batch])
    ekf = BatchEkf(profile, NoiseModel(theta), config.soc_bounds, config.p0)
    soc0 = ekf.initial_soc(batch.voltage_v[:, 0], batch.current_a[:, 0], batch.temperature_c[:, 0], batch.soh)

    m = np.zeros(k)
    v = np.zeros(k)
    best = (np.inf, theta.copy(), np.inf, 0)
    stale = 0
    history: list[dict] = []
    start = time.perf_counter()
    epoch = 0
    for epoch in range(1, settings.max_epochs + 1):
        rows = np.vstack([theta, theta + settings.fd_step * np.eye(k)])
        per_row = np.vstack(
            [np.repeat(rows, n_train, axis=0), np.repeat(theta[None], val_batch.n_sequences, axis=0)]
        )
        out = run_ekf(ekf, batch, soc0=soc0, theta=per_row)
        rmse = metrics.per_sequence(batch, out.soc)
        losses = rmse[: (k + 1) * n_train].reshape(k + 1, n_train).mean(axis=1)
        val_rmse = float(rmse[(k + 1) * n_train :].mean())
        history.append(
            {"epoch": epoch, "theta": theta.tolist(), "train_rmse": float(losses[0]), "val_rmse": val_rmse}
        )
        if progress is not None:
            progress(history[-1])
        if val_rmse < best[0] - settings.min_delta:
            best = (val_rmse, theta.copy(), float(losses[0]), epoch)
            stale = 0
        else:
            stale += 1
            if stale >= settings.patience:
                break
        grad = (losses[1:] - losses[0]) / settings.fd_step
        m = settings.beta1 * m + (1 - settings.beta1) * grad
        v = settings.beta2 * v + (1 - settings.beta2) * grad**2
        m_hat = m / (1 - settings.beta1**epoch)
        v_hat = v / (1 - settings.beta2**epoch)
        theta = theta - settings.learning_rate * m_hat / (np.sqrt(v_hat) + settings.eps)
    return QrResult(
        theta=best[1],
        val_rmse=best[0],
        train_rmse=best[2],
        best_epoch=best[3],
        epochs=epoch,
        seconds=time.perf_counter() - start,
        history=history,
    )
