"""The residual network of section 2.3.3 and its TorchScript file.

:class:`ResidualNet` maps a causal window of the 14 Table A2 features to a SOC correction:
per-feature standardisation (fitted on the training windows and stored in the module),
a 2-layer bidirectional LSTM (32 units per direction), attention pooling over the window,
Dense 128-ReLU-64-ReLU-1 and ``c * tanh``, so the output always lies in ``[-c, c]``.

The network always takes all 14 features (``feature_names``), so every model plugs into the
same pipeline, but it may use only some of them (``used_features``, default all): the
selection is part of the scripted module, so a model that leaves the absolute voltage out,
for example, cannot be fed it by mistake.

A model file is ONE TorchScript archive (``torch.jit.save``) holding the scripted network,
its scaling, window length, clip bound, feature list and format version, both as module
attributes and as a JSON metadata entry. :func:`load_residual` reads it with
``torch.jit.load`` only (no unpickling of Python objects) and refuses a file whose format
version, features, window, clip bound or input/output shapes differ from what the pipeline
expects, naming the file and the problem.
"""

import contextlib
import io
import itertools
import json
import warnings
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES
from dosoc_ros.files import FileFormatError, atomic_write_bytes

#: Version of the model file layout; bump it when the module's interface or metadata change.
FORMAT_VERSION = 1
#: Name of the JSON metadata entry inside the TorchScript archive.
METADATA_ENTRY = "dosoc_residual.json"
#: Smallest feature standard deviation used for scaling (a constant feature is centred only).
MIN_FEATURE_STD = 1e-6
#: How far beyond its clip bound a correction may lie (float32 rounding) before it is refused.
CLIP_TOLERANCE = 1e-6


class ResidualNet(nn.Module):
    """Feature window ``(n, window, 14)`` float32 -> SOC correction ``(n,)`` in ``[-clip, clip]``."""

    format_version: int
    feature_names: list[str]
    used_features: list[str]
    window: int
    clip: float

    def __init__(
        self,
        feature_mean: np.ndarray,
        feature_std: np.ndarray,
        window: int,
        clip: float,
        hidden: int,
        layers: int,
        head: tuple[int, ...],
        used_features: tuple[str, ...] = (),
    ):
        super().__init__()
        if window < 1 or not clip > 0.0:
            raise ValueError(f"window must be >= 1 and clip > 0, got window={window}, clip={clip}")
        self.format_version = FORMAT_VERSION
        self.feature_names = list(FEATURE_NAMES)
        self.used_features = feature_subset(used_features)
        index = [FEATURE_NAMES.index(name) for name in self.used_features]
        self.register_buffer("feature_index", torch.tensor(index, dtype=torch.long))
        self.window = int(window)
        self.clip = float(clip)
        self.register_buffer("feature_mean", _as_feature_vector(feature_mean, "feature_mean"))
        std = _as_feature_vector(feature_std, "feature_std")
        self.register_buffer("feature_scale", 1.0 / torch.clamp(std, min=MIN_FEATURE_STD))
        self.lstm = nn.LSTM(len(index), hidden, num_layers=layers, batch_first=True, bidirectional=True)
        self.attention = nn.Linear(2 * hidden, 1)
        sizes = (2 * hidden, *head)
        blocks: list[nn.Module] = []
        for n_in, n_out in itertools.pairwise(sizes):
            blocks += [nn.Linear(n_in, n_out), nn.ReLU()]
        self.head = nn.Sequential(*blocks, nn.Linear(sizes[-1], 1))

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        x = (windows - self.feature_mean) * self.feature_scale
        h, _ = self.lstm(x.index_select(-1, self.feature_index))
        weights = torch.softmax(self.attention(h), dim=1)
        pooled = (weights * h).sum(dim=1)
        return self.clip * torch.tanh(self.head(pooled).squeeze(-1))

    def silence(self) -> None:
        """Zero the output layer: the network then corrects nothing (``clip * tanh(0)``)."""
        with torch.no_grad():
            last = self.head[-1]
            last.weight.zero_()
            last.bias.zero_()

    def n_trainable(self) -> int:
        """Trainable parameters (the scaling buffers are not trained)."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    def architecture(self) -> dict:
        """Layer sizes, as recorded in the model file."""
        return {
            "lstm_layers": self.lstm.num_layers,
            "lstm_hidden_per_direction": self.lstm.hidden_size,
            "bidirectional": True,
            "attention": "softmax over time of a linear score",
            "head": [m.out_features for m in self.head if isinstance(m, nn.Linear)],
            "output": "clip * tanh",
            "trainable_parameters": self.n_trainable(),
        }


@contextlib.contextmanager
def _torchscript() -> Iterator[None]:
    """Silence torch's deprecation notice for TorchScript, the format this project ships."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"`torch\.jit\.", category=DeprecationWarning)
        yield


