"""Argument checks shared by every law: fail at the boundary, by name, never as a silent NaN."""

from __future__ import annotations

import math

__all__ = ["finite", "nonnegative", "positive"]


def finite(name: str, value: float) -> float:
    """Return ``value`` if it is a finite real number, else raise ``ValueError`` naming it."""
    try:
        ok = math.isfinite(value)
    except TypeError:
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not ok:
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive(name: str, value: float) -> float:
    """Return ``value`` if it is finite and strictly positive, else raise ``ValueError``."""
    try:
        ok = math.isfinite(value) and value > 0.0
    except TypeError:
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not ok:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` if it is finite and >= 0, else raise ``ValueError``."""
    try:
        ok = math.isfinite(value) and value >= 0.0
    except TypeError:
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not ok:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return value
