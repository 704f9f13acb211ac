"""Stage 4 of the estimator: the edge model and its inversion, ratio -> blur sigma (px).

Part of :mod:`blurlib.estimate` (docs/theory.md, "The re-blur estimator").
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["reblur_ratio", "invert_ratio", "SIGMA_MIN"]

#: Smallest blur the inversion reports (px); below it the block is marked BELOW_RANGE.
SIGMA_MIN = 0.05


def reblur_ratio(sigma, scales) -> np.ndarray:
    """Ratio of gradient differences at an edge of blur ``sigma`` (px) for ``scales``.

    Parameters
    ----------
    sigma : float or array_like
        Edge blur (px).
    scales : (t0, t1, t2)
        Total Gaussian scales (px) of the three measurements, ``t0 < t1 < t2``; ``t0 = 0``
        is the original image of Hu & de Haan.

    Returns
    -------
    numpy.ndarray
        ``(1/sqrt(s^2+t0^2) - 1/sqrt(s^2+t1^2)) / (1/sqrt(s^2+t1^2) - 1/sqrt(s^2+t2^2))``.
        With ``t0 = 0`` this is the ``r_0`` of docs/theory.md, "The re-blur estimator": decreasing in sigma,
        tending to ``t1^2 / (t2^2 - t1^2)`` as sigma grows.
    """
    s = np.asarray(sigma, dtype=float)
    t0, t1, t2 = scales
    g0 = 1.0 / np.sqrt(s * s + t0 * t0)
    g1 = 1.0 / np.sqrt(s * s + t1 * t1)
    g2 = 1.0 / np.sqrt(s * s + t2 * t2)
    return (g0 - g1) / (g1 - g2)


@lru_cache(maxsize=64)
def _lut(scales: tuple) -> tuple[np.ndarray, np.ndarray]:
    grid = np.geomspace(SIGMA_MIN, 400.0, 4096)
    r = reblur_ratio(grid, scales)
    return r[::-1].copy(), grid[::-1].copy()  # increasing r


def invert_ratio(r, scales, inversion: str = "exact") -> np.ndarray:
    """Blur sigma (px) from a measured ratio ``r`` at ``scales`` = (t0, t1, t2).

    ``"exact"`` inverts :func:`reblur_ratio` by a monotone lookup table (4096 log-spaced
    nodes, linear interpolation: relative error below 1e-5 over 0.05-400 px). ``"approx"``
    applies Hu & de Haan's closed form to the pre-smoothed image and removes the
    pre-smoothing in quadrature. Ratios beyond the model's range give NaN.
    """
    r = np.asarray(r, dtype=float)
    t0, t1, t2 = scales
    if inversion == "exact":
        rr, ss = _lut(tuple(float(t) for t in scales))
        out = np.interp(r, rr, ss, left=np.nan, right=np.nan)
        return out
    if inversion == "approx":
        sa = math.sqrt(t1 * t1 - t0 * t0)
        sb = math.sqrt(t2 * t2 - t0 * t0)
        with np.errstate(invalid="ignore", divide="ignore"):
            sp = sa * sb / ((sb - sa) * r + sb)
            out = np.sqrt(np.maximum(sp * sp - t0 * t0, 0.0))
        return np.where(r > 0, out, np.nan)
    raise ValueError(f"inversion must be 'exact' or 'approx', got {inversion!r}")

