"""Argument checks shared by the library: errors name the argument, the value and what was expected."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["_abbrev", "_number", "_positive", "_series"]


def _abbrev(value, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for error messages."""
    text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _number(name: str, value, expected: str) -> float:
    """``value`` as a float, or TypeError naming ``name`` if it is not a real number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(
            f"{name} must be {expected}, got {_abbrev(value)} ({type(value).__name__})"
        )
    return float(value)


def _positive(name: str, value, *, allow_inf: bool = False) -> float:
    what = "a positive number" if allow_inf else "a positive finite number"
    v = _number(name, value, what)
    if not (v > 0) or (math.isinf(v) and not allow_inf):
        raise ValueError(f"{name} must be {what}, got {_abbrev(value)}")
    return v


def _series(name: str, value, *, allow_scalar: bool = False) -> np.ndarray:
    """A numeric 1-D array-like (or a scalar, if allowed) as a float64 array.

    Raises TypeError for None, strings, booleans, complex or object data and ValueError for
    the wrong number of dimensions, each naming the argument, the value and the expectation.
    """
    expected = "a numeric 1-D array-like" + (" or a number" if allow_scalar else "")
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise TypeError(f"{name} must be {expected}, got {_abbrev(value)}")
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested sequences
        raise ValueError(f"{name} must be {expected}, got {_abbrev(value)} ({exc})") from None
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be {expected} of real numbers, got {_abbrev(value)} "
            f"(dtype {arr.dtype})"
        )
    if arr.ndim > 1 or (arr.ndim == 0 and not allow_scalar):
        raise ValueError(
            f"{name} must be {expected}, got {_abbrev(value)} (shape {arr.shape})"
        )
    return arr.astype(float, copy=False)
