"""Process and measurement noise of the EKF, parameterised as in the paper.

``theta = [log q_SOC, log q_Vrc, log r]`` (section 2.3.2), or the SOH-adaptive form of
Appendix B.9.2 with three more entries: ``q_SOC = exp(theta0 + theta3 d)``,
``q_Vrc = exp(theta1 + theta4 d)``, ``r = exp(theta2 + theta5 d)``, ``d = 1 - SOH``.
``theta`` may carry leading batch dimensions (one row per sequence), which is how the
optimiser evaluates every finite-difference perturbation in one filter pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from array_api_compat import array_namespace, is_torch_array

#: The paper's initial vector (section 2.3.2), used when no optimised Q/R file is given.
THETA0 = (-11.5, -16.1, -7.6)


@dataclass(frozen=True)
class NoiseModel:
    """Q = diag(q_SOC, q_Vrc) and R = r from a 3- or 6-entry log-parameter vector."""

    theta: np.ndarray

    def __post_init__(self) -> None:
        theta = self.theta
        if not hasattr(theta, "__array_namespace__") and not is_torch_array(theta):
            theta = np.asarray(theta, dtype=np.float64)
        xp = array_namespace(theta)
        if theta.ndim == 0 or theta.shape[-1] not in (3, 6):
            raise ValueError(f"theta must have 3 or 6 entries, got shape {tuple(theta.shape)}")
        if not bool(xp.all(xp.isfinite(theta))):
            raise ValueError(f"theta must be finite, got {theta}")
        object.__setattr__(self, "theta", theta)

    @property
    def adaptive(self) -> bool:
        return self.theta.shape[-1] == 6

    def covariances_one(self, soh: float) -> tuple[float, float, float]:
        """``(q_soc, q_vrc, r)`` of one filter as floats (theta a numpy vector)."""
        log = [float(x) for x in self.theta]
        if self.adaptive:
            return tuple(math.exp(log[i] + log[i + 3] * (1.0 - soh)) for i in range(3))
        return math.exp(log[0]), math.exp(log[1]), math.exp(log[2])

    def covariances(self, soh: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q_soc, q_vrc, r)`` for each sequence, given its SOH (same namespace as theta)."""
        xp = array_namespace(self.theta)
        soh = xp.asarray(soh, dtype=self.theta.dtype)
        log_q = self.theta[..., :3]
        if self.adaptive:
            log_q = log_q + self.theta[..., 3:] * (1.0 - soh)[..., None]
        else:
            log_q = xp.broadcast_to(log_q, np.broadcast_shapes(tuple(log_q.shape), (*soh.shape, 3)))
        q = xp.exp(log_q)
        return q[..., 0], q[..., 1], q[..., 2]

    @classmethod
    def paper_default(cls) -> NoiseModel:
        return cls(np.array(THETA0))
