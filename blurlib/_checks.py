"""Argument checks shared by the library: errors name the argument, the value and what was expected."""

from __future__ import annotations

import math
import numbers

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


def _is_missing(x) -> bool:
    """None or pandas.NA (checked by type name: this module does not import pandas)."""
    return x is None or type(x).__name__ == "NAType"


def _object_to_float(name: str, arr: np.ndarray, value, expected: str) -> np.ndarray:
    """An object array of numbers and missing values (None, pandas.NA) as float64, NaN missing."""
    out = np.empty(arr.shape, float)
    flat, dst = arr.reshape(-1), out.reshape(-1)
    for i, x in enumerate(flat):
        if _is_missing(x):
            dst[i] = np.nan
        elif isinstance(x, (numbers.Real, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)):
            dst[i] = float(x)
        else:
            raise TypeError(
                f"{name} must be {expected} of real numbers (None for a missing value), got "
                f"{_abbrev(x)} ({type(x).__name__}) at index {i} in {_abbrev(value)}"
            )
    return out


def _series(name: str, value, *, allow_scalar: bool = False) -> np.ndarray:
    """A numeric 1-D array-like (or a scalar, if allowed) as a float64 array.

    Accepted alike: lists, tuples, NumPy arrays of any integer or float dtype and pandas
    Series (numpy-backed or nullable ``Int64``/``Float64``). The values are taken in their
    order: a Series' index is dropped (positions, not labels; the result is a NumPy array).
    A missing value (``None`` or ``pandas.NA`` in a list or an object Series, NA in a
    nullable Series) becomes NaN, which every series function treats as a missing sample.

    Raises TypeError for None itself, strings, booleans, complex, datetime or other
    non-numeric elements (naming the first one and its index) and ValueError for the wrong
    number of dimensions, each naming the argument, the value and the expectation.
    """
    expected = "a numeric 1-D array-like" + (" or a number" if allow_scalar else "")
    if value is None or isinstance(value, (str, bytes, bool, np.bool_)):
        raise TypeError(f"{name} must be {expected}, got {_abbrev(value)}")
    dtype = getattr(value, "dtype", None)
    if hasattr(value, "to_numpy") and dtype is not None and not isinstance(dtype, np.dtype):
        # a pandas extension dtype (Int64, Float64, boolean, string, category ...)
        if getattr(dtype, "kind", "O") in "iuf":
            value = value.to_numpy(dtype=float, na_value=np.nan)
        else:
            raise TypeError(
                f"{name} must be {expected} of real numbers, got {_abbrev(value)} (dtype {dtype})"
            )
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested sequences
        raise ValueError(f"{name} must be {expected}, got {_abbrev(value)} ({exc})") from None
    if arr.ndim > 1 or (arr.ndim == 0 and not allow_scalar):
        raise ValueError(
            f"{name} must be {expected}, got {_abbrev(value)} (shape {arr.shape})"
        )
    if arr.dtype == object:
        return _object_to_float(name, arr, value, expected)
    if arr.dtype.kind not in "iuf":
        raise TypeError(
            f"{name} must be {expected} of real numbers, got {_abbrev(value)} "
            f"(dtype {arr.dtype})"
        )
    return arr.astype(float, copy=False)


def _int(name: str, value, lo: int, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]`` (``hi`` None: no upper bound), or TypeError (not an
    integer; a bool is refused) / ValueError (out of range) naming ``name``."""
    expected = f"an int >= {lo}" if hi is None else f"an int in [{lo}, {hi}]"
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be {expected}, got {_abbrev(value)} ({type(value).__name__})")
    if value < lo or (hi is not None and value > hi):
        raise ValueError(f"{name} must be {expected}, got {value!r}")
    return int(value)


def _choice(name: str, value, options):
    """``value`` if it is one of ``options`` (strings), else TypeError / ValueError naming ``name``."""
    if not isinstance(value, str):
        raise TypeError(f"{name} must be one of {options}, got {_abbrev(value)} ({type(value).__name__})")
    if value not in options:
        raise ValueError(f"{name} must be one of {options}, got {value!r}")
    return value
