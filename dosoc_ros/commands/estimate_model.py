"""``dosoc estimate``'s residual model, refused in one line when it cannot run.

A model file can load and still not fit: a network saved with another input width passes
every metadata check and fails inside TorchScript, whose error is a 26-line trace of scripted
code. Here such a failure becomes one line that names the model and, where the file tells, the
width its network takes against the features its file says it uses.
"""

from __future__ import annotations

import json
import warnings

from dosoc_ros.estimation.features import N_FEATURES
from dosoc_ros.estimation.pipeline import ResidualCorrector
from dosoc_ros.files import FileFormatError


def load_model(path: str) -> ResidualCorrector:
    """The residual model at ``path``; a file that does not load, or whose network does not take
    this dosoc_ros's feature windows, stops with one line that says so (not TorchScript's trace)."""
    try:
        from dosoc_ros.estimation.residual import load_residual  # torch only when a model is used
    except ImportError as exc:
        raise FileFormatError(
            f"residual model {path}: needs PyTorch, which does not import ({exc})"
        ) from None
    try:
        return load_residual(path)
    except FileFormatError as exc:
        if "\n" not in str(exc):
            raise
        raise FileFormatError(model_misfit(path, exc)) from None
    except Exception as exc:  # TorchScript raises its own errors from inside the scripted network
        raise FileFormatError(model_misfit(path, exc)) from None


def last_line(exc: BaseException) -> str:
    """The line of an error message that says what went wrong (TorchScript's is the last)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    text = lines[-1] if lines else type(exc).__name__
    return text.removeprefix("builtins.")


def model_misfit(path: str, exc: BaseException) -> str:
    """Why a model that loaded does not run: the input width its network takes against the
    features its file says it uses, where the file tells both; else the error's own last line."""
    widths = network_widths(path)
    if widths is not None and widths[0] != len(widths[1]):
        expects, used = widths
        return (
            f"residual model {path}: its network takes {expects} inputs per sample, but the file says it "
            f"uses {len(used)} of this dosoc_ros's {N_FEATURES} features ({', '.join(used)}): "
            "the file was saved from a network of another input width; retrain it with dosoc train residual"
        )
    return f"residual model {path}: does not run on windows of {N_FEATURES} features ({last_line(exc)})"


def network_widths(path: str) -> tuple[int, list[str]] | None:
    """The input width of the scripted network's first recurrent layer and the features the file
    says it uses, or None where the file does not tell."""
    try:
        import torch

        from dosoc_ros.estimation.residual import METADATA_ENTRY

        extra = {METADATA_ENTRY: ""}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit's deprecation notice
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
        meta = json.loads(extra[METADATA_ENTRY])
        weights = [p for name, p in module.named_parameters() if name.endswith("weight_ih_l0")]
        return int(weights[0].shape[1]), list(meta.get("used_features", meta["feature_names"]))
    except Exception:  # only to word the error better; the caller has the error itself
        return None
