"""Blur estimation by re-blurring (Hu & de Haan), with an exact inversion and scale selection.

The method
----------
A step edge of amplitude ``a`` blurred by a Gaussian of std ``sigma`` is re-blurred with
``sigma_a < sigma_b``.  Hu & de Haan [1]_ form the ratio of differences
``r = (I - I_a) / (I_a - I_b)``, independent of ``a`` and of the offset, and largest at the
edge, where (docs/theory.md, "The re-blur estimator")

    r_0(sigma) = (1/sigma - 1/sqrt(sigma^2 + sigma_a^2))
                 / (1/sqrt(sigma^2 + sigma_a^2) - 1/sqrt(sigma^2 + sigma_b^2)).

At the edge centre numerator and denominator of the intensity ratio both vanish; their limit
is the same ratio of the *gradients*, since the gradient of a blurred step peaks at
``a / (sqrt(2 pi) sigma)``. blurlib evaluates the ratio in that well-defined form:

1. Three derivative images at the total scales ``t = (presmooth, sigma_a, sigma_b)``: the
   image is pre-smoothed by ``presmooth = sigma_a / 2`` (so the finest derivative is well
   sampled; the inversion removes it exactly). Each derivative is a sampled Gaussian
   derivative *across* the edge's dominant axis and a fixed 1 px Gaussian *along* it, the
   same at every scale: a modulation along the edge (a checkerboard corner, a junction)
   then multiplies the three measurements alike and cancels in the ratio.
2. Edge pixels are the local maxima of the middle derivative along the dominant axis above a
   noise-adaptive threshold (the noise is estimated from the image, so the result does not
   depend on the grey-level scale).
   An edge pixel with an opposite-signed edge within ``2.5 sigma_b`` along the profile
   (the other side of a thin line, fine texture) is not used at that level: the step model
   does not hold there, and the coarse gradient would fall faster than the fine one and read
   as a large blur. A block whose edges all fail this is ``AMBIGUOUS``.
3. Each derivative's peak is read at the sub-pixel edge position by a three-point
   log-quadratic interpolation (exact for the Gaussian profile of a blurred step).
4. Per block, ``r = sum(g_0 - g_a) / sum(g_a - g_b)`` over its edge pixels.
5. ``inversion="exact"`` inverts ``r(sigma)`` (the formula above with the pre-smoothing
   included, :func:`reblur_ratio`) by a monotone lookup table; an oblique edge's profile
   along the axis is stretched by ``1/cos(theta)``, which is undone with the edge direction.
   ``inversion="approx"`` uses the published closed form
   ``sigma ~ sigma_a sigma_b / ((sigma_b - sigma_a) r + sigma_b)`` on the original image,
   which assumes ``sigma << sigma_a`` and saturates below ``sigma_a``.

Scale selection
---------------
One re-blur pair serves about an octave and a half of blur. By default three levels are
computed, ``(sigma_a, sigma_b) = (2, 4), (4, 8), (8, 16)`` px; the coarse two run on a
Gaussian pyramid (planes halved by ``cv2.pyrDown``) with the same small kernels, which the
scale invariance of the model allows; the pyramid's own blur is removed in the inversion.
For every block and level the estimate's relative std is predicted from the image noise, the
block's edge strength and the slope of the model. The levels are then blended in log-blur:
a level weighs most where the blur is half its ``sigma_a`` (its pre-smoothing scale, where
even a non-Gaussian PSF is seen through a kernel at least as wide as itself), its weight
falls to zero two octaves away, it also needs its *own* estimate inside that band, and it
fades out as its predicted precision goes from ``precision`` (default 5 %) to four times
that. The weights are taken at the blend itself (a fixed point). Every part of this is
continuous, so the estimate has no steps when the blur passes from one level to the next,
even for a defocus disc (which reads about 1.2-1.3 x its moment-matched sigma). A block
whose blur exceeds what the coarsest level resolves is ``BEYOND_RANGE`` (NaN): with the
default levels, somewhere between 12 and 24 px, depending on noise and contrast. A pair
given by the caller is used as it is, as one level.

References
----------
.. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", Proc. IEEE International
       Conference on Image Processing (ICIP), 2006, pp. 617-620,
       doi:10.1109/ICIP.2006.312411.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from enum import IntEnum
from functools import lru_cache

import cv2
import numpy as np

from . import _lines

__all__ = [
    "BlockStatus",
    "BlockModel",
    "BlurMap",
    "WindowStats",
    "blur_map",
    "mean_blur",
    "central_window",
    "reblur_ratio",
    "invert_ratio",
    "DEFAULT_LEVELS",
    "EstimatorSettings",
]

#: Default re-blur pairs (sigma_a, sigma_b) in pixels, finest first.
DEFAULT_LEVELS: tuple[tuple[float, float], ...] = ((2.0, 4.0), (4.0, 8.0), (8.0, 16.0))
#: A level has full weight where the blur is this multiple of its sigma_a (px/px).
LEVEL_CENTRE = 0.5
#: Half-width (octaves) of a level's triangular blending weight.
BLEND_OCTAVES = 2.0
#: Fixed-point steps of the scale blending (see blur_map's selection stage).
BLEND_STEPS = 6
#: A level is trusted up to this multiple of its sigma_a.
LEVEL_UPPER = 3.0
#: Relative change of the coarse gradient allowed along a straight edge (over +-t2).
STRAIGHT_TOL = 0.03
#: Smoothing (px) along the edge, the same at every scale, so that a modulation along the
#: edge (a corner, a junction) multiplies all three measurements alike and cancels.
ALONG_EDGE = 1.0
#: An opposite-signed edge nearer than LINE_REACH * sigma_b (px) makes an edge pixel
#: ambiguous at that level; at 2.5 sigma_b it would still lower the coarse gradient by ~4 %.
LINE_REACH = 2.5
#: ... when its derivative is at least this fraction of the edge's own (weaker ones bias little).
LINE_RATIO = 0.3
#: Smallest blur the inversion reports (px); below it the block is marked BELOW_RANGE.
SIGMA_MIN = 0.05


class BlockStatus(IntEnum):
    """Why a block of a :class:`BlurMap` holds a value or NaN."""

    VALID = 0
    NO_EDGE = 1  #: no edge pixel above the noise threshold in the block
    BEYOND_RANGE = 2  #: blur larger than the coarsest level can measure
    SATURATED = 3  #: the only edges touch clipped (saturated) pixels
    UNSTABLE = 4  #: the edge model failed (non-monotone gradients across scales)
    BELOW_RANGE = 5  #: ratio above the model's maximum: blur below SIGMA_MIN
    AMBIGUOUS = 6  #: opposite edges within reach that no model fits (junctions, irregular texture)
    TOO_FINE = 7  #: opposite edges nearer, or a grating finer, than the sampling and blur can carry


class BlockModel(IntEnum):
    """Which edge model a block's estimate used (:attr:`BlurMap.model`)."""

    NONE = 0  #: no estimate
    STEP = 1  #: isolated step edges (Hu & de Haan's model)
    LINE = 2  #: bars / thin lines: an opposite edge on one side (blurlib._lines)
    GRATING = 3  #: gratings: opposite edges at equal spacing on both sides (blurlib._lines)


