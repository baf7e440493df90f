"""A streaming network's step in numpy: the scripted step's numbers without torch's per-call cost.

One step of a few cells is a handful of small matrix products, yet a call into the scripted
module costs about 0.1 ms of dispatch however small it is, most of the node's time per message.
:func:`numpy_step` reads a streaming GRU or LSTM's weights once, as float32 numpy views of the
module's own tensors (so an in-place change of the weights, such as silencing the head, is
seen), and :class:`NumpyStep` runs the same equations as ``torch.nn.GRU`` / ``torch.nn.LSTM``
in the same float32 arithmetic: its outputs differ from the scripted step's by float32
rounding only (a test pins it). A module of any other layout gives no numpy step; its caller
then keeps the scripted one.

The activations are held unit-major, ``(units, n cells)``, so that each gate is a contiguous
block of rows (numpy's elementwise loops on column slices measured 2-4x slower). The gate
arithmetic is numpy's; the matrix products are numpy's for a few cells and ``torch.mm`` (one
call, no module dispatch) for more (:meth:`NumpyStep.product_for`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import torch
from torch import nn

#: Gate blocks per recurrent cell, in ``torch.nn`` row order: GRU (r, z, n), LSTM (i, f, g, o).
GATES = {"gru": 3, "lstm": 4}
#: The module-level weights besides the recurrent layers and the head.
SCALING_KEYS = ("feature_index", "feature_mean", "feature_scale")
#: The weights of recurrent layer ``k``, as ``torch.nn.GRU`` / ``torch.nn.LSTM`` name them.
LAYER_KEYS = ("weight_ih_l{k}", "weight_hh_l{k}", "bias_ih_l{k}", "bias_hh_l{k}")
#: Most cells whose matrix products numpy computes: up to there its call is the cheaper (a 192 x 64
#: weight times 1 and 16 cells: 1.3 and 4-5.5 us, ``torch.mm`` 3.8 and 6.5), beyond it the slower
#: (96 cells: 25 us on one thread, ``torch.mm`` 19).
NUMPY_PRODUCT_MAX_CELLS = 16
#: Largest product (multiply-adds) numpy computes: numpy's OpenBLAS runs larger ones on every
#: core whatever torch's thread setting (its worker threads measured idle up to 3.9e5, busy from
#: 5.2e5; 64 cells times a 192 x 64 weight then took a median 0.63 ms instead of 0.02 on the
#: loaded 2-core build machine).
NUMPY_PRODUCT_MAX_SIZE = 2**18

#: A matrix product ``w @ x`` of a weight ``(out, in)`` and unit-major activations ``(in, n)``.
Product = Callable[["Weight", np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Weight:
    """A weight matrix ``(out, in)``: the module's tensor and a numpy view of the same memory."""

    tensor: torch.Tensor
    array: np.ndarray

    @classmethod
    def of(cls, weight: torch.Tensor) -> Weight:
        """``weight`` (detached) and its numpy view: a change to either is a change to both."""
        return cls(weight, weight.numpy())


def numpy_product(w: Weight, x: np.ndarray) -> np.ndarray:
    """``w @ x`` in numpy: the cheapest call for a few cells."""
    return w.array @ x


