"""Stage 0 of the estimator: an image as float luminance, its clipped pixels, its noise, checks.

Part of :mod:`blurlib.estimate` (see its docstring for the whole method and docs/theory.md,
"The re-blur estimator").
"""

from __future__ import annotations

import math


import cv2
import numpy as np

from ..io.images import estimator_input
from .jpeg import _warn_jpeg

__all__ = ["as_luminance", "noise_sigma"]


def as_luminance(image) -> tuple[np.ndarray, np.ndarray | None]:
    """Convert an image to float32 luminance in [0, 1] and a mask of clipped pixels.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA (alpha dropped); any
        integer or float dtype, read by the rule of :func:`blur_map` (uint8 and uint16 are
        scaled by their maximum, other integers read as the smallest of the two that holds
        their values, floats used as they are).

    Returns
    -------
    lum : numpy.ndarray
        float32 ``(H, W)``.
    clipped : numpy.ndarray or None
        Pixels at 0 or at the maximum of uint8/uint16 (the dtype an integer image is read
        as) in any colour channel; None for floats.
    """
    lum, clipped, _ = _luminance(estimator_input(image))  # the dtype rule (blurlib.io.images)
    return lum, clipped


def _luminance(image):
    """:func:`as_luminance` of an image already in :func:`blurlib.io.images.estimator_input`'s
    form, and whether any pixel is clipped."""
    if image.ndim == 2 and image.dtype in (np.uint8, np.uint16):
        # a grey integer frame (a camera's): both in one compiled pass, the same float32 values
        from . import _kernels

        hi = np.iinfo(image.dtype).max
        return _kernels.luminance_int(np.ascontiguousarray(image), np.float32(1.0 / hi),
                                      image.dtype.type(0), image.dtype.type(hi))
    rgb = image if image.ndim == 3 else None
    clipped = None
    if image.dtype.kind in "ui":
        info = np.iinfo(image.dtype)
        src = image
        hi = info.max
        if src.ndim == 3:  # any channel at 0 or at the top; three planes or'd (any(axis=2) is several x slower)
            c = [(src[..., i] == hi) | (src[..., i] == 0) for i in range(3)]
            clipped = c[0] | c[1] | c[2]
        else:
            clipped = (src == hi) | (src == 0)
        scale = 1.0 / hi
    else:
        scale = 1.0
    if rgb is None:
        lum = image.astype(np.float32) * np.float32(scale)
    else:
        w = np.array([0.299, 0.587, 0.114], np.float32) * np.float32(scale)
        lum = rgb.astype(np.float32) @ w
    return np.ascontiguousarray(lum, dtype=np.float32), clipped, clipped is not None and bool(clipped.any())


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
    from . import _kernels

    near = _kernels.NONE_U8
    if clipped is not None and clipped.any():
        near = cv2.dilate(clipped.astype(np.uint8), np.ones((3, 3), np.uint8))
    # |response| on every second row and column (a median of a quarter of the pixels is as
    # robust and 4x cheaper; the subsampling is fixed, so the result stays deterministic),
    # without the border rows and columns and the pixels next to clipped ones; the median is
    # numpy.median's, bit for bit, by an exact select (_kernels.noise_median)
    lum = np.asarray(lum)
    if lum.dtype == np.float32 and lum.ndim == 2:
        # the response only where the median reads it, bit for bit cv2.filter2D's there
        # (_kernels.laplace_noise_median): the estimator's path
        med, n = _kernels.laplace_noise_median(np.ascontiguousarray(lum), near, 2)
    else:
        k = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
        resp = cv2.filter2D(lum, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
        med, n = _kernels.noise_median(np.ascontiguousarray(resp), near, 2)
    est = float(1.4826 * np.float32(med) / 6.0) if n else 0.0
    if levels:
        est = max(est, 1.0 / (levels - 1) / math.sqrt(12.0))
    return est


# --- argument checks and the image's noise --------------------------------------------------------------------------
def _check_block(block, shape):
    if isinstance(block, bool) or not isinstance(block, (int, np.integer)):
        raise TypeError(f"block must be an integer number of pixels, got {block!r}")
    if block < 1 or block > min(shape):
        raise ValueError(
            f"block must be between 1 and the image's smaller side {min(shape)} px, got {block}"
        )


def _image_noise(image, lum, clipped, *, check_jpeg: bool = True) -> float:
    """:func:`noise_sigma` of an image, with the quantisation floor of its integer dtype.

    ``check_jpeg``: warn (:class:`blurlib.estimate.jpeg.JPEGWarning`) if the image is a
    decoded JPEG, whose noise this cannot read (docs/own-camera.md, "JPEG frames").
    """
    levels_q = (np.iinfo(image.dtype).max + 1) if image.dtype.kind in "ui" else None
    if check_jpeg:
        _warn_jpeg(image)
    return noise_sigma(lum, clipped, levels_q)


def _contrast(lum) -> float:
    """The grey-level span (from a subsample), only for a tiny threshold floor on noise-free
    images."""
    sub = lum[::4, ::4]
    return float(sub.max() - sub.min())
