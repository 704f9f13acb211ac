"""Analytic test patterns: Gaussian-blurred step edges and checkerboards, sampled at pixels.

These are the validation inputs of the estimator (no camera model, no optics): the exact
erf profile of a step blurred by a Gaussian, sampled at pixel centres, with optional additive
noise and 8-bit rounding. The physical renderer is :mod:`blurlib.camera`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

__all__ = ["step_edge", "checkerboard", "bar", "grating"]


def _rng(seed):
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _finish(img, noise, quantise, rng):
    if noise:
        img = img + rng.normal(0.0, noise, img.shape)
    if quantise:
        return np.clip(np.round(img), 0, 255).astype(np.uint8)
    return img


def step_edge(
    sigma: float,
    shape: tuple[int, int] = (128, 128),
    *,
    theta: float = 0.0,
    offset: float = 0.0,
    low: float = 60.0,
    amplitude: float = 130.0,
    noise: float = 1.0,
    quantise: bool = True,
    seed=None,
) -> np.ndarray:
    """A straight step edge through the image centre, blurred by a Gaussian.

    Parameters
    ----------
    sigma : float
        Gaussian blur (px), > 0.
    shape : (height, width)
        Image size (px).
    theta : float
        Direction of the edge normal (radians).
    offset : float
        Shift of the edge along its normal from the image centre (px).
    low, amplitude : float
        Grey level of the dark side and the step height (grey levels).
    noise : float
        Std of additive Gaussian noise (grey levels); 0 for none.
    quantise : bool
        Round and clip to uint8 (default) or return float64.
    seed : int, Generator or None
        Noise seed.

    Returns
    -------
    numpy.ndarray
        ``low + amplitude * Phi(d / sigma)`` with ``d`` the signed distance to the edge.
    """
    if not (sigma > 0):
        raise ValueError(f"sigma must be > 0 px, got {sigma!r}")
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(float)
    d = (x - (w - 1) / 2) * math.cos(theta) + (y - (h - 1) / 2) * math.sin(theta) - offset
    img = low + amplitude * 0.5 * (1.0 + erf(d / (math.sqrt(2.0) * sigma)))
    return _finish(img, noise, quantise, _rng(seed))


def _blurred_square_wave(u: np.ndarray, period: float, sigma: float) -> np.ndarray:
    """Gaussian-blurred +-1 square wave with transitions at multiples of period/2."""
    half = period / 2.0
    k0 = int(math.floor(u.min() / half)) - 2
    k1 = int(math.ceil(u.max() / half)) + 2
    # start from the value far left of every transition, then add each step
    level = 1.0 if (k0 % 2 == 0) else -1.0
    out = np.full_like(u, level)
    s = math.sqrt(2.0) * sigma
    for k in range(k0 + 1, k1 + 1):
        # at u = k*half the wave switches; after it the value is level_k
        step = -2.0 * level
        out = out + step * 0.5 * (1.0 + erf((u - k * half) / s))
        level = -level
    return out


def checkerboard(
    sigma: float,
    square_px: float,
    shape: tuple[int, int] = (240, 320),
    *,
    phase: tuple[float, float] = (0.37, 0.61),
    low: float = 60.0,
    amplitude: float = 130.0,
    noise: float = 1.0,
    quantise: bool = True,
    seed=None,
) -> np.ndarray:
    """An axis-aligned checkerboard of ``square_px`` squares, blurred by a Gaussian.

    The checkerboard is the product of two square waves, and a Gaussian is separable, so the
    blurred board is the product of two blurred square waves: exact, not a convolution.

    Parameters
    ----------
    sigma : float
        Gaussian blur (px).
    square_px : float
        Square size (px).
    shape : (height, width)
    phase : (px, py)
        Sub-pixel shift of the pattern (px).
    low, amplitude, noise, quantise, seed
        As in :func:`step_edge`.
    """
    if not (sigma > 0 and square_px > 0):
        raise ValueError(f"sigma and square_px must be > 0, got {sigma!r}, {square_px!r}")
    h, w = shape
    ux = np.arange(w, dtype=float) - phase[0]
    uy = np.arange(h, dtype=float) - phase[1]
    sx = _blurred_square_wave(ux, 2 * square_px, sigma)
    sy = _blurred_square_wave(uy, 2 * square_px, sigma)
    board = 0.5 * (1.0 + sy[:, None] * sx[None, :])
    img = low + amplitude * board
    return _finish(img, noise, quantise, _rng(seed))


def _signed_distance(shape, theta, offset):
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(float)
    return (x - (w - 1) / 2) * math.cos(theta) + (y - (h - 1) / 2) * math.sin(theta) - offset


def _check_bar(sigma, width):
    if not (sigma > 0):
        raise ValueError(f"sigma must be > 0 px, got {sigma!r}")
    if not (width > 0):
        raise ValueError(f"width must be > 0 px, got {width!r}")


def bar(
    sigma: float,
    width: float,
    shape: tuple[int, int] = (128, 128),
    *,
    theta: float = 0.0,
    offset: float = 0.0,
    low: float = 60.0,
    amplitude: float = 130.0,
    dark: bool = True,
    noise: float = 1.0,
    quantise: bool = True,
    seed=None,
) -> np.ndarray:
    """A straight bar (a thin line) of ``width`` px through the image centre, Gaussian-blurred.

    The bar is two opposite step edges ``width`` apart: its exact blurred profile is
    ``Phi((d + width/2) / sigma) - Phi((d - width/2) / sigma)`` (``d`` the signed distance to
    the bar's centre line), so the pattern is exact, not a convolution.

    Parameters
    ----------
    sigma : float
        Gaussian blur (px), > 0.
    width : float
        Bar width (px), > 0.
    shape, theta, offset, low, amplitude, noise, quantise, seed
        As in :func:`step_edge` (``offset`` moves the centre line along the normal).
    dark : bool
        A dark bar (``low``) on a bright ground (``low + amplitude``), default; False for a
        bright bar on a dark ground.
    """
    _check_bar(sigma, width)
    d = _signed_distance(shape, theta, offset)
    s = math.sqrt(2.0) * sigma
    inside = 0.5 * (erf((d + width / 2) / s) - erf((d - width / 2) / s))
    prof = 1.0 - inside if dark else inside
    return _finish(low + amplitude * prof, noise, quantise, _rng(seed))


def grating(
    sigma: float,
    width: float,
    shape: tuple[int, int] = (128, 128),
    *,
    theta: float = 0.0,
    offset: float = 0.0,
    low: float = 60.0,
    amplitude: float = 130.0,
    noise: float = 1.0,
    quantise: bool = True,
    seed=None,
) -> np.ndarray:
    """A square-wave grating of bars ``width`` px wide (period ``2 width``), Gaussian-blurred.

    Parameters
    ----------
    sigma : float
        Gaussian blur (px), > 0.
    width : float
        Bar width and gap (px), > 0: the half-period of the square wave.
    shape, theta, offset, low, amplitude, noise, quantise, seed
        As in :func:`step_edge`; ``offset`` shifts the pattern along its normal (px).
    """
    _check_bar(sigma, width)
    d = _signed_distance(shape, theta, offset)
    wave = _blurred_square_wave(d, 2.0 * width, sigma)
    return _finish(low + amplitude * 0.5 * (1.0 + wave), noise, quantise, _rng(seed))