@dataclass(frozen=True)
class EstimatorSettings:
    """Settings of :func:`blur_map` (all lengths in pixels).

    Parameters
    ----------
    levels : tuple of (sigma_a, sigma_b)
        Re-blur pairs, finest first.
    presmooth : float or None
        Pre-smoothing sigma (px); None means sigma_a / 2 of each level.
    block : int
        Block size (px) of the map's grid.
    snr : float
        Edge pixels need a middle-scale gradient of at least ``snr`` times its noise std.
    min_edge_pixels : int
        Edge pixels a block needs at a level.
    inversion : {"exact", "approx"}
    """

    levels: tuple = DEFAULT_LEVELS
    presmooth: float | None = None
    block: int = 16
    snr: float = 8.0
    min_edge_pixels: int = 4
    inversion: str = "exact"


@dataclass(frozen=True)
class WindowStats:
    """Blur statistics of the valid blocks in a window (pixels)."""

    mean: float
    std: float
    median: float
    n_valid: int
    n_blocks: int


@dataclass(frozen=True)
class BlurMap:
    """Per-block Gaussian blur estimates of an image.

    Attributes
    ----------
    sigma : numpy.ndarray
        ``(n_rows, n_cols)`` float array: blur sigma (px) per block, NaN where invalid.
    status : numpy.ndarray
        ``(n_rows, n_cols)`` int8 array of :class:`BlockStatus` codes: why a block is NaN.
    level : numpy.ndarray
        Index into ``levels`` of the re-blur pair each block used (-1 where none).
    n_edge : numpy.ndarray
        Edge pixels the chosen level found in each block.
    block : int
        Block size (px); block (i, j) covers rows ``i*block:(i+1)*block``.
    image_shape : tuple of int
        (height, width) of the image (px).
    levels : tuple of (sigma_a, sigma_b)
        The re-blur pairs (px).
    inversion : str
    noise_sigma : float
        The image's estimated noise std, in the units of the luminance in [0, 1].
    model : numpy.ndarray
        ``(n_rows, n_cols)`` int8 array of :class:`BlockModel` codes: the edge model (step,
        line, grating) of the level that weighs most in each block's estimate.
    """

    sigma: np.ndarray
    status: np.ndarray
    level: np.ndarray
    n_edge: np.ndarray
    block: int
    image_shape: tuple
    levels: tuple
    inversion: str
    noise_sigma: float
    model: np.ndarray | None = None
    _extra: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of blocks holding an estimate."""
        return self.status == BlockStatus.VALID

    def reasons(self) -> dict:
        """Count of blocks per :class:`BlockStatus` name."""
        codes, counts = np.unique(self.status, return_counts=True)
        return {BlockStatus(int(c)).name: int(n) for c, n in zip(codes, counts)}

    def block_mask(self, window=None) -> np.ndarray:
        """Blocks whose centre lies inside ``window`` (see :func:`central_window`)."""
        x0, y0, x1, y1 = _resolve_window(window, self.image_shape)
        b = self.block
        cy = (np.arange(self.sigma.shape[0]) + 0.5) * b
        cx = (np.arange(self.sigma.shape[1]) + 0.5) * b
        return ((cy >= y0) & (cy < y1))[:, None] & ((cx >= x0) & (cx < x1))[None, :]

    def stats(self, window=None) -> WindowStats:
        """Mean, std, median and count of the valid blocks in ``window`` (px)."""
        m = self.block_mask(window)
        vals = self.sigma[m & self.valid]
        n = int(vals.size)
        if n == 0:
            return WindowStats(math.nan, math.nan, math.nan, 0, int(m.sum()))
        return WindowStats(
            float(vals.mean()),
            float(vals.std(ddof=1)) if n > 1 else math.nan,
            float(np.median(vals)),
            n,
            int(m.sum()),
        )

    def to_image(self) -> np.ndarray:
        """The map at image resolution (each block's value repeated), NaN where invalid."""
        b = self.block
        full = np.repeat(np.repeat(self.sigma, b, axis=0), b, axis=1)
        h, w = self.image_shape
        out = np.full((h, w), np.nan)
        out[: full.shape[0], : full.shape[1]] = full[:h, :w]
        return out


# --- input handling ---------------------------------------------------------------------------
def _describe(x) -> str:
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"
    s = repr(x)
    return s if len(s) < 60 else s[:57] + "..."


def as_luminance(image) -> tuple[np.ndarray, np.ndarray | None]:
    """Convert an image to float32 luminance in [0, 1] and a mask of clipped pixels.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA (alpha dropped); uint8,
        uint16 or float. Integer images are scaled by their dtype's maximum, so the result
        does not depend on the bit depth; floats are used as they are.

    Returns
    -------
    lum : numpy.ndarray
        float32 ``(H, W)``.
    clipped : numpy.ndarray or None
        Pixels at the integer dtype's minimum or maximum in any channel (None for floats).
    """
    if image is None or not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy array (H, W) or (H, W, 3|4), got {_describe(image)}")
    if image.dtype.kind not in "uif" or image.dtype == np.bool_:
        raise TypeError(
            f"image must have an unsigned integer or float dtype, got {_describe(image)}"
        )
    if image.ndim == 3 and image.shape[2] in (3, 4):
        rgb = image[..., :3]
    elif image.ndim == 2:
        rgb = None
    else:
        raise ValueError(
            f"image must be 2-D (H, W) or 3-D (H, W, 3|4), got {_describe(image)}"
        )
    if image.size == 0:
        raise ValueError(f"image must not be empty, got {_describe(image)}")
    clipped = None
    if image.dtype.kind in "ui":
        info = np.iinfo(image.dtype)
        if image.dtype.kind == "i" and image.min() < 0:
            raise ValueError(f"image of signed integer dtype must be >= 0, got min {image.min()}")
        src = image if rgb is None else rgb
        hi = info.max
        clipped = (src == hi) | (src == 0)
        if clipped.ndim == 3:
            clipped = clipped.any(axis=2)
        scale = 1.0 / hi
    else:
        if not np.all(np.isfinite(image)):
            raise ValueError("image must hold finite values; got NaN or inf pixels")
        scale = 1.0
    if rgb is None:
        lum = image.astype(np.float32) * np.float32(scale)
    else:
        w = np.array([0.299, 0.587, 0.114], np.float32) * np.float32(scale)
        lum = rgb.astype(np.float32) @ w
    return np.ascontiguousarray(lum, dtype=np.float32), clipped


def noise_sigma(lum: np.ndarray, clipped: np.ndarray | None = None, levels: int | None = None) -> float:
    """Robust noise std of an image (its units), from the median of a Laplacian difference.

    Immerkaer's operator ``[[1,-2,1],[-2,4,-2],[1,-2,1]]`` cancels smooth structure; its
    response to white noise of std ``s`` has std ``6 s``. The median (not the mean) of its
    absolute value keeps edges from inflating the estimate. Pixels next to ``clipped`` ones
    are left out (a clipped area has no noise), and for an integer image of ``levels`` grey
    levels the result is at least the quantisation noise, 1 / (levels - 1) / sqrt(12).

    References
    ----------
    .. [1] J. Immerkaer, "Fast noise variance estimation", Computer Vision and Image
           Understanding 64(2), 1996, doi:10.1006/cviu.1996.0060.
    """
    k = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    resp = np.abs(cv2.filter2D(lum, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT))
    keep = np.ones(lum.shape, bool)
    keep[[0, -1], :] = False
    keep[:, [0, -1]] = False
    if clipped is not None and clipped.any():
        near = cv2.dilate(clipped.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        keep &= ~near
    # every second row and column: a median of a quarter of the pixels is as robust and 4x
    # cheaper; the subsampling is fixed, so the result stays deterministic
    vals = resp[::2, ::2][keep[::2, ::2]]
    est = float(1.4826 * np.median(vals) / 6.0) if vals.size else 0.0
    if levels:
        est = max(est, 1.0 / (levels - 1) / math.sqrt(12.0))
    return est


# --- the model --------------------------------------------------------------------------------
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


# --- filters ----------------------------------------------------------------------------------
@lru_cache(maxsize=64)
def _kernels(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Sampled Gaussian and Gaussian-derivative kernels of std ``t`` (px), unit gain."""
    if t <= 0:
        return np.array([0.0, 1.0, 0.0], np.float32), np.array([0.5, 0.0, -0.5], np.float32)
    rad = max(1, int(math.ceil(4.0 * t)))
    x = np.arange(-rad, rad + 1, dtype=np.float64)
    g = np.exp(-(x * x) / (2.0 * t * t))
    g /= g.sum()
    dg = -x * g / (t * t)
    dg /= -(x * dg).sum()  # a unit ramp has unit derivative
    # cv2 correlates: flip the odd kernel so the response is +d/dx
    return g.astype(np.float32), dg[::-1].copy().astype(np.float32)


def _gradient(lum: np.ndarray, t: float):
    g, dg = _kernels(float(t))
    gx = cv2.sepFilter2D(lum, cv2.CV_32F, dg, g, borderType=cv2.BORDER_REFLECT)
    gy = cv2.sepFilter2D(lum, cv2.CV_32F, g, dg, borderType=cv2.BORDER_REFLECT)
    return gx, gy


def _gradient_noise_aniso(t: float) -> float:
    """Std of the across-edge derivative at scale t (ALONG_EDGE along) for unit noise."""
    g, dg = _kernels(float(t))
    ge, _ = _kernels(ALONG_EDGE)
    return float(np.sqrt((dg.astype(float) ** 2).sum() * (ge.astype(float) ** 2).sum()))


@lru_cache(maxsize=256)
def _diff_noise(ta: float, tb: float) -> float:
    """Variance of the difference of 1-D derivative filters at scales ta, tb (unit noise)."""
    ga, da = _kernels(float(ta))
    gb, db = _kernels(float(tb))
    n = max(ga.size, gb.size)

    def pad(k):
        k = k.astype(float)
        p = (n - k.size) // 2
        return np.pad(k, (p, p))

    da, db = pad(da), pad(db)
    return float((da - db) @ (da - db))


def _log3(mag: np.ndarray, ys, xs, horiz):
    """Log magnitudes at an edge pixel and its two neighbours along the dominant axis."""
    dy = np.where(horiz, 0, 1)
    dx = np.where(horiz, 1, 0)
    tiny = 1e-12  # float64 from here on: only edge pixels, and the ratio takes differences
    lm = np.log(np.maximum(np.abs(mag[ys - dy, xs - dx].astype(np.float64)), tiny))
    l0 = np.log(np.maximum(np.abs(mag[ys, xs].astype(np.float64)), tiny))
    lp = np.log(np.maximum(np.abs(mag[ys + dy, xs + dx].astype(np.float64)), tiny))
    return lm, l0, lp


def _edge_offset(mag: np.ndarray, ys, xs, horiz) -> np.ndarray:
    """Sub-pixel position of the derivative's peak along the axis (px, in [-0.5, 0.5])."""
    lm, l0, lp = _log3(mag, ys, xs, horiz)
    curv = lm - 2.0 * l0 + lp
    ok = curv < -1e-9
    d = np.where(ok, (lm - lp) / (2.0 * np.where(ok, curv, -1.0)), 0.0)
    return np.clip(d, -0.5, 0.5)


def _peak(mag: np.ndarray, ys, xs, horiz, delta) -> np.ndarray:
    """Gradient magnitude at sub-pixel offset ``delta`` across the edge.

    A log-quadratic interpolation through three samples: exact for a Gaussian profile, which
    is what the gradient of a Gaussian-blurred step is. The offset comes from the middle scale
    (:func:`_edge_offset`), where it is best determined, so noisy or flat profiles at other
    scales are interpolated, never extrapolated to a vertex of their own.
    """
    lm, l0, lp = _log3(mag, ys, xs, horiz)
    return np.exp(l0 + 0.5 * delta * (lp - lm) + 0.5 * delta * delta * (lp - 2.0 * l0 + lm))


# --- the estimator ----------------------------------------------------------------------------
def _check_block(block, shape):
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)):
        raise TypeError(f"block must be an integer number of pixels, got {block!r}")
    if block < 1 or block > min(shape):
        raise ValueError(
            f"block must be between 1 and the image's smaller side {min(shape)} px, got {block}"
        )


def _resolve_levels(sigma_a, sigma_b, presmooth):
    if sigma_a is None and sigma_b is None:
        pairs = DEFAULT_LEVELS
    elif sigma_a is None or sigma_b is None:
        raise ValueError(
            f"give both sigma_a and sigma_b, or neither for automatic scales; "
            f"got sigma_a={sigma_a!r}, sigma_b={sigma_b!r}"
        )
    else:
        for name, v in (("sigma_a", sigma_a), ("sigma_b", sigma_b)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a number (px), got {v!r}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number of pixels, got {v!r}")
        if not sigma_b > sigma_a:
            raise ValueError(
                f"sigma_b must be larger than sigma_a, got sigma_a={sigma_a!r}, sigma_b={sigma_b!r}"
            )
        pairs = ((float(sigma_a), float(sigma_b)),)
    if presmooth is not None:
        if isinstance(presmooth, bool) or not isinstance(presmooth, (int, float, np.integer, np.floating)):
            raise TypeError(f"presmooth must be a number (px) or None, got {presmooth!r}")
        if not (math.isfinite(presmooth) and 0 <= presmooth < min(a for a, _ in pairs)):
            raise ValueError(
                f"presmooth must be >= 0 and below sigma_a, got presmooth={presmooth!r}"
            )
    scales = []
    for a, b in pairs:
        t0 = a / 2.0 if presmooth is None else float(presmooth)
        scales.append((t0, a, b))
    return pairs, scales


# --- pyramid planes and the per-plane measurement ----------------------------------------------
#: Variance (px^2, of the plane it is applied to) of OpenCV's pyrDown 5-tap binomial filter.
PYRDOWN_VAR = 1.0
#: A level runs on the pyramid plane where its sigma_a is at least this (plane px).
PYRAMID_MIN_SIGMA_A = 2.0


def _pyramid_depth(scales) -> int:
    """Pyramid plane for a level: halve while sigma_a stays >= PYRAMID_MIN_SIGMA_A."""
    a = scales[1]
    d = 0
    while a / 2.0 ** (d + 1) >= PYRAMID_MIN_SIGMA_A - 1e-9:
        d += 1
    return d


class _Plane:
    """One pyramid plane: the image at 1/2^d resolution and what the measurement needs."""

    def __init__(self, lum, depth, prefilter_var, sat, noise):
        self.lum = lum
        self.depth = depth
        self.prefilter_var = prefilter_var  # blur the pyramid added, in full-resolution px^2
        self.sat = sat
        self.noise = noise
        self._gxi, self._gyi = _gradient(lum, ALONG_EDGE)
        self.horiz = np.abs(self._gxi) >= np.abs(self._gyi)
        self.ge_norm2 = float((_kernels(ALONG_EDGE)[0].astype(float) ** 2).sum())
        self._abs: dict = {}
        # the isotropic gradient at ALONG_EDGE is also the across-edge derivative at that scale
        self._signed: dict = {float(ALONG_EDGE): (self._gxi, self._gyi)}

    def cos2(self, ys, xs) -> np.ndarray:
        """cos^2 of the edge normal's angle to the x axis at the given pixels."""
        gx, gy = self._gxi[ys, xs].astype(float), self._gyi[ys, xs].astype(float)
        return gx * gx / np.maximum(gx * gx + gy * gy, 1e-30)

    def signed(self, t):
        """d/dx and d/dy at scale t (plane px) across, ALONG_EDGE along the axis."""
        t = float(t)
        if t not in self._signed:
            g, dg = _kernels(t)
            ge, _ = _kernels(ALONG_EDGE)
            gx = cv2.sepFilter2D(self.lum, cv2.CV_32F, dg, ge, borderType=cv2.BORDER_REFLECT)
            gy = cv2.sepFilter2D(self.lum, cv2.CV_32F, ge, dg, borderType=cv2.BORDER_REFLECT)
            self._signed[t] = (gx, gy)
        return self._signed[t]

    def grad(self, t):
        """|d/dx| and |d/dy| (whole arrays: only the middle scale needs them, for NMS)."""
        t = float(t)
        if t not in self._abs:
            gx, gy = self.signed(t)
            self._abs[t] = (np.abs(gx), np.abs(gy))
        return self._abs[t]


class _Pyramid:
    """Planes made on demand: plane d+1 is cv2.pyrDown of plane d."""

    def __init__(self, lum, sat, noise0):
        self._planes = {0: _Plane(lum, 0, 0.0, sat, noise0)}
        self._noise0 = noise0

    def get(self, d: int) -> _Plane:
        if d not in self._planes:
            prev = self.get(d - 1)
            lum = cv2.pyrDown(prev.lum, borderType=cv2.BORDER_REFLECT)
            sat = None
            if prev.sat is not None:
                sat = cv2.dilate(prev.sat, np.ones((3, 3), np.uint8))[::2, ::2]
                sat = np.ascontiguousarray(sat[: lum.shape[0], : lum.shape[1]])
            # the binomial filter's variance is 1 px^2 of the finer plane = 4^(d-1) full px^2
            var = prev.prefilter_var + PYRDOWN_VAR * 4.0 ** (d - 1)
            # The plane's noise is the full-resolution noise, low-passed and decimated: no
            # longer white, so a Laplacian estimate on the plane would under-read it (~3x at
            # d = 2). For the smooth derivative filters used on it, it acts like white noise
            # of std noise0 / 2^d (a derivative at plane scale t is one at full scale 2^d t,
            # per plane px): the precision prediction uses that.
            noise = self._noise0 / 2.0**d
            self._planes[d] = _Plane(lum, d, var, sat, noise)
        return self._planes[d]


def _blend(w, est):
    """Weighted geometric mean over levels (axis 0); NaN where all weights are zero."""
    wsum = w.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        logest = np.where(w > 0, np.log(np.where(w > 0, est, 1.0)), 0.0)
        out = np.exp((w * logest).sum(axis=0) / np.where(wsum > 0, wsum, 1.0))
    return np.where(wsum > 0, out, np.nan)


def _reblur_filters(image, levels=DEFAULT_LEVELS, pyramid: bool = True) -> None:
    """Only the filtering :func:`blur_map` does (luminance, pyramid, derivative filters).

    For benchmarks: the floor under the estimator's cost. Returns nothing.
    """
    lum, _ = as_luminance(image)
    planes = _Pyramid(lum, None, 0.0)
    for a, b in levels:
        sc = (a / 2.0, a, b)
        d = _pyramid_depth(sc) if pyramid else 0
        pl = planes.get(d)
        for t in sc:
            pl.signed(t / 2.0**d)


def _measure_plane(pl: _Plane, scl, d, block, nby, nbx, snr, contrast) -> dict:
    """Edge pixels of one level on one plane and their per-block sums."""
    nblocks = nby * nbx
    f = 2**d
    t0, t1, t2 = scl
    H, W = pl.lum.shape
    ax1, ay1 = pl.grad(t1)
    horiz = pl.horiz
    thr = max(snr * pl.noise * _gradient_noise_aniso(t1), 1e-4 * contrast / max(t1 * f, 1.0))
    cx, cy = ax1[1:-1, 1:-1], ay1[1:-1, 1:-1]
    hz = horiz[1:-1, 1:-1]
    max_x = (cx >= ax1[1:-1, :-2]) & (cx > ax1[1:-1, 2:]) & (cx > thr)
    max_y = (cy >= ay1[:-2, 1:-1]) & (cy > ay1[2:, 1:-1]) & (cy > thr)
    edge = np.zeros((H, W), bool)
    edge[1:-1, 1:-1] = np.where(hz, max_x, max_y)
    margin = int(math.ceil(2.0 * t2)) + 1  # mirrored borders distort the coarse scale
    edge[:margin] = False
    edge[-margin:] = False
    edge[:, :margin] = False
    edge[:, -margin:] = False
    ys, xs = np.nonzero(edge)
    fy, fx = ys * f, xs * f  # full-resolution position of the plane pixel
    inside = (fy < nby * block) & (fx < nbx * block)
    ys, xs = ys[inside], xs[inside]
    bid_all = (fy[inside] // block) * nbx + (fx[inside] // block)
    had_sat = np.zeros(nblocks, bool)
    if pl.sat is not None:
        rad = int(math.ceil(2.0 * t2))
        near = cv2.dilate(pl.sat, cv2.getStructuringElement(cv2.MORPH_RECT, (2 * rad + 1, 2 * rad + 1)))
        bad = near[ys, xs].astype(bool)
        had_sat = np.bincount(bid_all[bad], minlength=nblocks) > 0
        ys, xs, bid_all = ys[~bad], xs[~bad], bid_all[~bad]
    h = horiz[ys, xs]
    # The step-edge model needs the edge alone within reach of the coarsest scale: an
    # opposite-signed edge (the other side of a thin line, fine texture) nearer than
    # LINE_REACH * t2 along the profile lowers the coarse gradient more than the fine
    # one and reads as a large blur. Such pixels are not used at this level.
    sx1, sy1 = pl.signed(t1)
    reach = int(math.ceil(LINE_REACH * t2))
    v0 = np.where(h, sx1[ys, xs], sy1[ys, xs])
    # the most opposite derivative within +-reach along each axis: a running maximum (grey
    # dilation) for negative edges, a running minimum (erosion) for positive ones
    opp = np.zeros(ys.size, np.float32)
    for axis_is_x, g in ((True, sx1), (False, sy1)):
        sel = h if axis_is_x else ~h
        if not sel.any():
            continue
        kern = np.ones((1, 2 * reach + 1) if axis_is_x else (2 * reach + 1, 1), np.uint8)
        yy, xx = ys[sel], xs[sel]
        pos = v0[sel] > 0
        vals = np.empty(yy.size, np.float32)
        if pos.any():
            run_min = cv2.erode(g, kern, borderType=cv2.BORDER_REPLICATE)
            vals[pos] = -run_min[yy[pos], xx[pos]]
        if (~pos).any():
            run_max = cv2.dilate(g, kern, borderType=cv2.BORDER_REPLICATE)
            vals[~pos] = run_max[yy[~pos], xx[~pos]]
        opp[sel] = vals
    lonely = opp < LINE_RATIO * np.abs(v0)
    had_ambiguous = np.bincount(bid_all[~lonely], minlength=nblocks) > 0
    nl = ~lonely
    lines = _lines.measure_plane_lines(pl, scl, edge, ys[nl], xs[nl], h[nl], v0[nl], bid_all[nl],
                                       nblocks, reach, sx1, sy1, ax1, ay1)
    ys, xs, bid_all, h = ys[lonely], xs[lonely], bid_all[lonely], h[lonely]
    ones, zeros = np.ones_like(h), np.zeros_like(h)
    delta = np.where(h, _edge_offset(ax1, ys, xs, ones), _edge_offset(ay1, ys, xs, zeros))
    p = []
    for t in (t0, t1, t2):
        gx, gy = pl.signed(t)
        p.append(np.where(h, _peak(gx, ys, xs, ones, delta), _peak(gy, ys, xs, zeros, delta)))
    num = p[0] - p[1]
    den = p[1] - p[2]
    mono = (num > 0) & (den > 0)
    had_unstable = np.bincount(bid_all[~mono], minlength=nblocks) > 0
    b = bid_all[mono]
    c2 = pl.cos2(ys[mono], xs[mono])
    c2 = np.where(h[mono], c2, 1.0 - c2)  # cos^2 of the angle to the profile's axis
    snum = np.bincount(b, weights=num[mono], minlength=nblocks)
    sden = np.bincount(b, weights=den[mono], minlength=nblocks)
    sw = np.bincount(b, weights=den[mono] * c2, minlength=nblocks)
    with np.errstate(invalid="ignore", divide="ignore"):
        mc2 = np.where(sden > 0, sw / sden, 1.0)
    return {"snum": snum, "sden": sden, "cnt": np.bincount(b, minlength=nblocks), "mc2": mc2,
            "had_sat": had_sat, "had_unstable": had_unstable, "had_ambiguous": had_ambiguous,
            "lines": lines}


def blur_map(
    image,
    sigma_a: float | None = None,
    sigma_b: float | None = None,
    block: int = 16,
    inversion: str = "exact",
    *,
    presmooth: float | None = None,
    snr: float = 8.0,
    min_edge_pixels: int = 4,
    precision: float = 0.05,
    pyramid: bool = True,
) -> BlurMap:
    """Per-block Gaussian blur (px) of an image by the re-blur method of Hu & de Haan.

    Parameters
    ----------
    image : numpy.ndarray
        Grey ``(H, W)``, RGB ``(H, W, 3)`` or RGBA ``(H, W, 4)`` (alpha ignored); uint8,
        uint16 or float. RGB is converted to luminance (Rec. 601 weights).
    sigma_a, sigma_b : float, optional
        Re-blur scales (px), ``0 < sigma_a < sigma_b``. ``None`` (default) selects a scale
        per block from :data:`DEFAULT_LEVELS`, measuring blur from below 0.5 px to 12 px.
    block : int
        Block size (px) of the output grid. Default 16.
    inversion : {"exact", "approx"}
        Exact inversion of the edge model (default) or Hu & de Haan's closed form.
    presmooth : float, optional
        Gaussian pre-smoothing (px) of the image before the ratio; default ``sigma_a / 2``
        per level with the exact inversion, 0 (the original image, differentiated by
        central differences, as published) with the approximate one.
    snr : float
        Edge pixels need a gradient (at ``sigma_a``) of at least ``snr`` times the noise std
        of that gradient; the noise is estimated from the image. Default 8.
    min_edge_pixels : int
        Edge pixels a block needs to be measured. Default 4.
    precision : float
        Scale selection: each block takes the finest level whose predicted relative std
        (from the image's noise and the block's edge strength) is at most ``precision``,
        else the most precise level if within four times that. Default 0.05.

    pyramid : bool
        Run each level whose sigma_a is 4 px or more on a Gaussian pyramid plane (halved
        until sigma_a is 2 plane px), where the same small kernels serve: the estimator is
        scale invariant and the pyramid's own blur is removed in the inversion. Default
        True; False filters the full image at every scale (slower; the same model).

    Returns
    -------
    BlurMap
        ``sigma`` per block (px), NaN where ``status`` says why.

    Notes
    -----
    See the module docstring for the method; the estimate is valid at edges only, so blocks
    without an edge pixel are NaN with status ``NO_EDGE``.

    References
    ----------
    .. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", ICIP 2006,
           doi:10.1109/ICIP.2006.312411.

    Examples
    --------
    A step edge blurred by a Gaussian of 3 px (8-bit, noise std 1 grey level):

    >>> import numpy as np
    >>> from blurlib.patterns import step_edge
    >>> img = step_edge(3.0, (128, 128), theta=0.3, seed=0)
    >>> round(float(np.nanmedian(blur_map(img).sigma)), 1)
    3.0
    """
    return _blur_map_impl(image, sigma_a, sigma_b, block, inversion, presmooth=presmooth, snr=snr,
                          min_edge_pixels=min_edge_pixels, precision=precision, pyramid=pyramid,
                          measure=_measure_plane)


def _blur_map_impl(image, sigma_a, sigma_b, block, inversion, *, presmooth, snr, min_edge_pixels,
                   precision, pyramid, measure) -> BlurMap:
    """The body of :func:`blur_map`; ``measure`` is the per-plane edge measurement (the fast
    :func:`_measure_plane`, or the loop-by-loop reference in :mod:`blurlib._reference`)."""
    lum, clipped = as_luminance(image)
    if inversion not in ("exact", "approx"):
        raise ValueError(f"inversion must be 'exact' or 'approx', got {inversion!r}")
    if presmooth is None and inversion == "approx":
        presmooth = 0.0  # the published method works on the original image
    pairs, scales = _resolve_levels(sigma_a, sigma_b, presmooth)
    H, W = lum.shape
    if min(H, W) < 8:
        raise ValueError(
            f"image must be at least 8 x 8 px to hold an edge and its re-blur kernels, got {H} x {W}"
        )
    _check_block(block, (H, W))
    if isinstance(min_edge_pixels, bool) or not isinstance(min_edge_pixels, (int, np.integer)) or min_edge_pixels < 1:
        raise ValueError(f"min_edge_pixels must be a positive integer, got {min_edge_pixels!r}")
    if not (isinstance(snr, (int, float, np.integer, np.floating)) and math.isfinite(snr) and snr >= 0):
        raise ValueError(f"snr must be a non-negative number, got {snr!r}")

    nby, nbx = H // block, W // block
    if nby == 0 or nbx == 0:
        raise ValueError(f"block {block} px is larger than the image {H} x {W}")
    nblocks = nby * nbx
    levels_q = (np.iinfo(image.dtype).max + 1) if image.dtype.kind in "ui" else None
    sig_n = noise_sigma(lum, clipped, levels_q)
    # the grey-level span, only for a tiny threshold floor on noise-free images
    sub = lum[::4, ::4]
    contrast = float(sub.max() - sub.min())
    sat = None
    if clipped is not None and clipped.any():
        sat = clipped.astype(np.uint8)

    nlev = len(scales)
    est = np.full((nlev, nblocks), np.nan)
    cnt = np.zeros((nlev, nblocks), np.int64)
    had_sat = np.zeros(nblocks, bool)
    had_unstable = np.zeros(nblocks, bool)
    had_ambiguous = np.zeros(nblocks, bool)
    below = np.zeros((nlev, nblocks), bool)
    over = np.zeros((nlev, nblocks), bool)
    eps = np.full((nlev, nblocks), np.inf)
    model = np.zeros((nlev, nblocks), np.int8)
    too_fine = np.zeros(nblocks, bool)
    had_nofit = np.zeros(nblocks, bool)
    planes = _Pyramid(lum, sat, sig_n)
    for j, sc in enumerate(scales):
        # a level whose scales are 2^d times the base pair runs on pyramid plane d, with
        # scales divided by 2^d (the estimator is scale invariant); the plane's own blur
        # (the pyramid's anti-alias filter) is removed in the inversion
        d = _pyramid_depth(sc) if pyramid else 0
        pl = planes.get(d)
        f = 2.0**d
        scl = tuple(t / f for t in sc)
        m = measure(pl, scl, d, block, nby, nbx, snr, contrast)
        had_sat |= m["had_sat"]
        had_unstable |= m["had_unstable"]
        had_ambiguous |= m["had_ambiguous"]
        snum, sden, cnt[j], mc2 = m["snum"], m["sden"], m["cnt"], m["mc2"]
        ok = (cnt[j] >= min_edge_pixels) & (sden > 0)
        r = np.full(nblocks, np.nan)
        r[ok] = snum[ok] / sden[ok]
        rr, _ = _lut(tuple(float(t) for t in scl))
        below[j] = ok & (r > rr[-1])
        sx = invert_ratio(r, scl, inversion)  # blur of the profile along the plane's axis
        with np.errstate(invalid="ignore"):
            s_plane2 = np.maximum(sx * sx * mc2 - ALONG_EDGE**2 * (1.0 - mc2), 0.0)
            s_full2 = f * f * s_plane2 - pl.prefilter_var
            est[j] = np.sqrt(np.maximum(s_full2, 0.0))
        est[j][~np.isfinite(sx)] = np.nan
        tiny = np.isfinite(est[j]) & ((est[j] < SIGMA_MIN) | (s_full2 <= 0))
        below[j] |= tiny
        est[j][tiny] = np.nan
        over[j] = ok & ((r <= rr[0]) | (est[j] > LEVEL_UPPER * pairs[j][0]))
        model[j] = np.where(ok & np.isfinite(est[j]), BlockModel.STEP, BlockModel.NONE)
        # predicted relative std of the estimate from the image noise: the ratio's noise
        # (neighbouring edge pixels share noise over about 2 sqrt(pi) t1 pixels) through
        # the slope of the model, then through the removal of the pyramid's blur
        t0, t1, t2 = scl
        v_num, v_den = _diff_noise(t0, t1) * pl.ge_norm2, _diff_noise(t1, t2) * pl.ge_norm2
        n_eff = np.maximum(cnt[j] / max(1.0, 2.0 * math.sqrt(math.pi) * t1), 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean_den = sden / np.maximum(cnt[j], 1)
            dr = pl.noise * np.sqrt(v_num + r * r * v_den) / (np.sqrt(n_eff) * mean_den)
            s_hi = invert_ratio(r - dr, scl, "exact")
            s_lo = invert_ratio(r + dr, scl, "exact")
            eps[j] = 0.5 * (s_hi - s_lo) / sx * (f * f * s_plane2 / np.maximum(s_full2, 1e-12))
        eps[j][~np.isfinite(eps[j])] = np.inf
        # 'blur below range' only where the edge stands well out of the noise
        strong = mean_den * np.sqrt(n_eff) >= 10.0 * pl.noise * math.sqrt(v_den)
        below[j] &= strong
        if "lines" in m:
            # the line model (blurlib._lines) where it has more edge pixels than the step model
            ln = _lines.invert_level(m["lines"], scl, f, pl, min_edge_pixels)
            use = np.isfinite(ln["est"]) & ((ln["cnt"] > cnt[j]) | ~np.isfinite(est[j]))
            est[j][use], eps[j][use], cnt[j][use] = ln["est"][use], ln["eps"][use], ln["cnt"][use]
            model[j][use] = np.where(ln["kind"][use] == _lines.BAR, BlockModel.LINE, BlockModel.GRATING)
            below[j][use] = False
            over[j][use] = ln["est"][use] > LEVEL_UPPER * pairs[j][0]
            too_fine |= ln["too_fine"]
            had_nofit |= m["lines"]["nofit"] > 0

    sigma = np.full(nblocks, np.nan)
    status = np.full(nblocks, BlockStatus.NO_EDGE, np.int8)
    level = np.full(nblocks, -1, np.int8)
    n_edge = np.zeros(nblocks, np.int64)
    has = cnt >= min_edge_pixels
    in_band = has & np.isfinite(est) & ~over
    if nlev == 1:
        in_band = has & np.isfinite(est)
    undecided = np.ones(nblocks, bool)

    # Scale blending (module docstring): a reference blur from the finest level that fits,
    # triangular weights in log-blur around LEVEL_CENTRE * sigma_a, BLEND_OCTAVES wide, times
    # the level's own-estimate weight and its precision quality, iterated to a fixed point.
    usable = in_band & (eps <= 4.0 * precision)
    # a level's weight fades from 1 (predicted precision <= precision) to 0 (>= 4 x): a level
    # that becomes precise enough joins the blend gradually, not with a step
    quality = np.clip((4.0 * precision - eps) / (3.0 * precision), 0.0, 1.0)
    if nlev > 1:
        a_arr = np.array([pa for pa, _ in pairs])[:, None]
        fits = usable & ((est <= 2.0**BLEND_OCTAVES * LEVEL_CENTRE * a_arr) | (np.arange(nlev)[:, None] == nlev - 1))
        jref = np.argmax(fits, axis=0)
        ref = np.where(fits.any(axis=0), est[jref, np.arange(nblocks)], np.nan)
        # a level also needs its *own* estimate inside its band (the same triangle): where
        # the levels disagree (a PSF far from Gaussian, read differently at each scale) the
        # one that reads its blur far outside its band fades out continuously
        with np.errstate(invalid="ignore", divide="ignore"):
            own_pos = np.log2(est / (LEVEL_CENTRE * a_arr))
        own_pos[0] = np.maximum(own_pos[0], 0.0)
        own_pos[-1] = np.minimum(own_pos[-1], 0.0)
        own = np.where(np.isfinite(own_pos), np.clip(1.0 - np.abs(own_pos) / BLEND_OCTAVES, 0.0, 1.0), 0.0)

        def weights(ref):
            with np.errstate(invalid="ignore", divide="ignore"):
                pos = np.log2(ref[None, :] / (LEVEL_CENTRE * a_arr))
            pos[0] = np.maximum(pos[0], 0.0)
            pos[-1] = np.minimum(pos[-1], 0.0)
            tri = np.clip(1.0 - np.abs(pos) / BLEND_OCTAVES, 0.0, 1.0)
            return np.where(usable & np.isfinite(pos), tri * own * quality, 0.0)

        # The weights are taken at the blend itself (a fixed point, reached by a few steps
        # from the reference): a reference read from one level or its neighbour on either
        # side of a change of level then leads to the same blend, so a PSF that reads a
        # little differently at each scale makes no step in the blur curve.
        w = weights(ref)
        for _ in range(BLEND_STEPS):
            b = _blend(w, est)
            w_new = weights(b)
            w = np.where((w_new.sum(axis=0) > 0)[None, :], w_new, w)
    else:
        w = usable.astype(float)
    wsum = w.sum(axis=0)
    ok = undecided & (wsum > 0)
    blended = _blend(w, est)
    jbest = np.argmax(w, axis=0)
    sigma[ok] = blended[ok]
    status[ok] = BlockStatus.VALID
    level[ok] = jbest[ok]
    n_edge[ok] = cnt[jbest, np.arange(nblocks)][ok]
    undecided &= ~ok
    any_edges = has.any(axis=0)
    bel = undecided & below[0]
    status[bel] = BlockStatus.BELOW_RANGE
    undecided &= ~bel
    rest = undecided & any_edges
    status[rest & over.any(axis=0)] = BlockStatus.BEYOND_RANGE
    status[rest & ~over.any(axis=0)] = BlockStatus.UNSTABLE
    n_edge[undecided] = cnt.max(axis=0)[undecided]
    status[undecided & ~any_edges & had_sat] = BlockStatus.SATURATED
    status[undecided & ~any_edges & ~had_sat & had_unstable] = BlockStatus.UNSTABLE
    amb = undecided & ~any_edges & ~had_sat & ~had_unstable & had_ambiguous
    status[amb] = BlockStatus.AMBIGUOUS
    status[amb & too_fine & ~had_nofit] = BlockStatus.TOO_FINE
    model_out = np.zeros(nblocks, np.int8)
    model_out[ok] = model[jbest, np.arange(nblocks)][ok]

    shape = (nby, nbx)
    return BlurMap(
        sigma=sigma.reshape(shape),
        status=status.reshape(shape),
        level=level.reshape(shape),
        n_edge=n_edge.reshape(shape),
        block=int(block),
        image_shape=(H, W),
        levels=tuple(pairs),
        inversion=inversion,
        noise_sigma=sig_n,
        model=model_out.reshape(shape),
    )


# --- windows ----------------------------------------------------------------------------------
def central_window(image_shape, fraction: float = 0.5) -> tuple[int, int, int, int]:
    """The central rectangle ``(x0, y0, x1, y1)`` (px) covering ``fraction`` of each side.

    The paper averages blur "in a rectangle in the centre"; blurlib's default is the middle
    half of the width and of the height (a quarter of the frame).
    """
    if not (isinstance(fraction, (int, float, np.integer, np.floating)) and 0 < fraction <= 1):
        raise ValueError(f"window fraction must be in (0, 1], got {fraction!r}")
    h, w = image_shape[:2]
    ww, hh = w * fraction, h * fraction
    x0, y0 = int(round((w - ww) / 2)), int(round((h - hh) / 2))
    return x0, y0, int(round(x0 + ww)), int(round(y0 + hh))


def _resolve_window(window, image_shape) -> tuple[int, int, int, int]:
    h, w = image_shape[:2]
    if window is None:
        return central_window((h, w))
    if isinstance(window, (float, np.floating)) and not isinstance(window, bool):
        return central_window((h, w), float(window))
    try:
        x0, y0, x1, y1 = (int(v) for v in window)
    except (TypeError, ValueError):
        raise TypeError(
            f"window must be None, a fraction in (0, 1] or (x0, y0, x1, y1) in px, got {window!r}"
        ) from None
    if not (0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h):
        raise ValueError(
            f"window must be a non-empty rectangle inside the {w} x {h} image "
            f"(0 <= x0 < x1 <= {w}, 0 <= y0 < y1 <= {h}), got {tuple(window)!r}"
        )
    return x0, y0, x1, y1


def mean_blur(image, window=None, **kwargs) -> float:
    """Average blur sigma (px) over the valid blocks in a window: the paper's blur measure.

    Parameters
    ----------
    image : numpy.ndarray or BlurMap
        An image (see :func:`blur_map`) or a map already computed.
    window : None, float or (x0, y0, x1, y1)
        ``None``: the central half of the width and height (:func:`central_window`); a float:
        that fraction of each side, centred; a tuple: a rectangle in pixels. Blocks whose
        centre lies inside count.
    **kwargs
        Passed to :func:`blur_map`.

    Returns
    -------
    float
        The mean over valid blocks (px); NaN, with a ``RuntimeWarning`` naming the blocks'
        reasons, when the window has no valid block.
    """
    bm = image if isinstance(image, BlurMap) else blur_map(image, **kwargs)
    st = bm.stats(window)
    if st.n_valid == 0:
        m = bm.block_mask(window)
        codes, counts = np.unique(bm.status[m], return_counts=True)
        why = ", ".join(f"{BlockStatus(int(c)).name}: {int(n)}" for c, n in zip(codes, counts))
        warnings.warn(
            f"mean_blur: no valid block in the window ({st.n_blocks} blocks; {why}); returning NaN",
            RuntimeWarning,
            stacklevel=2,
        )
    return st.mean