def torch_product(w: Weight, x: np.ndarray) -> np.ndarray:
    """``w @ x`` by ``torch.mm``: faster for many cells, and on torch's threads."""
    return torch.mm(w.tensor, torch.from_numpy(x)).numpy()


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function in place, as ``0.5 + 0.5 tanh(x / 2)``: no overflow for any input."""
    x *= 0.5
    np.tanh(x, out=x)
    x *= 0.5
    x += 0.5
    return x


@dataclass(frozen=True)
class RecurrentLayer:
    """One GRU or LSTM layer's weights; biases as columns ``(rows, 1)`` for unit-major activations."""

    w_ih: Weight
    w_hh: Weight
    b_ih: np.ndarray
    b_hh: np.ndarray

    def gates(self, x: np.ndarray, h: np.ndarray, product: Product) -> tuple[np.ndarray, np.ndarray]:
        """``W_ih x + b_ih`` and ``W_hh h + b_hh``, each ``(gates * hidden, n)``."""
        gi = product(self.w_ih, x)
        gi += self.b_ih
        gh = product(self.w_hh, h)
        gh += self.b_hh
        return gi, gh

    def gru(self, x: np.ndarray, h: np.ndarray, product: Product) -> np.ndarray:
        """The next hidden state, as ``torch.nn.GRU``: ``n = tanh(W_in x + b_in + r (W_hn h + b_hn))``,
        ``h' = (h - n) z + n``."""
        hidden = len(h)
        gi, gh = self.gates(x, h, product)
        rz = gi[: 2 * hidden]
        rz += gh[: 2 * hidden]
        _sigmoid(rz)
        new = gh[2 * hidden :]
        new *= rz[:hidden]
        new += gi[2 * hidden :]
        np.tanh(new, out=new)
        h_next = h - new
        h_next *= rz[hidden:]
        h_next += new
        return h_next

    def lstm(
        self, x: np.ndarray, h: np.ndarray, c: np.ndarray, product: Product
    ) -> tuple[np.ndarray, np.ndarray]:
        """The next hidden and cell states, as ``torch.nn.LSTM``: ``c' = f c + i g``, ``h' = o tanh(c')``."""
        hidden = len(h)
        gates, gh = self.gates(x, h, product)
        gates += gh
        g = np.tanh(gates[2 * hidden : 3 * hidden])
        _sigmoid(gates)
        c_next = gates[hidden : 2 * hidden] * c
        c_next += gates[:hidden] * g
        return gates[3 * hidden :] * np.tanh(c_next), c_next


