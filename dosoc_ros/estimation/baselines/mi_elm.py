"""MI-ELM (reference [22] of the paper): a multi-input extreme learning machine for SOC.

Inputs are the measurement-derived features of Table A2, the first eleven of
:data:`~dosoc_ros.estimation.features.FEATURE_NAMES` (V, I, T, SOH, SOH_delta, time_norm,
dV/dt, dI/dt, discharged Ah, cumulative Wh, R_dyn): nothing from an EKF, so the baseline is
purely data-driven. They come from the one causal feature path
(:func:`~dosoc_ros.estimation.features.compute_features`), standardised with the training
mean and standard deviation. A random sigmoid hidden layer (weights and biases uniform in
[-1, 1], drawn from a seeded generator) maps them to ``n_hidden`` activations; the output
weights, the only trained parameters (200 by default, as in the paper's Table 6), solve a
ridge least-squares problem against the reference SOC. The scale of the input weights and
the ridge strength are hyperparameters, chosen on validation records from fixed grids when
they are given (large input weights saturate the sigmoids and overfit).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy import linalg

from dosoc_ros.data.records import SequenceBatch
from dosoc_ros.estimation.estimator import OUTPUT_FIELDS, EkfOutput, EkfState
from dosoc_ros.estimation.features import FEATURE_NAMES, FeatureState, compute_features

#: The Table A2 features that do not depend on a filter.
MEASUREMENT_FEATURES = FEATURE_NAMES[:11]
DEFAULT_HIDDEN = 200
#: Ridge strengths, relative to the mean diagonal of the Gram matrix.
RIDGE_GRID = tuple(10.0**e for e in range(-9, 0))
DEFAULT_RIDGE = 1e-6
#: Factors on the uniform [-1, 1] input weights: small ones keep the sigmoids near linear.
INPUT_SCALES = (0.1, 0.3, 1.0)
DEFAULT_INPUT_SCALE = 0.3
_CHUNK = 65536


def measurement_features(batch: SequenceBatch) -> np.ndarray:
    """The eleven filter-free features of every sample, ``(n_sequences, n_steps, 11)``.

    The feature path also carries three EKF columns; they are fed zeros here and dropped.
    """
    zeros = np.zeros((batch.n_sequences, batch.n_steps))
    no_filter = EkfOutput(*(zeros for _ in EkfOutput.__dataclass_fields__))
    return compute_features(batch, no_filter)[..., : len(MEASUREMENT_FEATURES)]


@dataclass(frozen=True)
class MiElm:
    """A fitted MI-ELM: input scaling, the random hidden layer and the output weights."""

    input_mean: np.ndarray
    input_std: np.ndarray
    hidden_weights: np.ndarray
    hidden_bias: np.ndarray
    output_weights: np.ndarray
    ridge: float
    soc_bounds: tuple[float, float] = (0.0, 1.0)
    input_scale: float = 1.0

    @property
    def n_parameters(self) -> int:
        """Trained parameters: the output weights (the hidden layer is random, never trained)."""
        return int(self.output_weights.size)

    def hidden(self, features: np.ndarray) -> np.ndarray:
        """Sigmoid activations ``(n, n_hidden)`` of features ``(n, 11)``."""
        z = (features - self.input_mean) / self.input_std @ self.hidden_weights + self.hidden_bias
        return 0.5 * (1.0 + np.tanh(0.5 * z))

    def predict_features(self, features: np.ndarray) -> np.ndarray:
        """SOC ``(n,)`` for feature rows ``(n, 11)``, clipped to the SOC bounds."""
        return np.clip(self.hidden(features) @ self.output_weights, *self.soc_bounds)

    def predict(self, batch: SequenceBatch) -> np.ndarray:
        """SOC of every sample of a batch, ``(n_sequences, n_steps)``."""
        feats = measurement_features(batch)
        flat = feats.reshape(-1, feats.shape[-1])
        out = np.concatenate(
            [self.predict_features(flat[i : i + _CHUNK]) for i in range(0, len(flat), _CHUNK)]
        )
        return out.reshape(batch.n_sequences, batch.n_steps)

    @classmethod
    def fit(
        cls,
        train: SequenceBatch,
        val: SequenceBatch | None = None,
        n_hidden: int = DEFAULT_HIDDEN,
        seed: int = 0,
        soc_bounds: tuple[float, float] = (0.0, 1.0),
        input_scales: tuple[float, ...] = INPUT_SCALES,
        ridge_grid: tuple[float, ...] = RIDGE_GRID,
    ) -> MiElm:
        """Fit on ``train`` (needs ``soc_true``); choose input scale and ridge on ``val`` when given."""
        if train.soc_true is None or (val is not None and val.soc_true is None):
            raise ValueError("MI-ELM training and validation batches need a reference SOC (soc_true)")
        if n_hidden < 1:
            raise ValueError(f"n_hidden must be >= 1, got {n_hidden}")
        x = measurement_features(train)[train.mask]
        y = train.soc_true[train.mask]
        std = x.std(axis=0)
        rng = np.random.default_rng(seed)
        weights = rng.uniform(-1.0, 1.0, (x.shape[1], n_hidden))
        bias = rng.uniform(-1.0, 1.0, n_hidden)
        base = cls(
            x.mean(axis=0),
            np.where(std > 1e-12, std, 1.0),
            weights,
            bias,
            np.zeros(n_hidden),
            0.0,
            soc_bounds,
        )
        if val is None:
            draft = base.rescaled(DEFAULT_INPUT_SCALE)
            return draft.with_output(_ridge_solver(draft, x, y)(DEFAULT_RIDGE), DEFAULT_RIDGE)
        val_x = measurement_features(val)[val.mask]
        val_y = val.soc_true[val.mask]
        best = (np.inf, base)
        for scale in input_scales:
            draft = base.rescaled(scale)
            solve = _ridge_solver(draft, x, y)
            val_hidden = draft.hidden(val_x)
            for ridge in ridge_grid:
                output = solve(ridge)
                score = float(np.sqrt(np.mean((np.clip(val_hidden @ output, *soc_bounds) - val_y) ** 2)))
                if score < best[0]:
                    best = (score, draft.with_output(output, ridge))
        return best[1]

    def rescaled(self, scale: float) -> MiElm:
        """The same random draw with the input weights multiplied by ``scale``."""
        return replace(self, hidden_weights=self.hidden_weights * scale, input_scale=float(scale))

    def with_output(self, output_weights: np.ndarray, ridge: float) -> MiElm:
        return replace(self, output_weights=output_weights, ridge=float(ridge))


def _ridge_solver(model: MiElm, x: np.ndarray, y: np.ndarray) -> Callable[[float], np.ndarray]:
    """``ridge -> (H'H + ridge mean(diag H'H) I)^-1 H'y``: one eigendecomposition for the whole grid.

    ``H'H`` and ``H'y`` are accumulated in chunks, so memory stays small for long records.
    """
    n_hidden = model.hidden_weights.shape[1]
    gram = np.zeros((n_hidden, n_hidden))
    moment = np.zeros(n_hidden)
    for i in range(0, len(x), _CHUNK):
        h = model.hidden(x[i : i + _CHUNK])
        gram += h.T @ h
        moment += h.T @ y[i : i + _CHUNK]
    eigval, eigvec = linalg.eigh(gram)
    projected = eigvec.T @ moment
    scale = np.trace(gram) / n_hidden
    return lambda ridge: eigvec @ (projected / (np.maximum(eigval, 0.0) + ridge * scale))


class MiElmEstimator:
    """A fitted :class:`MiElm` run sample by sample (an ``Estimator``).

    The network maps each sample's causal features to an SOC, so it needs no start: the SOC
    given to :meth:`start` is ignored, and there is no covariance (NaN) or voltage model.
    """

    def __init__(self, model: MiElm) -> None:
        self.model = model
        self.profile = None
        self.soc_bounds = model.soc_bounds
        self.features: FeatureState | None = None
        self.soc = np.zeros(0)

    @property
    def state(self) -> EkfState:
        nan = np.full(self.soc.shape, np.nan)
        return EkfState(self.soc.copy(), np.zeros(self.soc.shape), nan, nan.copy(), nan.copy())

    @state.setter
    def state(self, value: EkfState) -> None:
        self.soc = np.array(value.soc, dtype=np.float64)

    def initial_soc(
        self, voltage_v: np.ndarray, current_a: np.ndarray, temperature_c: np.ndarray, soh: np.ndarray
    ) -> np.ndarray:
        """The middle of the SOC bounds (unused: the network needs no start)."""
        return np.full(np.shape(voltage_v), 0.5 * sum(self.soc_bounds))

    def start(
        self,
        soc0: np.ndarray,
        known: np.ndarray | bool = False,
        soh: np.ndarray | float = 1.0,
        which: np.ndarray | None = None,
        rested: np.ndarray | bool = True,
        vrc0_v: np.ndarray | float = 0.0,
    ) -> None:
        """Forget the feature history of the cells in ``which`` (default: all); ``vrc0_v`` is not used."""
        n = np.shape(soc0)[0] if which is None or self.features is None else len(self.soc)
        if which is None or self.features is None:
            self.features = FeatureState.zeros(n)
            self.soc = np.full(n, np.nan)
            return
        self.features.reset(np.asarray(which, dtype=bool))

    def step(
        self,
        current_a: np.ndarray,
        voltage_v: np.ndarray,
        temperature_c: np.ndarray,
        dt_s: np.ndarray,
        soh: np.ndarray,
        active: np.ndarray | None = None,
    ) -> EkfOutput:
        """The SOC the network reads from this sample's features; inactive cells keep theirs."""
        if self.features is None:
            raise RuntimeError("MiElmEstimator.start() must be called before the first step")
        zero = np.zeros(np.shape(voltage_v))
        no_filter = EkfOutput(*(zero for _ in OUTPUT_FIELDS))
        feats = self.features.step(voltage_v, current_a, temperature_c, dt_s, soh, no_filter, active)
        soc = self.model.predict_features(feats[:, : len(MEASUREMENT_FEATURES)])
        self.soc = soc if active is None else np.where(active, soc, self.soc)
        nan = np.full(zero.shape, np.nan)
        return EkfOutput(self.soc, nan, nan, zero, nan, nan, nan)
