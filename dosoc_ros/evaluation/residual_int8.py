"""The paper's BiLSTM with int8 dynamic quantization (``torch.ao``), to measure what it costs in accuracy.

Dynamic quantization stores the LSTM and dense weights as int8 and quantizes the activations
on the fly at every call (fbgemm kernels on x86); the scaling, attention softmax and output
stay float32. The quantized network is scripted and saved like any other model file, so
the benchmarks run it through their own code, unchanged (``dosoc benchmark --params``).
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from pathlib import Path

import torch
from torch import nn

from dosoc_ros.estimation.residual import (
    ResidualModel,
    ResidualNet,
    eager_bilstm,
    load_residual,
    save_residual,
)

#: What the model file's training record says about the quantization.
QUANTIZATION = "int8 dynamic (torch.ao.quantization.quantize_dynamic, qint8, LSTM and Linear layers)"


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """torch.ao's deprecation notices (the API moves to torchao) say nothing about the numbers."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=UserWarning)
        warnings.simplefilter("ignore", category=DeprecationWarning)
        yield


def quantized(net: ResidualNet) -> nn.Module:
    """``net`` with its LSTM and Linear layers dynamically quantized to int8."""
    with _quiet():
        return torch.ao.quantization.quantize_dynamic(net, {nn.LSTM, nn.Linear}, dtype=torch.qint8)


def write_int8(source: Path, path: Path) -> Path:
    """The BiLSTM model file ``source`` quantized to int8 and written to ``path`` as a model file;
    its training record is the source's, with the quantization added."""
    model = load_residual(source)
    if not isinstance(model, ResidualModel):
        raise ValueError(f"{source}: int8 quantization is measured for the paper's BiLSTM, not {model.arch}")
    training = {
        **model.metadata.get("training", {}),
        "quantization": QUANTIZATION,
        "quantized_from": str(source),
    }
    with _quiet():
        return save_residual(path, quantized(eager_bilstm(model)), training)


def int8_model(source: Path) -> ResidualModel:
    """The int8 BiLSTM of ``source`` in memory, ready for the pipeline."""
    model = load_residual(source)
    net = quantized(eager_bilstm(model))
    return ResidualModel(net, model.metadata, model.path, model.threads)
