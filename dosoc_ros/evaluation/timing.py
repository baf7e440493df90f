"""The one timing helper of the benchmarks and the bench: timed calls, and summaries of repeats."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

T = TypeVar("T")


def timed(call: Callable[[], T]) -> tuple[T, float]:
    """The result of ``call()`` and its wall time in seconds."""
    start = time.perf_counter()
    result = call()
    return result, time.perf_counter() - start


def summary(values: Sequence[float]) -> dict:
    """Median, quartiles, min, max and count of ``values`` (one per repeat)."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.size == 0:
        raise ValueError("summary of zero values")
    q1, median, q3 = np.percentile(arr, [25.0, 50.0, 75.0])
    return {
        "median": float(median),
        "q1": float(q1),
        "q3": float(q3),
        "min": float(arr.min()),
        "max": float(arr.max()),
        "repeats": int(arr.size),
    }


def scaled(figure: dict, factor: float) -> dict:
    """A :func:`summary` with every value multiplied by ``factor`` (a unit change)."""
    return {k: (v * factor if k != "repeats" else v) for k, v in figure.items()}


def seconds_per_call(call: Callable[[], object], repeats: int, warmup: int = 1) -> list[float]:
    """Wall time of ``repeats`` calls of ``call`` after ``warmup`` untimed ones (caches, imports)."""
    for _ in range(warmup):
        call()
    return [timed(call)[1] for _ in range(repeats)]
