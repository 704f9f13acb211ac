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

Layout
------
The subpackage's modules are the stages a frame goes through: :mod:`.luminance` (grey
levels in [0, 1], clipped pixels, noise), :mod:`.derivatives` (kernels, pyramid planes,
sub-pixel peak reading), :mod:`.edges` (edge pixels, the opposite-edge check, per-block
sums), :mod:`.models` (the edge model and its inversion), :mod:`.scales` (per-level
inversion, predicted precision, blending) and :mod:`.blurmap` (the result type and windows).
This module holds :func:`blur_map` and :func:`mean_blur`, which run them in that order.

References
----------
.. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", Proc. IEEE International
       Conference on Image Processing (ICIP), 2006, pp. 617-620,
       doi:10.1109/ICIP.2006.312411.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .blurmap import BlockStatus, BlurMap, WindowStats, _classify_blocks, _resolve_window, central_window
from .derivatives import ALONG_EDGE, PYRAMID_MIN_SIGMA_A, PYRDOWN_VAR, _Pyramid, _pyramid_depth
from .edges import LINE_RATIO, LINE_REACH, _measure_plane
from .luminance import _check_block, _prepare, as_luminance, noise_sigma
from .models import SIGMA_MIN, invert_ratio, reblur_ratio
from .scales import (
    BLEND_OCTAVES,
    BLEND_STEPS,
    DEFAULT_LEVELS,
    LEVEL_CENTRE,
    LEVEL_UPPER,
    _blend_levels,
    _invert_level,
    _measure_levels,
    _resolve_levels,
)

__all__ = [
    "BlockStatus",
    "BlurMap",
    "WindowStats",
    "blur_map",
    "mean_blur",
    "central_window",
    "reblur_ratio",
    "invert_ratio",
    "as_luminance",
    "noise_sigma",
    "DEFAULT_LEVELS",
    "EstimatorSettings",
    "PSF_NAMES",
]

#: PSF models :func:`blur_map` accepts by name.
PSF_NAMES = ("gaussian",)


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
    psf : str
        PSF model (see :func:`blur_map`).
    """

    levels: tuple = DEFAULT_LEVELS
    presmooth: float | None = None
    block: int = 16
    snr: float = 8.0
    min_edge_pixels: int = 4
    inversion: str = "exact"

    psf: str = "gaussian"


def _check_psf(psf):
    """The PSF model named by ``psf``; a clear error for anything else."""
    if not isinstance(psf, str):
        raise TypeError(f"psf must be one of {PSF_NAMES}, got {psf!r}")
    if psf not in PSF_NAMES:
        raise ValueError(f"psf must be one of {PSF_NAMES}, got {psf!r}")
    return psf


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
    psf: str = "gaussian",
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
    psf : str
        The point-spread function the edges are inverted for: ``"gaussian"`` (default, the
        model of Hu & de Haan).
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
                          measure=_measure_plane, psf=psf)


def _blur_map_impl(image, sigma_a, sigma_b, block, inversion, *, presmooth, snr, min_edge_pixels,
                   precision, pyramid, measure, psf="gaussian") -> BlurMap:
    """The body of :func:`blur_map`, stage by stage; ``measure`` is the per-plane edge
    measurement (the fast :func:`.edges._measure_plane`, or the loop-by-loop reference in
    :mod:`blurlib._reference`)."""
    _check_psf(psf)
    prep = _prepare(image, sigma_a, sigma_b, block, inversion, presmooth, snr, min_edge_pixels)
    readings, flags = _measure_levels(prep, block, snr, min_edge_pixels, pyramid, measure)
    w, blended = _blend_levels(readings, prep.pairs, min_edge_pixels, precision)
    cnt = np.stack([rd.cnt for rd in readings])
    below = np.stack([rd.below for rd in readings])
    over = np.stack([rd.over for rd in readings])
    sigma, status, level, n_edge = _classify_blocks(
        w, blended, cnt, below, over, flags["had_sat"], flags["had_unstable"], flags["had_ambiguous"],
        min_edge_pixels,
    )
    shape = (prep.nby, prep.nbx)
    return BlurMap(
        sigma=sigma.reshape(shape),
        status=status.reshape(shape),
        level=level.reshape(shape),
        n_edge=n_edge.reshape(shape),
        block=int(block),
        image_shape=prep.shape,
        levels=tuple(prep.pairs),
        inversion=inversion,
        noise_sigma=prep.noise,
    )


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
