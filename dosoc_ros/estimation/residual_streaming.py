"""Streaming residual networks: a unidirectional GRU or LSTM that carries its state between samples.

The paper's BiLSTM recomputes a 100-sample window at every sample (7.27 MFLOP). A streaming
network reads each sample once: its recurrent state, kept per cell from the start of the
record, stands for everything before, so a step costs O(1) (about 0.1 MFLOP at the default
size). Its inputs are the same 14 causal features with the same stored scaling and feature
subset, its output the same ``clip * tanh`` correction, and the same validation gate decides
whether it is kept. ``window`` is its warm-up: like the BiLSTM, it corrects a record's samples
only from the ``window``-th on, so both correct the same samples.

Two entry points of one scripted module give the same numbers (a test pins them):

- ``forward(sequences (n, T, 14)) -> (n, T)``: whole records from a zero state (offline runs,
  training);
- ``step(features (n, 14), state (n, state_size)) -> (correction (n,), state)``: one sample of
  ``n`` cells (the residual node), the state flattened per cell.

Online, :class:`StreamingResidualModel` steps up to :data:`NUMPY_MAX_CELLS` cells in numpy
(:mod:`~dosoc_ros.estimation.residual_numpy`: the same equations and numbers to float32
rounding, without torch's per-call dispatch), more cells through the scripted ``step``.
"""

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import torch
from torch import nn

from dosoc_ros.estimation.features import FEATURE_NAMES, N_FEATURES
from dosoc_ros.estimation.residual_numpy import NumpyStep, numpy_step
from dosoc_ros.estimation.residual_parts import (
    FORMAT_VERSION,
    CheckedCorrector,
    dense_head,
    map_threads,
    register_scaling,
    silence_head,
)

GRU = "gru"
LSTM = "lstm"
#: The recurrent cells a streaming network may use.
CELLS = (GRU, LSTM)
#: Most cells one step runs in numpy; more go through the scripted module, whose faster gate
#: kernels then repay its dispatch (about 0.06 ms a call more than numpy's). Measured on the
#: shipped GRU (2 layers of 64): numpy 2.3x faster at 1 cell, 1.3x at 96, 1.1x at 256, 1.06x at
#: 384, 0.95x at 512.
NUMPY_MAX_CELLS = 256


