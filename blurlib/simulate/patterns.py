"""Test patterns: step edges and checkerboards blurred by a Gaussian or a defocus disc.

These are the validation inputs of the estimator. :func:`step_edge` and :func:`checkerboard`
are analytic (no camera model, no optics): the exact erf profile of a step blurred by a
Gaussian, sampled at pixel centres, with optional additive noise and 8-bit rounding.
:func:`disc_step_edge` and :func:`disc_checkerboard` are blurred by a uniform disc through
the optics of :mod:`blurlib.simulate.camera` (sub-pixel PSF grid, pixel-area integration, no in-focus
floor), with the same grey levels and noise as the Gaussian ones.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import erf

from .camera import Checkerboard, TextureTarget, optical_image
from .optics import paper_camera

__all__ = ["step_edge", "checkerboard", "bar", "grating", "disc_step_edge", "disc_checkerboard",
           "disc_diameter", "random_phase_texture"]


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


# --- defocus-disc patterns, through the camera's optics -----------------------------------------
def disc_diameter(sigma: float) -> float:
    """Disc diameter (px) whose image through square pixels has moment-matched ``sigma`` (px).

    A disc of radius rho has a per-axis variance rho^2 / 4, the pixel's area adds 1/12:
    ``sigma^2 = (c / 4)^2 + 1/12`` for a diameter ``c``; ``sigma`` must exceed sqrt(1/12).
    """
    if not (sigma > math.sqrt(1.0 / 12.0)):
        raise ValueError(f"sigma must exceed sqrt(1/12) = 0.289 px (the pixel alone), got {sigma!r}")
    return 4.0 * math.sqrt(sigma * sigma - 1.0 / 12.0)


def _disc_camera(shape):
    from dataclasses import replace


    h, w = shape
    return replace(paper_camera("25mm"), width_px=int(w), height_px=int(h), sigma0_px=0.0)


def _px_per_mm(cam, distance_mm: float) -> float:
    f = cam.lens.focal_length_mm
    return (f / (distance_mm - f)) / cam.pixel_pitch_mm


def _grey(refl, low, amplitude, noise, quantise, seed):
    return _finish(low + amplitude * refl, noise, quantise, _rng(seed))


def disc_checkerboard(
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
    """An axis-aligned checkerboard of ``square_px`` squares, blurred by a uniform disc.

    Rendered by :func:`blurlib.simulate.camera.optical_image` (a board larger than the frame, no
    in-focus floor) with the disc of :func:`disc_diameter`, so the image's moment-matched
    blur, pixel area included, is ``sigma`` (px). Other parameters as in :func:`checkerboard`.
    """

    if not square_px > 0:
        raise ValueError(f"square_px must be > 0, got {square_px!r}")
    c = disc_diameter(sigma)
    cam = _disc_camera(shape)
    dist = 1000.0
    k = _px_per_mm(cam, dist)
    n_cols = int(shape[1] / square_px) + 4
    n_rows = int(shape[0] / square_px) + 4
    n_cols += n_cols % 2
    n_rows += n_rows % 2
    board = Checkerboard(square_mm=square_px / k, n_cols=n_cols, n_rows=n_rows, dark=0.0, light=1.0,
                         offset_mm=(phase[0] / k, phase[1] / k))
    refl = optical_image(cam, board, dist, psf="disc", blur_circle_px=c)
    return _grey(refl, low, amplitude, noise, quantise, seed)


def disc_step_edge(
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
    texels_per_px: int = 4,
) -> np.ndarray:
    """A straight step edge through the image centre, blurred by a uniform disc.

    The step is printed as a texture (``texels_per_px`` texels per pixel, anti-aliased) and
    imaged by :func:`blurlib.simulate.camera.optical_image` with the disc of :func:`disc_diameter`, so
    the moment-matched blur, pixel area included, is ``sigma`` (px); the texture's bilinear
    sampling adds about ``1 / (6 texels_per_px^2)`` px^2. Parameters as in :func:`step_edge`.
    """

    c = disc_diameter(sigma)
    h, w = shape
    cam = _disc_camera(shape)
    dist = 1000.0
    k = _px_per_mm(cam, dist)
    n = int(texels_per_px)
    pad = int(math.ceil(c)) + 4  # the texture reaches beyond the frame by the disc and more
    th, tw = (h + 2 * pad) * n, (w + 2 * pad) * n
    y, x = np.mgrid[0:th, 0:tw].astype(float)
    # texel centres in frame px, the frame's pixel centres at integer indices
    xs = (x + 0.5) / n - pad - 0.5
    ys = (y + 0.5) / n - pad - 0.5
    d = (xs - (w - 1) / 2) * math.cos(theta) + (ys - (h - 1) / 2) * math.sin(theta) - offset
    tex = np.clip(d * n + 0.5, 0.0, 1.0)
    target = TextureTarget(tex, width_mm=(w + 2 * pad) / k, background=0.0)
    refl = optical_image(cam, target, dist, psf="disc", blur_circle_px=c,
                         supersample=max(1, min(16, n)))
    return _grey(refl, low, amplitude, noise, quantise, seed)


# --- bars and gratings (the line model of blurlib.estimate.lines.model) -------------------------------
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


def random_phase_texture(beta: float, sigma: float, shape=(512, 512), *, std: float = 30.0,
                         noise: float = 1.0, seed: int = 0) -> np.ndarray:
    """A Gaussian random texture of power spectrum ``f^-beta`` (no edges, no bars: random
    phases), Gaussian-blurred by ``sigma`` (px) in the Fourier domain, grey std ``std`` at
    sigma 0.5 px, mean 125, plus noise, 8-bit. Natural images have ``beta`` about 2; the
    same ``seed`` gives the same texture at every sigma."""
    rng = np.random.default_rng(seed)
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    f = np.hypot(fx, fy)
    f[0, 0] = 1.0
    amp = f ** (-beta / 2.0)
    amp[0, 0] = 0.0
    white = np.fft.fft2(rng.normal(size=shape))
    base = np.real(np.fft.ifft2(white * amp * np.exp(-2.0 * math.pi**2 * 0.25 * f**2)))
    img = np.real(np.fft.ifft2(white * amp * np.exp(-2.0 * math.pi**2 * sigma**2 * f**2)))
    img = 125.0 + img * (std / base.std()) + rng.normal(0.0, noise, shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)
