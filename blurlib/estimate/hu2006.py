"""The paper's estimator, as Hu & de Haan published it: one re-blur pair, the closed form.

The reproduction's figures use blurlib's exact multi-scale estimator
(:func:`blurlib.blur_map`). The paper used Hu & de Haan's method [1]_ as published, and
what it saw of it (the blur "too large to compute" at close range, the spread largest where
the image is sharpest, the "penumbra" of less accurate blur around each edge) can only show
with that method. This module is that method, beside ours:

1. The image ``I`` (grey levels, the 8-bit scale) is re-blurred twice with Gaussians,
   ``I_a = I * G(sigma_a)`` and ``I_b = I * G(sigma_b)``, ``sigma_a < sigma_b``.
2. At every pixel the ratio of differences ``r = (I - I_a) / (I_a - I_b)``; a pixel whose
   two differences are not both at least ``min_difference`` grey levels has none.
3. The blur of a pixel is the published closed form
   ``sigma = sigma_a sigma_b / ((sigma_b - sigma_a) r + sigma_b)``, which assumes
   ``sigma << sigma_a``: it reads low for blur near ``sigma_a`` and saturates at
   ``sigma_a sigma_b (sigma_a + sigma_b) / (sigma_a^2 + sigma_a sigma_b + sigma_b^2)``
   (:func:`hu2006_ceiling`), the reading of any blur much larger than ``sigma_b``.
   :func:`hu2006_pixel_map` gives this per pixel: it is accurate on an edge, where ``r``
   peaks, and reads larger blur the farther a pixel is from it (the paper's penumbra).
4. The image is divided into blocks of ``block`` px; each block takes the largest ratio of
   its pixels (the pixel nearest an edge, "the largest difference for that area") and its
   closed-form blur (:func:`hu2006_map`). The paper then averaged the blocks of a central
   window (``BlurMap.stats``).

Our choices where the papers are silent (the paper gives no scales, block size or
threshold; Hu & de Haan's description fixes the ratio, the block maximum and the closed
form): ``sigma_a, sigma_b = 4, 8`` px (the re-blur "much larger" than the blur near focus,
as the paper requires, within kernels of 65 px; its reading saturates at 3.43 px, which the
paper's "blur too large to compute" describes); 8 px blocks and a 1-grey-level threshold
(those of the public implementation in STIRA, F. Rooms); Gaussian kernels of OpenCV's size
for the float image (8 sigma + 1 px) with mirrored borders; a block with no pixel above the
threshold is ``NO_EDGE`` and one whose largest ratio is not positive (no edge-like response:
a flat or noisy block) is ``UNSTABLE``, NaN both, so that the window mean is over blocks with
a reading. Colour is turned to luminance as for :func:`blurlib.blur_map`.

Where it fails, by construction: blur above about ``sigma_a`` reads low and past ``sigma_b``
reads the ceiling (looming from it falls towards zero); noise at a sharp, flat patch gives
large ratios, read as very small blur; blocks beside an edge read the edge's tail. These are
the behaviours the paper reports; blurlib's estimator (docs/theory.md) removes them.

References
----------
.. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", Proc. IEEE International
       Conference on Image Processing (ICIP), 2006, pp. 617-620, doi:10.1109/ICIP.2006.312411.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .blurmap import BlockStatus, BlurMap
from .luminance import as_luminance

__all__ = ["HU2006_SIGMAS", "HU2006_BLOCK", "hu2006_map", "hu2006_pixel_map", "hu2006_ceiling"]

#: The re-blur pair (sigma_a, sigma_b) in px (see the module docstring for why).
HU2006_SIGMAS = (4.0, 8.0)
#: Block size (px) of the block maximum.
HU2006_BLOCK = 8
#: The smallest difference (grey levels, 8-bit scale) a pixel's ratio is formed from.
MIN_DIFFERENCE = 1.0


def _check(sigma_a, sigma_b, block, min_difference):
    for name, v in (("sigma_a", sigma_a), ("sigma_b", sigma_b), ("min_difference", min_difference)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
            raise TypeError(f"{name} must be a finite number, got {v!r}")
    if not 0 < sigma_a < sigma_b:
        raise ValueError(f"need 0 < sigma_a < sigma_b (px), got sigma_a={sigma_a!r}, sigma_b={sigma_b!r}")
    if min_difference <= 0:
        raise ValueError(f"min_difference must be > 0 grey levels, got {min_difference!r}")
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)) or block < 1:
        raise ValueError(f"block must be a positive integer number of pixels, got {block!r}")


def hu2006_ceiling(sigma_a: float = HU2006_SIGMAS[0], sigma_b: float = HU2006_SIGMAS[1]) -> float:
    """The blur (px) the closed form reads at an edge blurred far more than ``sigma_b``.

    As the true blur grows the edge ratio falls to ``sigma_a^2 / (sigma_b^2 - sigma_a^2)``,
    where the closed form gives ``sigma_a sigma_b (sigma_a + sigma_b) / (sigma_a^2 +
    sigma_a sigma_b + sigma_b^2)``.

    >>> round(hu2006_ceiling(4.0, 8.0), 3)
    3.429
    """
    _check(sigma_a, sigma_b, 1, 1.0)
    a, b = float(sigma_a), float(sigma_b)
    return a * b * (a + b) / (a * a + a * b + b * b)


def _ratio(image, sigma_a, sigma_b, min_difference):
    """Per pixel: the ratio of differences (NaN where a difference is below the threshold)."""
    lum, _ = as_luminance(image)  # the estimator's door: dtype rule, colour, [0, 1]
    grey = lum.astype(np.float64) * 255.0  # the threshold is in 8-bit grey levels
    ia = cv2.GaussianBlur(grey, (0, 0), float(sigma_a), borderType=cv2.BORDER_REFLECT)
    ib = cv2.GaussianBlur(grey, (0, 0), float(sigma_b), borderType=cv2.BORDER_REFLECT)
    d1, d2 = grey - ia, ia - ib
    ok = (np.abs(d1) >= min_difference) & (np.abs(d2) >= min_difference)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, d1 / d2, np.nan)


def _closed_form(r, sigma_a, sigma_b):
    a, b = float(sigma_a), float(sigma_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 0, a * b / ((b - a) * r + b), np.nan)


def hu2006_pixel_map(image, *, sigma_a: float = HU2006_SIGMAS[0], sigma_b: float = HU2006_SIGMAS[1],
                     min_difference: float = MIN_DIFFERENCE) -> np.ndarray:
    """Blur (px) at every pixel by the published closed form, with its penumbra around edges.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey or ``(H, W, 3|4)`` colour, any dtype :func:`blurlib.blur_map` reads.
    sigma_a, sigma_b : float
        The re-blur pair (px), ``0 < sigma_a < sigma_b``.
    min_difference : float
        Grey levels (8-bit scale): a pixel whose two differences are not both this large has
        no reading.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float: blur (px), NaN where a pixel has no reading (flat, or a ratio that
        is not positive).

    Raises
    ------
    TypeError, ValueError
        A bad image (:func:`blurlib.io.images.estimator_input`) or parameter (named).
    """
    _check(sigma_a, sigma_b, 1, min_difference)
    return _closed_form(_ratio(image, sigma_a, sigma_b, min_difference), sigma_a, sigma_b)


def hu2006_map(image, *, sigma_a: float = HU2006_SIGMAS[0], sigma_b: float = HU2006_SIGMAS[1],
               block: int = HU2006_BLOCK, min_difference: float = MIN_DIFFERENCE) -> BlurMap:
    """Hu & de Haan's block map: each block's largest ratio, read by the closed form.

    Parameters
    ----------
    image, sigma_a, sigma_b, min_difference
        As :func:`hu2006_pixel_map`.
    block : int
        Block size (px); the image's last partial row and column of blocks are left out.

    Returns
    -------
    BlurMap
        ``sigma`` (px) per block, ``status`` VALID, NO_EDGE (no pixel above the threshold)
        or UNSTABLE (largest ratio not positive), ``n_edge`` the pixels with a ratio,
        ``levels`` the one pair, ``inversion="hu2006"``, ``psf="gaussian"``. Its
        ``stats(window)`` is the paper's window average. ``noise_sigma`` is NaN (the method
        has no noise model).

    Raises
    ------
    TypeError, ValueError
        A bad image or parameter (named); an image smaller than one block.

    Examples
    --------
    >>> from blurlib.simulate.patterns import step_edge
    >>> bm = hu2006_map(step_edge(1.0, shape=(64, 64), noise=0.0))   # a vertical edge at x = 32
    >>> bool(0.8 < float(np.nanmedian(bm.sigma[:, 3:5])) < 1.2)      # the blocks on the edge
    True
    >>> bool(np.nanmin(bm.sigma[:, [2, 5]]) > 2.5)                    # beside it: the penumbra
    True
    """
    _check(sigma_a, sigma_b, block, min_difference)
    r = _ratio(image, sigma_a, sigma_b, min_difference)
    h, w = r.shape
    ny, nx = h // block, w // block
    if ny == 0 or nx == 0:
        raise ValueError(f"image of {w} x {h} px is smaller than one block of {block} px")
    tiles = r[: ny * block, : nx * block].reshape(ny, block, nx, block).transpose(0, 2, 1, 3).reshape(ny, nx, -1)
    n = np.isfinite(tiles).sum(axis=2)
    with np.errstate(invalid="ignore"):
        r_max = np.where(n > 0, np.nanmax(np.where(np.isfinite(tiles), tiles, -np.inf), axis=2), np.nan)
    sigma = _closed_form(r_max, sigma_a, sigma_b)
    status = np.full((ny, nx), BlockStatus.VALID, np.int8)
    status[n == 0] = BlockStatus.NO_EDGE
    status[(n > 0) & ~np.isfinite(sigma)] = BlockStatus.UNSTABLE
    return BlurMap(sigma=np.where(status == BlockStatus.VALID, sigma, np.nan), status=status,
                   level=np.where(status == BlockStatus.VALID, 0, -1).astype(np.int8), n_edge=n.astype(np.int32),
                   block=int(block), image_shape=(h, w), levels=((float(sigma_a), float(sigma_b)),),
                   inversion="hu2006", noise_sigma=math.nan, psf="gaussian")
