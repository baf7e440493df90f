"""The residual network of section 2.3.3 and its TorchScript file.

:class:`ResidualNet` maps a causal window of the 14 Table A2 features to a SOC correction:
per-feature standardisation (fitted on the training windows and stored in the module),
a 2-layer bidirectional LSTM (32 units per direction), attention pooling over the window,
Dense 128-ReLU-64-ReLU-1 and ``c * tanh``, so the output always lies in ``[-c, c]``.

The network always takes all 14 features (``feature_names``), so every model plugs into the
same pipeline, but it may use only some of them (``used_features``, default all): the
selection is part of the scripted module, so a model that leaves the absolute voltage out,
for example, cannot be fed it by mistake.

Besides the paper's BiLSTM (``arch`` "bilstm"), a file may hold a streaming network
(``arch`` "gru" or "lstm", :mod:`~dosoc_ros.estimation.residual_streaming`): unidirectional,
its state carried from sample to sample, O(1) work per sample instead of a 100-sample window.

A model file is ONE TorchScript archive (``torch.jit.save``) holding the scripted network,
its scaling, window length, clip bound, feature list, architecture and format version, both as
module attributes and as a JSON metadata entry. :func:`load_residual` reads it with
``torch.jit.load`` only (no unpickling of Python objects) and refuses a file whose format
version, architecture, features, window, clip bound or input/output shapes differ from what the
pipeline expects, naming the file and the problem.
"""

import contextlib
import io
import json
import warnings
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from dosoc_ros.estimation import residual_streaming as streaming
from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES
from dosoc_ros.estimation.residual_parts import (
    CLIP_TOLERANCE,
    FORMAT_VERSION,
    CheckedCorrector,
    dense_head,
    map_threads,
    register_scaling,
    silence_head,
)
from dosoc_ros.estimation.residual_parts import feature_subset as feature_subset
from dosoc_ros.estimation.residual_parts import fit_scaling as fit_scaling
from dosoc_ros.files import FileFormatError, atomic_write_bytes

#: Name of the JSON metadata entry inside the TorchScript archive.
METADATA_ENTRY = "dosoc_residual.json"
#: The paper's network: a bidirectional LSTM over a window, recomputed at every sample.
BILSTM = "bilstm"
#: Every architecture a model file may hold; any other name is refused on load.
ARCHITECTURES = (BILSTM, *streaming.CELLS)
#: Windows per forward pass of an offline run: a chunk's working set stays in the core's L2
#: cache (measured on the 2-core build machine: 64 and 128 fastest, 1024 1.7x slower per window).
RUN_CHUNK_WINDOWS = 128


class ResidualNet(nn.Module):
    """Feature window ``(n, window, 14)`` float32 -> SOC correction ``(n,)`` in ``[-clip, clip]``."""

    format_version: int
    feature_names: list[str]
    used_features: list[str]
    window: int
    clip: float
    arch: str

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
        self.arch = BILSTM
        n_in = register_scaling(self, feature_mean, feature_std, used_features)
        self.window = int(window)
        self.clip = float(clip)
        self.lstm = nn.LSTM(n_in, hidden, num_layers=layers, batch_first=True, bidirectional=True)
        self.attention = nn.Linear(2 * hidden, 1)
        self.head = dense_head(2 * hidden, head)

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        x = (windows - self.feature_mean) * self.feature_scale
        h, _ = self.lstm(x.index_select(-1, self.feature_index))
        weights = torch.softmax(self.attention(h), dim=1)
        pooled = (weights * h).sum(dim=1)
        return self.clip * torch.tanh(self.head(pooled).squeeze(-1))

    def silence(self) -> None:
        """Zero the output layer: the network then corrects nothing (``clip * tanh(0)``)."""
        silence_head(self.head)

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


