"""Load a residual model for live correction, or say why it cannot be used.

A live estimator must not die on a bad model: it publishes the DO-EKF SOC instead and
reports the reason. A model is accepted only if it corrects a window of zeros to one finite
number, so a file that loads but does not fit the features is refused at start, not at the
first sample.
"""

from __future__ import annotations

import numpy as np

from dosoc_ros.estimation.features import N_FEATURES
from dosoc_ros.estimation.pipeline import ResidualCorrector


def load_checked_residual(path: str) -> tuple[ResidualCorrector | None, str | None]:
    """The residual model at ``path``, or ``None`` and the reason it cannot be used."""
    try:
        from dosoc_ros.estimation.residual import load_residual  # torch only when a model is used

        model = load_residual(str(path))
        probe = np.asarray(model.raw_correct(np.zeros((1, int(model.window), N_FEATURES))), dtype=np.float64)
    except Exception as exc:  # any failure to load or run means: fall back, say why
        return None, f"residual model {path}: {type(exc).__name__}: {exc}"
    if probe.shape != (1,) or not np.all(np.isfinite(probe)):
        return None, f"residual model {path}: a zero window gives {probe!r}, expected one finite number"
    return model, None


def gate_note(model: ResidualCorrector | None, path: str) -> str | None:
    """Why a model that loaded corrects nothing (its training kept no validation gain), or ``None``."""
    gate = getattr(model, "metadata", {}).get("training", {}).get("validation_gate", {})
    if gate.get("kept") is not False:
        return None
    return (
        f"residual model {path} corrects nothing: its training found no consistent "
        f"validation gain ({100 * gate['validation_gain']:.2f} %, "
        f"Wilcoxon p {gate['wilcoxon_p']:.3g}), so battery/state equals the DO-EKF SOC"
    )