def feature_subset(names: tuple[str, ...] | list[str]) -> list[str]:
    """The features a network uses, in pipeline order; empty means all. Unknown names are refused."""
    unknown = [n for n in names if n not in FEATURE_NAMES]
    if unknown:
        raise ValueError(f"unknown feature(s) {unknown}; the features are {list(FEATURE_NAMES)}")
    return [n for n in FEATURE_NAMES if n in names] if names else list(FEATURE_NAMES)


def _as_feature_vector(values: np.ndarray, name: str) -> torch.Tensor:
    arr = np.asarray(values, dtype=np.float32)
    if arr.shape != (N_FEATURES,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {N_FEATURES} finite numbers, got shape {arr.shape}")
    return torch.from_numpy(arr.copy())


def fit_scaling(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature mean and standard deviation over samples ``(..., 14)``."""
    flat = np.asarray(features, dtype=np.float64).reshape(-1, N_FEATURES)
    return flat.mean(axis=0), flat.std(axis=0)


@dataclass
class ResidualModel:
    """A scripted residual network, ready for the pipeline (the ``ResidualCorrector`` protocol).

    ``threads`` is the torch intra-op thread count used while correcting; one thread is the
    fastest for the per-sample calls of the nodes and keeps a busy machine responsive.
    """

    module: torch.jit.ScriptModule | nn.Module
    metadata: dict
    path: Path | None = None
    threads: int = 1
    #: Corrections (one per window) that were non-finite or beyond ``clip`` and fell back to 0.
    fallbacks: int = 0
    #: Which windows of the last :meth:`correct` call fell back.
    last_fallback: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def window(self) -> int:
        return int(self.metadata["window"])

    @property
    def clip(self) -> float:
        return float(self.metadata["clip"])

    @property
    def n_parameters(self) -> int:
        """Trainable parameters of the network (the stored scaling is not counted)."""
        return int(sum(p.numel() for p in self.module.parameters()))

    @property
    def training_seconds(self) -> float | None:
        """Wall time of the training run that produced the model, if recorded."""
        seconds = self.metadata.get("training", {}).get("seconds")
        return None if seconds is None else float(seconds)

    def correct(self, windows: np.ndarray) -> np.ndarray:
        """Corrections ``(n,)`` (float64, within ``+-clip``) for windows ``(n, window, 14)``.

        A model can pass the load-time dry run and still give NaN, infinity or a value beyond
        its clip bound on real windows. Such a correction is replaced by 0, so that sample
        carries the estimator's own SOC, and counted in :attr:`fallbacks` (and marked in
        :attr:`last_fallback`). The nodes and ``dosoc estimate`` both correct through here,
        so they fall back alike.
        """
        raw = self.raw_correct(windows)
        bad = ~np.isfinite(raw) | (np.abs(raw) > self.clip + CLIP_TOLERANCE)
        self.last_fallback = bad
        if bad.any():
            self.fallbacks += int(bad.sum())
            raw = np.where(bad, 0.0, raw)
        return raw

    def raw_correct(self, windows: np.ndarray) -> np.ndarray:
        """The network's output ``(n,)`` for windows ``(n, window, 14)``, unchecked (float64)."""
        windows = np.asarray(windows)
        if windows.ndim != 3 or windows.shape[1:] != (self.window, N_FEATURES):
            raise ValueError(
                f"residual model expects windows (n, {self.window}, {N_FEATURES}), got {windows.shape}"
            )
        if torch.get_num_threads() != self.threads:
            torch.set_num_threads(self.threads)
        with torch.inference_mode():
            out = self.module(torch.from_numpy(np.ascontiguousarray(windows, dtype=np.float32)))
        return out.numpy().astype(np.float64)


def model_metadata(net: ResidualNet, training: dict | None = None) -> dict:
    """The JSON metadata stored with a network: what loading checks, plus provenance."""
    return {
        "format": "dosoc_ros residual model",
        "format_version": FORMAT_VERSION,
        "feature_names": list(net.feature_names),
        "used_features": list(net.used_features),
        "window": net.window,
        "clip": net.clip,
        "architecture": net.architecture(),
        "training": training or {},
    }


def to_bytes(net: ResidualNet, training: dict | None = None, metadata: dict | None = None) -> bytes:
    """The TorchScript archive of ``net``; ``metadata`` overrides the generated entry (tests)."""
    was_training = net.training
    net.eval()
    try:
        with _torchscript():
            scripted = torch.jit.script(net)
    finally:
        net.train(was_training)
    meta = metadata if metadata is not None else model_metadata(net, training)
    buffer = io.BytesIO()
    with _torchscript():
        torch.jit.save(scripted, buffer, _extra_files={METADATA_ENTRY: json.dumps(meta, indent=1)})
    return buffer.getvalue()


def save_residual(path: str | Path, net: ResidualNet, training: dict | None = None) -> Path:
    """Write ``net`` as one TorchScript file, atomically; ``training`` is provenance."""
    return atomic_write_bytes(path, to_bytes(net, training))


def load_residual(path: str | Path, threads: int = 1) -> ResidualModel:
    """Read and check a residual model file; any mismatch raises :class:`FileFormatError`."""
    path = Path(path)
    what = f"residual model {path}"
    if not path.is_file():
        raise FileFormatError(f"{what}: no such file")
    if not zipfile.is_zipfile(path):
        raise FileFormatError(f"{what}: not a TorchScript archive (truncated, or another kind of file)")
    extra = {METADATA_ENTRY: ""}
    try:
        with _torchscript():
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    except (RuntimeError, ValueError, zipfile.BadZipFile) as exc:
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FileFormatError(f"{what}: not a readable TorchScript file ({first_line})") from exc
    metadata = _parse_metadata(extra[METADATA_ENTRY], what)
    _check_metadata(metadata, module, what)
    model = ResidualModel(module.eval(), metadata, path, threads)
    _dry_run(model, what)
    return model


def _parse_metadata(raw: str | bytes, what: str) -> dict:
    if not raw:
        raise FileFormatError(f"{what}: TorchScript file without {METADATA_ENTRY} (not a dosoc_ros model)")
    try:
        metadata = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FileFormatError(f"{what}: {METADATA_ENTRY} is not valid JSON ({exc})") from exc
    if not isinstance(metadata, dict):
        raise FileFormatError(f"{what}: {METADATA_ENTRY} must hold a JSON object")
    return metadata


def _check_metadata(metadata: dict, module: torch.jit.ScriptModule, what: str) -> None:
    version = metadata.get("format_version")
    if version != FORMAT_VERSION:
        raise FileFormatError(
            f"{what}: format version {version!r}, this dosoc_ros reads version {FORMAT_VERSION}; "
            "retrain it with dosoc train residual"
        )
    names = metadata.get("feature_names")
    if names != list(FEATURE_NAMES):
        raise FileFormatError(
            f"{what}: feature list {names} differs from this dosoc_ros's {list(FEATURE_NAMES)}"
        )
    used = metadata.get("used_features", names)
    if not isinstance(used, list) or not used or any(n not in FEATURE_NAMES for n in used):
        raise FileFormatError(f"{what}: used features {used!r} are not a non-empty subset of {names}")
    window, clip = metadata.get("window"), metadata.get("clip")
    if not isinstance(window, int) or window < 1:
        raise FileFormatError(f"{what}: window must be a positive integer, got {window!r}")
    if not isinstance(clip, int | float) or not 0.0 < clip < 1.0:
        raise FileFormatError(f"{what}: clip bound must be in (0, 1), got {clip!r}")
    if not isinstance(metadata.get("training", {}), dict):
        raise FileFormatError(f"{what}: the training record must be a JSON object")
    stored = {}
    for attr in ("format_version", "feature_names", "window", "clip"):
        try:
            stored[attr] = getattr(module, attr)
        except AttributeError as exc:
            raise FileFormatError(f"{what}: the scripted module has no attribute {attr!r}") from exc
    expected = {"format_version": version, "feature_names": names, "window": window, "clip": clip}
    if "used_features" in metadata:  # files written before feature selection use all features
        expected["used_features"] = used
        try:
            stored["used_features"] = module.used_features
        except AttributeError as exc:
            raise FileFormatError(f"{what}: the scripted module has no attribute 'used_features'") from exc
    for attr, value in expected.items():
        if stored[attr] != value and not (attr == "clip" and abs(stored[attr] - value) < 1e-12):
            raise FileFormatError(
                f"{what}: metadata says {attr}={value!r} but the scripted module has {stored[attr]!r}"
            )


def _dry_run(model: ResidualModel, what: str) -> None:
    probe = np.zeros((2, model.window, N_FEATURES))
    try:
        out = model.raw_correct(probe)
    except (RuntimeError, ValueError) as exc:
        raise FileFormatError(
            f"{what}: dry run on a (2, {model.window}, {N_FEATURES}) input failed: {exc}"
        ) from exc
    if out.shape != (2,):
        raise FileFormatError(f"{what}: dry run returned shape {out.shape}, expected (2,)")
    if not np.all(np.isfinite(out)) or np.any(np.abs(out) > model.clip + CLIP_TOLERANCE):
        raise FileFormatError(f"{what}: dry run returned {out}, expected finite values within +-{model.clip}")