@dataclass
class ResidualModel(CheckedCorrector):
    """A scripted windowed network, ready for the pipeline (the ``ResidualCorrector`` protocol).

    Online, :meth:`correct` runs one forward pass over the windows of one time step.
    Offline, :meth:`correct_run` runs every window of a run in chunks of
    :data:`RUN_CHUNK_WINDOWS` on every core; the chunks do not change any window's result.
    """

    def correct(self, windows: np.ndarray) -> np.ndarray:
        """Corrections ``(n,)`` (float64, within ``+-clip``) for windows ``(n, window, 14)``;
        non-finite or out-of-bound ones fall back to 0 (:meth:`CheckedCorrector.checked`)."""
        return self.checked(self.raw_correct(windows))

    def raw_correct(self, windows: np.ndarray) -> np.ndarray:
        """The network's output ``(n,)`` for windows ``(n, window, 14)``, unchecked (float64)."""
        windows = np.asarray(windows)
        if windows.ndim != 3 or windows.shape[1:] != (self.window, N_FEATURES):
            raise ValueError(
                f"residual model expects windows (n, {self.window}, {N_FEATURES}), got {windows.shape}"
            )
        self.set_threads()
        return self._forward(np.ascontiguousarray(windows, dtype=np.float32))

    def _forward(self, windows32: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return self.module(torch.from_numpy(windows32)).numpy().astype(np.float64)

    def correct_run(self, features: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Corrections ``(n_seq, n_steps)`` of a whole run: every valid sample with a full window
        of its record behind it, zero elsewhere (what :meth:`correct` gives window by window, to
        float32 rounding: batches of different sizes may differ in the last bits, about 1e-9).

        The features are converted to float32 once and each chunk gathers its windows from
        them, so no float64 copy of all windows is made.
        """
        w = self.window
        correction = np.zeros(mask.shape)
        if features.shape[1] < w:
            return correction
        features32 = np.ascontiguousarray(features, dtype=np.float32)
        seq, end = np.nonzero(mask[:, w - 1 :])
        end = end + (w - 1)
        offsets = np.arange(1 - w, 1)

        def chunk(start: int) -> np.ndarray:
            s, e = seq[start : start + RUN_CHUNK_WINDOWS], end[start : start + RUN_CHUNK_WINDOWS]
            return self._forward(features32[s[:, None], e[:, None] + offsets])

        starts = list(range(0, len(seq), RUN_CHUNK_WINDOWS))
        if starts:
            self.set_threads()
            raw = np.concatenate(map_threads(chunk, starts, self.workers()))
            correction[seq, end] = self.checked(raw)
        return correction


def eager_bilstm(model: ResidualModel) -> ResidualNet:
    """A Python :class:`ResidualNet` holding the weights and scaling of a loaded BiLSTM model file
    (the same numbers as the file's scripted module, to the bit; tested)."""
    arch = model.metadata["architecture"]
    used = tuple(model.metadata.get("used_features", model.metadata["feature_names"]))
    net = ResidualNet(
        np.zeros(N_FEATURES),
        np.ones(N_FEATURES),
        model.window,
        model.clip,
        arch["lstm_hidden_per_direction"],
        arch["lstm_layers"],
        tuple(arch["head"][:-1]),
        used,
    )
    missing = net.load_state_dict(model.module.state_dict(), strict=False).missing_keys
    if set(missing) - {"feature_index"}:  # files from before feature selection hold no index (all used)
        raise ValueError(f"{model.path}: weights missing from the file: {missing}")
    return net.eval()


class _Bfloat16Lstm(nn.Module):
    """An LSTM run in bfloat16 (oneDNN's AMX kernels where the CPU has them), float32 in and out."""

    def __init__(self, lstm: nn.LSTM):
        super().__init__()
        self.lstm = lstm.to(torch.bfloat16)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        h, state = self.lstm(x.to(torch.bfloat16))
        return h.float(), state


def bfloat16_lstm(model: ResidualModel) -> ResidualModel:
    """``model`` with its LSTM layers in bfloat16 (the scaling, attention and head stay float32).

    A backend choice for offline runs on CPUs with bfloat16 matrix units (AMX): on the 2-core
    build machine the BiLSTM then runs about 1.6x faster, and its corrections move by at most
    about 4e-5 (0.004 SOC percentage points; ``dosoc bench`` measures the RMSE change). The
    nodes and ``Pipeline.run`` keep float32 unless given this model.
    """
    net = eager_bilstm(model)
    net.lstm = _Bfloat16Lstm(net.lstm)
    metadata = {**model.metadata, "lstm_precision": "bfloat16"}
    return ResidualModel(net, metadata, model.path, model.threads, model.run_threads)


def corrector_for(
    module: torch.jit.ScriptModule | nn.Module, metadata: dict, path: Path | None = None, threads: int = 1
) -> CheckedCorrector:
    """The corrector of a network of ``metadata['arch']``: windowed or streaming."""
    arch = metadata.get("arch", BILSTM)
    if arch == BILSTM:
        return ResidualModel(module, metadata, path, threads)
    return streaming.StreamingResidualModel(module, metadata, path, threads)


#: Any network a model file may hold.
Network = ResidualNet | streaming.StreamingNet


def model_metadata(net: Network, training: dict | None = None, min_filter_soc_std: float = 0.0) -> dict:
    """The JSON metadata stored with a network: what loading checks, how the pipeline applies its
    correction (:attr:`~.residual_parts.CheckedCorrector.min_filter_soc_std`), plus provenance."""
    return {
        "format": "dosoc_ros residual model",
        "format_version": FORMAT_VERSION,
        "arch": net.arch,
        "feature_names": list(net.feature_names),
        "used_features": list(net.used_features),
        "window": net.window,
        "clip": net.clip,
        "architecture": net.architecture(),
        "min_filter_soc_std": float(min_filter_soc_std),
        "training": training or {},
    }


def to_bytes(
    net: Network, training: dict | None = None, metadata: dict | None = None, min_filter_soc_std: float = 0.0
) -> bytes:
    """The TorchScript archive of ``net``; ``metadata`` overrides the generated entry (tests)."""
    was_training = net.training
    net.eval()
    try:
        with _torchscript():
            scripted = torch.jit.script(net)
    finally:
        net.train(was_training)
    meta = metadata if metadata is not None else model_metadata(net, training, min_filter_soc_std)
    buffer = io.BytesIO()
    with _torchscript():
        torch.jit.save(scripted, buffer, _extra_files={METADATA_ENTRY: json.dumps(meta, indent=1)})
    return buffer.getvalue()


def save_residual(
    path: str | Path, net: Network, training: dict | None = None, min_filter_soc_std: float = 0.0
) -> Path:
    """Write ``net`` as one TorchScript file, atomically; ``training`` is provenance."""
    return atomic_write_bytes(path, to_bytes(net, training, min_filter_soc_std=min_filter_soc_std))


def load_residual(path: str | Path, threads: int = 1) -> CheckedCorrector:
    """Read and check a residual model file; any mismatch raises :class:`FileFormatError`.

    The corrector returned is windowed (:class:`ResidualModel`) or streaming
    (:class:`~dosoc_ros.estimation.residual_streaming.StreamingResidualModel`), as the
    file's ``arch`` says (files without one hold the paper's BiLSTM).
    """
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
    except (RuntimeError, ValueError, zipfile.BadZipFile, torch.jit.Error) as exc:
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FileFormatError(f"{what}: not a readable TorchScript file ({first_line})") from exc
    metadata = _parse_metadata(extra[METADATA_ENTRY], what)
    _check_metadata(metadata, module, what)
    model = corrector_for(module.eval(), metadata, path, threads)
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
    arch = metadata.get("arch", BILSTM)
    if arch not in ARCHITECTURES:
        raise FileFormatError(
            f"{what}: architecture {arch!r} is not one this dosoc_ros runs ({', '.join(ARCHITECTURES)})"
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
    hold = metadata.get("min_filter_soc_std", 0.0)
    if not isinstance(hold, int | float) or not 0.0 <= hold < 1.0:
        raise FileFormatError(f"{what}: min_filter_soc_std must be in [0, 1), got {hold!r}")
    if not isinstance(metadata.get("training", {}), dict):
        raise FileFormatError(f"{what}: the training record must be a JSON object")
    expected = {"format_version": version, "feature_names": names, "window": window, "clip": clip}
    if "used_features" in metadata:  # files written before feature selection use all features
        expected["used_features"] = used
    if "arch" in metadata:  # files written before the streaming networks hold the BiLSTM
        expected["arch"] = arch
    _check_module(module, expected, what)


def _check_module(module: torch.jit.ScriptModule, expected: dict, what: str) -> None:
    """The scripted module's attributes say what the metadata says."""
    for attr, value in expected.items():
        try:
            stored = getattr(module, attr)
        except AttributeError as exc:
            raise FileFormatError(f"{what}: the scripted module has no attribute {attr!r}") from exc
        if stored != value and not (attr == "clip" and abs(stored - value) < 1e-12):
            raise FileFormatError(
                f"{what}: metadata says {attr}={value!r} but the scripted module has {stored!r}"
            )


def _dry_run(model: CheckedCorrector, what: str) -> None:
    """Correct two windows of zeros (and, streaming, step two cells once): finite, within the clip."""
    probe = np.zeros((2, model.window, N_FEATURES))
    try:
        outputs = [model.raw_correct(probe)]
        if isinstance(model, streaming.StreamingResidualModel):
            outputs.append(model.raw_step(probe[:, 0], model.initial_state(2))[0])
    except (RuntimeError, ValueError, torch.jit.Error) as exc:  # a scripted raise is a torch.jit.Error
        raise FileFormatError(
            f"{what}: dry run on a (2, {model.window}, {N_FEATURES}) input failed: {exc}"
        ) from exc
    for out in outputs:
        if out.shape != (2,):
            raise FileFormatError(f"{what}: dry run returned shape {out.shape}, expected (2,)")
        if not np.all(np.isfinite(out)) or np.any(np.abs(out) > model.clip + CLIP_TOLERANCE):
            raise FileFormatError(
                f"{what}: dry run returned {out}, expected finite values within +-{model.clip}"
            )