@dataclass(frozen=True)
class NumpyStep:
    """One step of a streaming network in numpy float32: scaling, recurrent layers, head, clip * tanh.

    The state layout is the scripted step's: per cell, each layer's hidden vector (and, LSTM,
    then each layer's cell vector), layer by layer.
    """

    cell: str
    feature_index: np.ndarray
    feature_mean: np.ndarray
    feature_scale: np.ndarray
    layers: tuple[RecurrentLayer, ...]
    head: tuple[tuple[Weight, np.ndarray], ...]
    clip: float

    @property
    def hidden(self) -> int:
        return self.layers[0].w_hh.array.shape[1]

    @cached_property
    def numpy_product_cells(self) -> int:
        """Most cells whose products numpy computes: :data:`NUMPY_PRODUCT_MAX_CELLS`, fewer where that
        many would make the largest product exceed :data:`NUMPY_PRODUCT_MAX_SIZE`."""
        weights = [w for layer in self.layers for w in (layer.w_ih, layer.w_hh)] + [w for w, _ in self.head]
        return min(NUMPY_PRODUCT_MAX_CELLS, NUMPY_PRODUCT_MAX_SIZE // max(w.array.size for w in weights))

    def product_for(self, n_cells: int) -> Product:
        """The faster matrix product for ``n_cells`` cells that keeps to one thread (see the constants)."""
        return numpy_product if n_cells <= self.numpy_product_cells else torch_product

    def __call__(self, features32: np.ndarray, state32: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The output ``(n,)`` (float64) and next state ``(n, state_size)`` (float32, a new array) for
        float32 features ``(n, 14)`` and state."""
        product = self.product_for(len(features32))
        x = ((features32 - self.feature_mean) * self.feature_scale)[:, self.feature_index].T
        new_state = np.empty_like(state32)
        hidden = self.hidden
        half = len(self.layers) * hidden  # an LSTM's cell vectors follow its hidden vectors
        for k, layer in enumerate(self.layers):
            cols = slice(k * hidden, (k + 1) * hidden)
            if self.cell == "gru":
                x = layer.gru(x, state32[:, cols].T, product)
            else:
                x, c = layer.lstm(x, state32[:, cols].T, state32[:, half:][:, cols].T, product)
                new_state[:, half:][:, cols] = c.T
            new_state[:, cols] = x.T
        return self._output(x, product), new_state

    def _output(self, h: np.ndarray, product: Product) -> np.ndarray:
        """The dense head (ReLU between layers), then ``clip * tanh``, as the scripted ``_output``."""
        for weight, bias in self.head[:-1]:
            h = product(weight, h)
            h += bias
            np.maximum(h, 0.0, out=h)
        weight, bias = self.head[-1]
        out = product(weight, h)
        out += bias
        return (self.clip * np.tanh(out[0])).astype(np.float64)


def numpy_step(module: torch.jit.ScriptModule | nn.Module) -> NumpyStep | None:
    """The numpy step of a streaming GRU or LSTM ``module`` (scripted or not); ``None`` when its layout
    is not the one :class:`NumpyStep` computes (another cell, other weights, another head)."""
    cell = getattr(module, "arch", None)
    if cell not in GATES:
        return None
    hidden, n_layers = int(module.hidden), int(module.layers)
    weights = {name: t.detach() for name, t in module.state_dict().items()}
    layers = _layers(weights, GATES[cell], hidden, n_layers)
    head = _head(module, weights, hidden)
    if layers is None or head is None or not _scaling_fits(weights, layers):
        return None
    expected = {*SCALING_KEYS, *(f"rnn.{key.format(k=k)}" for k in range(n_layers) for key in LAYER_KEYS)}
    expected |= {f"head.{i}.{p}" for i in range(0, 2 * len(head), 2) for p in ("weight", "bias")}
    if set(weights) != expected:
        return None
    return NumpyStep(
        cell,
        weights["feature_index"].numpy(),
        weights["feature_mean"].numpy(),
        weights["feature_scale"].numpy(),
        layers,
        head,
        float(module.clip),
    )


def _column(bias: torch.Tensor) -> np.ndarray:
    """A bias vector as a ``(rows, 1)`` numpy view, to add to unit-major activations."""
    return bias.numpy()[:, None]


def _layers(
    weights: Mapping[str, torch.Tensor], gates: int, hidden: int, n_layers: int
) -> tuple[RecurrentLayer, ...] | None:
    """The recurrent layers' weights, each checked for shape: ``gates * hidden`` rows, inputs chained."""
    layers = []
    n_in = None
    rows = gates * hidden
    for k in range(n_layers):
        names = [f"rnn.{key.format(k=k)}" for key in LAYER_KEYS]
        if any(name not in weights or weights[name].dtype != torch.float32 for name in names):
            return None
        w_ih, w_hh, b_ih, b_hh = (weights[name] for name in names)
        if w_hh.shape != (rows, hidden) or b_ih.shape != (rows,) or b_hh.shape != (rows,):
            return None
        if w_ih.ndim != 2 or w_ih.shape[0] != rows or (n_in is not None and w_ih.shape[1] != n_in):
            return None
        n_in = hidden
        layers.append(RecurrentLayer(Weight.of(w_ih), Weight.of(w_hh), _column(b_ih), _column(b_hh)))
    return tuple(layers) if layers else None


def _head(
    module: torch.jit.ScriptModule | nn.Module, weights: Mapping[str, torch.Tensor], hidden: int
) -> tuple[tuple[Weight, np.ndarray], ...] | None:
    """The dense head as (weight, bias column) pairs, if it is Linear, ReLU, ..., Linear from
    ``hidden`` inputs to one output."""
    kinds = [getattr(m, "original_name", type(m).__name__) for m in module.head.children()]
    if len(kinds) % 2 != 1 or kinds != ["Linear", "ReLU"] * (len(kinds) // 2) + ["Linear"]:
        return None
    pairs = []
    n_in = hidden
    for i in range(0, len(kinds), 2):
        weight, bias = weights.get(f"head.{i}.weight"), weights.get(f"head.{i}.bias")
        if weight is None or bias is None or weight.dtype != torch.float32 or bias.dtype != torch.float32:
            return None
        if weight.ndim != 2 or weight.shape[1] != n_in or bias.shape != weight.shape[:1]:
            return None
        n_in = weight.shape[0]
        pairs.append((Weight.of(weight), _column(bias)))
    return tuple(pairs) if n_in == 1 else None


def _scaling_fits(weights: Mapping[str, torch.Tensor], layers: tuple[RecurrentLayer, ...]) -> bool:
    """The scaling buffers are float32 per feature and the feature index feeds the first layer."""
    index, mean, scale = (weights[name] for name in SCALING_KEYS)
    return (
        index.dtype == torch.long
        and mean.dtype == scale.dtype == torch.float32
        and mean.shape == scale.shape
        and index.ndim == 1
        and len(index) == layers[0].w_ih.array.shape[1]
        and bool(((index >= 0) & (index < len(mean))).all())
    )
