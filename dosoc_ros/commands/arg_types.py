"""argparse types that check a number's range, so a bad option is refused with the reason."""

from __future__ import annotations

import argparse

from dosoc_ros.cell.profile import MAX_ACTIVATION_K


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be zero or more, got {value}")
    return value


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return value


def probability(text: str) -> float:
    value = float(text)
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {value}")
    return value


def fraction(text: str) -> float:
    value = float(text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1), got {value}")
    return value


def open_fraction(text: str) -> float:
    value = float(text)
    if not 0.0 < value < 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1), got {value}")
    return value


def soc(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be an SOC in [0, 1], got {value}")
    return value


def finite_float(text: str) -> float:
    value = float(text)
    if not abs(value) < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {value}")
    return value


def non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be zero or positive, got {value}")
    return value


#: The word ``--capacity-ah`` takes for "the capacity the training data deliver".
AUTO = "auto"


def capacity_or_auto(text: str) -> float | str:
    """A capacity in Ah, or ``auto`` (measure it from the data)."""
    if text.strip().lower() == AUTO:
        return AUTO
    try:
        return positive_float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a capacity in Ah or {AUTO}, got {text!r}") from None


def activation_k(text: str) -> float:
    """An Arrhenius B in kelvin, from 0 to the most a profile holds."""
    value = float(text)
    if not 0.0 <= value <= MAX_ACTIVATION_K:
        raise argparse.ArgumentTypeError(f"must be 0 to {MAX_ACTIVATION_K:g} K, got {value:g}")
    return value


def activation_or_auto(text: str) -> float | str:
    """``--activation-k``: ``auto`` or a B (:func:`activation_k`)."""
    if text == AUTO:
        return AUTO
    try:
        return activation_k(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"must be {AUTO} or 0 to {MAX_ACTIVATION_K:g} K, got {text}"
        ) from None