class StreamingNet(nn.Module):
    """Scaling, recurrent layers and head of a streaming network (scripted as a subclass per cell)."""

    format_version: int
    feature_names: list[str]
    used_features: list[str]
    window: int
    clip: float
    arch: str
    hidden: int
    layers: int
    state_size: int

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
        if window < 1 or not clip > 0.0 or hidden < 1 or layers < 1:
            raise ValueError(
                f"window, hidden and layers must be >= 1 and clip > 0, got window={window}, "
                f"hidden={hidden}, layers={layers}, clip={clip}"
            )
        self.format_version = FORMAT_VERSION
        self.feature_names = list(FEATURE_NAMES)
        n_in = register_scaling(self, feature_mean, feature_std, used_features)
        self.window = int(window)
        self.clip = float(clip)
        self.hidden = int(hidden)
        self.layers = int(layers)
        self.rnn = self.make_rnn(n_in, hidden, layers)
        self.state_size = self.layers * self.hidden * self.states_per_unit()
        self.head = dense_head(hidden, head)

    def make_rnn(self, n_in: int, hidden: int, layers: int) -> nn.Module:
        raise NotImplementedError

    def states_per_unit(self) -> int:
        return 1

    def _inputs(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.feature_mean) * self.feature_scale).index_select(-1, self.feature_index)

    def _output(self, h: torch.Tensor) -> torch.Tensor:
        return self.clip * torch.tanh(self.head(h).squeeze(-1))

    def _layer_state(self, flat: torch.Tensor) -> torch.Tensor:
        """``(n, layers * hidden)`` per cell -> ``(layers, n, hidden)`` as the recurrent layer takes it."""
        return flat.reshape(flat.shape[0], self.layers, self.hidden).transpose(0, 1).contiguous()

    def _flat_state(self, layered: torch.Tensor) -> torch.Tensor:
        return layered.transpose(0, 1).reshape(layered.shape[1], self.layers * self.hidden)

    def silence(self) -> None:
        """Zero the output layer: the network then corrects nothing (``clip * tanh(0)``)."""
        silence_head(self.head)

    def n_trainable(self) -> int:
        """Trainable parameters (the scaling buffers are not trained)."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    def architecture(self) -> dict:
        """Layer sizes, as recorded in the model file."""
        return {
            "cell": self.arch,
            "layers": self.layers,
            "hidden": self.hidden,
            "bidirectional": False,
            "state": f"carried per cell from the start of the record ({self.state_size} floats)",
            "warm_up_samples": self.window,
            "head": [m.out_features for m in self.head if isinstance(m, nn.Linear)],
            "output": "clip * tanh",
            "trainable_parameters": self.n_trainable(),
        }


class StreamingGruNet(StreamingNet):
    """A streaming network of GRU layers; its state is each layer's hidden vector."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.arch = GRU

    def make_rnn(self, n_in: int, hidden: int, layers: int) -> nn.Module:
        return nn.GRU(n_in, hidden, num_layers=layers, batch_first=True)

    def forward(self, sequences: torch.Tensor) -> torch.Tensor:
        h, _ = self.rnn(self._inputs(sequences))
        return self._output(h)

    @torch.jit.export
    def step(self, features: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out, h = self.rnn(self._inputs(features).unsqueeze(1), self._layer_state(state))
        return self._output(out.squeeze(1)), self._flat_state(h)


class StreamingLstmNet(StreamingNet):
    """A streaming network of LSTM layers; its state is each layer's hidden and cell vectors."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.arch = LSTM

    def make_rnn(self, n_in: int, hidden: int, layers: int) -> nn.Module:
        return nn.LSTM(n_in, hidden, num_layers=layers, batch_first=True)

    def states_per_unit(self) -> int:
        return 2

    def forward(self, sequences: torch.Tensor) -> torch.Tensor:
        h, _ = self.rnn(self._inputs(sequences))
        return self._output(h)

    @torch.jit.export
    def step(self, features: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        half = self.layers * self.hidden
        hc = (self._layer_state(state[:, :half]), self._layer_state(state[:, half:]))
        out, (h, c) = self.rnn(self._inputs(features).unsqueeze(1), hc)
        return self._output(out.squeeze(1)), torch.cat([self._flat_state(h), self._flat_state(c)], dim=1)


def streaming_net(cell: str, *args, **kwargs) -> StreamingNet:
    """A streaming network of ``cell`` ("gru" or "lstm"); the other arguments as :class:`StreamingNet`."""
    nets = {GRU: StreamingGruNet, LSTM: StreamingLstmNet}
    if cell not in nets:
        raise ValueError(f"unknown streaming cell {cell!r}; choose one of {', '.join(CELLS)}")
    return nets[cell](*args, **kwargs)


@dataclass
class StreamingResidualModel(CheckedCorrector):
    """A scripted streaming network, ready for the pipeline and the residual node.

    Online, the caller keeps one state row per cell (:meth:`initial_state` at a record's start)
    and passes it to :meth:`step` with each sample's features. Offline, :meth:`correct_run` runs
    whole records. :meth:`correct` (the windowed protocol) treats each window as a record of
    its own: the correction after exactly those samples from a zero state. A step of up to
    :data:`NUMPY_MAX_CELLS` cells runs in numpy (:attr:`fast_step`), others as before.
    """

    streaming: ClassVar[bool] = True
    #: The step in numpy, read once from the module's weights; ``None`` for a layout it does not know.
    fast_step: NumpyStep | None = field(init=False, default=None, repr=False, compare=False)
    #: The module's state size, read once (an attribute of a scripted module costs 10 us a read).
    _state_size: int = field(init=False, default=0, repr=False, compare=False)
    #: Most cells whose numpy step calls no torch (so needs no torch thread setting).
    _torch_free_cells: int = field(init=False, default=0, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.fast_step = numpy_step(self.module)
        self._state_size = int(self.module.state_size)
        self._torch_free_cells = self.fast_step.numpy_product_cells if self.fast_step else 0

    @property
    def state_size(self) -> int:
        return self._state_size

    def initial_state(self, n_cells: int) -> np.ndarray:
        """The state of cells at the start of a record: zeros ``(n_cells, state_size)`` float32."""
        return np.zeros((n_cells, self.state_size), dtype=np.float32)

    def step(self, features: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Checked corrections ``(n,)`` for one sample's features ``(n, 14)``, and the next state."""
        raw, new_state = self.raw_step(features, state)
        return self.checked(raw), new_state

    def raw_step(self, features: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One unchecked step: the network's output ``(n,)`` (float64) and the next state (float32)."""
        features32 = np.ascontiguousarray(features, dtype=np.float32)
        size = self._state_size
        if (
            features32.ndim != 2
            or features32.shape[1] != N_FEATURES
            or state.shape != (len(features32), size)
        ):
            raise ValueError(
                f"streaming residual step expects features (n, {N_FEATURES}) and state "
                f"(n, {size}), got {np.shape(features)} and {state.shape}"
            )
        if self._in_numpy(features32, state):
            # without torch.get_num_threads (and np.asarray) a woken node measured 30-38 us less a step
            if len(features32) > self._torch_free_cells:
                self.set_threads()
            return self.fast_step(features32, state)
        self.set_threads()
        with torch.inference_mode():
            out, new_state = self.module.step(
                torch.from_numpy(features32), torch.from_numpy(np.ascontiguousarray(state))
            )
        return out.numpy().astype(np.float64), new_state.numpy()

    def _in_numpy(self, features32: np.ndarray, state: np.ndarray) -> bool:
        """Whether this step runs in numpy: a known layout, 1 to :data:`NUMPY_MAX_CELLS` cells, and a
        finite float32 state and finite features (anything else takes the scripted step, as before).

        ``isfinite(...).all()`` rather than one call fewer with ``isfinite(x.sum())``: in a node woken
        from sleep the sum's reduction loop, which nothing else on the message runs, measured
        9-35 us dearer than these loops, which the caller's own check of the new state runs."""
        return (
            self.fast_step is not None
            and 1 <= len(features32) <= NUMPY_MAX_CELLS
            and state.dtype == np.float32
            and bool(np.isfinite(features32).all())
            and bool(np.isfinite(state).all())
        )

    def correct(self, windows: np.ndarray) -> np.ndarray:
        """Checked corrections ``(n,)`` at the last sample of each window ``(n, T, 14)`` read as a record."""
        return self.checked(self.raw_correct(windows))

    def raw_correct(self, windows: np.ndarray) -> np.ndarray:
        """The network's output at the last sample of each window ``(n, T, 14)``, unchecked."""
        windows = np.asarray(windows)
        if windows.ndim != 3 or windows.shape[2] != N_FEATURES or windows.shape[1] < 1:
            raise ValueError(f"streaming residual model expects (n, T, {N_FEATURES}), got {windows.shape}")
        self.set_threads()
        return self._forward(np.ascontiguousarray(windows, dtype=np.float32))[:, -1]

    def _forward(self, sequences32: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return self.module(torch.from_numpy(sequences32)).numpy().astype(np.float64)

    def correct_run(self, features: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Corrections ``(n_seq, n_steps)`` of whole records from their start; zero before the
        ``window``-th sample of each record and outside ``mask``."""
        features32 = np.ascontiguousarray(features, dtype=np.float32)
        # One chunk of records per worker: each time step costs a fixed overhead per call, so
        # fewer, larger calls are faster (measured: 5.5 us/sample for 30 records in one call,
        # 8.5 in chunks of 8). The chunks, so the worker count, change a record's result only by
        # float32 rounding (at most 1e-9 measured; tested to 1e-8).
        chunk = max(1, -(-len(features32) // self.workers()))
        starts = list(range(0, len(features32), chunk))
        self.set_threads()
        parts = map_threads(lambda s: self._forward(features32[s : s + chunk]), starts, self.workers())
        raw = np.concatenate(parts) if parts else np.zeros(mask.shape)
        due = mask & (np.arange(mask.shape[1]) >= self.window - 1)[None, :]
        correction = np.zeros(mask.shape)
        correction[due] = self.checked(raw[due])
        return correction
