"""Stage 0 of the estimator: telling a frame decoded from a JPEG.

Part of :mod:`blurlib.estimate` (:func:`jpeg_steps`, :class:`JPEGWarning`). A JPEG encoder
quantises each 8 x 8 block's cosine coefficients, so a decoded frame's coefficients fall on
the steps of the quantiser; :func:`jpeg_steps` finds those steps, and the estimator warns when
such a frame is measured with its own noise estimate, which the compression makes wrong
(:mod:`.sensor.noise` says why and measures the camera's noise instead; docs/own-camera.md, "JPEG
frames: give the camera's noise").
"""

from __future__ import annotations

import math
import os
import sys
import warnings

import numpy as np

from ..io.images import estimator_input

__all__ = ["JPEGWarning", "jpeg_steps", "JPEG_BLOCKS", "JPEG_FREQUENCIES", "JPEG_SCORE"]

#: At most this many 8 x 8 blocks (evenly spread) are read by :func:`jpeg_steps`.
JPEG_BLOCKS = 512
#: The DCT frequencies ``(u, v)`` (vertical, horizontal) :func:`jpeg_steps` reads: the lowest,
#: where a blurred frame still has coefficients away from 0, and two a little higher, where
#: quality 95 (steps of 1 at the lowest) has steps of 2.
JPEG_FREQUENCIES = ((0, 1), (1, 0), (0, 3), (2, 2))
#: Largest step looked for (quality 50 of the IJG tables has 11-12 at the lowest frequencies).
_JPEG_MAX_STEP = 24
#: A step is found where the mean of ``cos(2 pi d / step)`` over the blocks' coefficients ``d``
#: (those at least half a step from 0) is at least this: about 1 on a quantiser's lattice
#: (0.66 for step 2 after the decoder's rounding), 0 +- 1/sqrt(2 n) without one.
JPEG_SCORE = 0.5
#: Coefficients at least half a step from 0 a frequency needs for its step to be tested (the
#: score's std without a lattice is then at most 0.09: 0.5 is 5.7 of them).
_JPEG_MIN_COUNT = 64
#: The coefficients' RMS distance from the nearest multiple of a step must be at most this
#: (orthonormal DCT units): a decoder's rounding gives about 0.3 (a colour frame's luma,
#: recomputed from rounded RGB, 0.3-0.55), a camera's noise 1 or more, so a few tight
#: clusters of values of a noisy frame (a checkerboard's edge blocks) that happen to lie near
#: multiples of a large step are not taken for a quantiser.
_JPEG_MAX_RMS = 0.7
#: Distinct multiples of a step above 2 the coefficients must fall on (a quantiser fills many;
#: a noiseless pattern's few clusters may lie on one or two by chance).
_JPEG_MIN_MULTIPLES = 4
#: Distinct kinds of block (their tested coefficients, to half a unit) a frame needs for its
#: steps to be looked for: a JPEG of a scene has hundreds; a noiseless periodic pattern a few.
_JPEG_MIN_KINDS = 32
#: Frequency pairs a quantisation table steps alike (the IJG tables: 11 and 12, 16 and 16,
#: scaled by the quality and rounded: 3 and 4 at quality 85, 2 and 3 at 89): a frame is taken
#: for a JPEG only where both of a pair show a step, one step apart or within
#: :data:`_JPEG_PAIR_RATIO` of each other.
_JPEG_PAIRS = (((0, 1), (1, 0)), ((0, 3), (2, 2)))
_JPEG_PAIR_RATIO = 1.25
#: Rec. 601 luma weights (JPEG's Y), for colours in RGB order.
_LUMA = np.array([0.299, 0.587, 0.114])
#: The orthonormal 8-point DCT-II (rows: frequencies), JPEG's transform.
_DCT = np.sqrt(2.0 / 8.0) * np.cos(np.pi * (2 * np.arange(8)[None, :] + 1) * np.arange(8)[:, None] / 16.0)
_DCT[0] /= np.sqrt(2.0)
#: The rows and columns of :data:`JPEG_FREQUENCIES` in the coefficient blocks.
_U = [f[0] for f in JPEG_FREQUENCIES]
_V = [f[1] for f in JPEG_FREQUENCIES]
#: The steps looked for, 2 to :data:`_JPEG_MAX_STEP`.
_STEPS = np.arange(2, _JPEG_MAX_STEP + 1, dtype=np.float64)


class JPEGWarning(UserWarning):
    """A frame decoded from a JPEG was measured with its own noise estimate (docs/own-camera.md)."""


def jpeg_steps(image) -> dict:
    """The quantiser steps a decoded JPEG frame's 8 x 8 blocks show, at the lowest frequencies.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey or ``(H, W, 3|4)`` colour (its luminance, Rec. 601, as JPEG's Y is),
        uint8 (other dtypes are not JPEG's and give an empty result).

    Returns
    -------
    dict
        ``{(u, v): step}`` for each of the frequencies :data:`JPEG_FREQUENCIES` whose cosine
        coefficients fall on multiples of a step of 2 or more (orthonormal DCT units, as
        JPEG's quantisation tables); empty when none does: not a JPEG, a JPEG cropped off its
        8 px grid or resized, one of quality about 98 or more (steps of 1), or too few blocks
        with structure to tell (a flat scene, a checkerboard's plain squares).

    Notes
    -----
    A baseline JPEG stores each 8 x 8 block's DCT coefficient ``(u, v)`` as a multiple of its
    step ``q``; decoding adds only the rounding to whole grey levels (std about 0.29 of a
    coefficient unit). Among the blocks whose coefficient is at least ``q / 2`` away from 0,
    the mean of ``cos(2 pi d / q)`` is then near 1 (0.66 for ``q = 2``), and about 0 (std
    ``1/sqrt(2 n)``) for a frame that was never compressed; a step is found where it is at
    least :data:`JPEG_SCORE` over at least :data:`_JPEG_MIN_COUNT` blocks, the coefficients
    lie within :data:`_JPEG_MAX_RMS` (RMS) of its multiples and fill at least
    :data:`_JPEG_MIN_MULTIPLES` of them (two for a step of 2): the largest such step up to
    :data:`_JPEG_MAX_STEP` (a multiple of the step scores ``P(even) - P(odd)``, not near 1,
    unless the coefficients happen to fill only the even multiples: then the step found is
    twice the encoder's, as on strongly blurred frames). Up to
    :data:`JPEG_BLOCKS` blocks, evenly spread, are read; a colour frame is tried in both channel
    orders (the second only where the first does not show a step at every frequency). The
    coefficients are NumPy's matrix products; the scores are compiled kernels that add in
    NumPy's order, so the result is the one of the plain NumPy passes, bit for bit.

    Examples
    --------
    >>> import cv2, numpy as np
    >>> rng = np.random.default_rng(0)
    >>> img = cv2.GaussianBlur(rng.uniform(0, 255, (256, 256)), (0, 0), 2).astype(np.uint8)
    >>> jpeg_steps(img)
    {}
    >>> _, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 75])
    >>> jpeg_steps(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED))[(0, 1)]
    6
    """
    return _jpeg_steps(estimator_input(image))


def _jpeg_steps(image) -> dict:
    """:func:`jpeg_steps` of an image in :func:`blurlib.io.images.estimator_input`'s form."""
    if image.dtype != np.uint8:
        return {}
    H, W = image.shape[0] // 8, image.shape[1] // 8
    if H * W < _JPEG_MIN_COUNT:
        return {}
    sub, nr, nc = _gathered(image)
    if sub.ndim == 2:
        return _lattice_steps(_blocks(sub, nr, nc))
    # JPEG's Y is the Rec. 601 luma of the colours in their true order; an array may hold them
    # as RGB (blurlib.read_image) or BGR (cv2.imread): the order that shows more steps (the
    # first where both show as many, so the second is not needed where the first shows a
    # step at every frequency)
    first = _lattice_steps(_blocks(sub @ _LUMA, nr, nc))
    if len(first) == len(JPEG_FREQUENCIES):
        return first
    second = _lattice_steps(_blocks(sub @ _LUMA[::-1], nr, nc))
    return second if len(second) > len(first) else first


def _gathered(image: np.ndarray) -> tuple:
    """Every k-th block row and column of a uint8 frame, up to :data:`JPEG_BLOCKS` blocks:
    ``(sub, nr, nc)``, ``sub`` the ``nr x nc`` blocks' pixels side by side as a C-contiguous
    float64 ``(8 nr, 8 nc)`` or ``(8 nr, 8 nc, 3)`` array, taken from a strided view of the
    frame's blocks (rows and columns 0, k, 2k, ...)."""
    H, W = image.shape[0] // 8, image.shape[1] // 8
    k = max(1, int(math.ceil(math.sqrt(H * W / JPEG_BLOCKS))))
    nr, nc = -(-H // k), -(-W // k)
    grid = image[:H * 8, :W * 8].reshape(H, 8, W, 8, *image.shape[2:])[::k, :, ::k]
    return np.ascontiguousarray(grid, dtype=np.float64).reshape(nr * 8, nc * 8, *image.shape[2:]), nr, nc


def _blocks(lum: np.ndarray, nr: int, nc: int) -> np.ndarray:
    """The ``nr x nc`` 8 x 8 blocks side by side in ``lum`` as a C-contiguous ``(nr nc, 8, 8)``
    array, row by row."""
    return lum.reshape(nr, 8, nc, 8).transpose(0, 2, 1, 3).reshape(-1, 8, 8)


def _lattice_steps(b: np.ndarray) -> dict:
    """:func:`jpeg_steps` on the luminance of gathered 8 x 8 blocks ``b`` (``(n, 8, 8)``
    float64, C-contiguous)."""
    found = _lattice_fit(b)[-1]
    out = {f: int(s) for f, s in zip(JPEG_FREQUENCIES, found) if s}
    # a quantisation table steps the horizontal and vertical frequencies of one order alike;
    # a pattern's chance lattices fall on unrelated steps
    for a, b in _JPEG_PAIRS:
        if a in out and b in out and abs(out[a] - out[b]) <= max(1.0, _JPEG_PAIR_RATIO * min(out[a], out[b]) - min(
                out[a], out[b])):
            return out
    return {}


def _lattice_fit(b: np.ndarray) -> tuple:
    """The step found at each of :data:`JPEG_FREQUENCIES` in blocks ``b`` (as
    :func:`_lattice_steps` takes them), before the pairs are compared, and what it was found
    from.

    Returns
    -------
    tuple
        ``(d, kinds, cnt, rms, score, found)``: the coefficients ``(frequency, block)``; the
        kinds of busy block, counted up to :data:`_JPEG_MIN_KINDS`; per frequency and step
        (2 to :data:`_JPEG_MAX_STEP`) the blocks far from 0, their RMS distance from the
        step's multiples and the score (each NaN where it was not needed); the step found per
        frequency (0: none). ``cnt``, ``rms`` and ``score`` are None where there are too few
        kinds of block, ``score`` too where no step has the count and RMS distance to pass.

    Notes
    -----
    The coefficients are NumPy's matrix products; the kinds, counts, RMS distances, scores
    and multiples are the compiled kernels :func:`._kernels.jpeg_kinds`,
    :func:`._kernels.jpeg_fit` and :func:`._kernels.jpeg_choose`, which add in NumPy's pairwise
    order over every block (0 for the blocks not counted), so each has the bits of the NumPy
    expression it replaces. A step's RMS distance is computed only where its count passes,
    its score only where the RMS distance passes too (it cannot pass otherwise), from the
    largest step down to the one found, its cosines by ``np.cos`` on just its far blocks'
    arguments.
    """
    from . import _kernels as kn

    nf = len(JPEG_FREQUENCIES)
    found = np.zeros(nf, np.int64)
    d = np.ascontiguousarray((_DCT @ b @ _DCT.T)[:, _U, _V].T)  # (frequency, block)
    # a noiseless periodic pattern (a synthetic checkerboard on the 8 px grid) has only a few
    # kinds of block, whose few coefficient values may fall near a step's multiples by chance
    kinds = kn.jpeg_kinds(d, _JPEG_MIN_KINDS)
    if kinds < _JPEG_MIN_KINDS:
        return d, kinds, None, None, None, found
    shape = (nf, _STEPS.size)
    cnt = np.empty(shape, np.int64)
    rms = np.empty(shape)
    off = np.empty(shape, np.int64)
    args = np.empty(d.size * _STEPS.size)
    na = kn.jpeg_fit(d, _STEPS, _JPEG_MIN_COUNT, _JPEG_MAX_RMS, cnt, rms, off, args)
    if na == 0:
        return d, kinds, cnt, rms, None, found
    score = np.full(shape, np.nan)
    kn.jpeg_choose(d, _STEPS, cnt, off, np.cos(args[:na]), JPEG_SCORE, _JPEG_MIN_MULTIPLES, score, found)
    return d, kinds, cnt, rms, score, found


def _warn_jpeg(image) -> None:
    """:class:`JPEGWarning` if ``image`` (as :func:`blurlib.io.images.estimator_input` gives
    it) is a decoded JPEG. The message is the same for every frame (Python shows it once
    per place, not once per frame)."""
    if not _jpeg_steps(image):
        return
    warnings.warn(
        "the frame looks JPEG-compressed (its 8 x 8 blocks' cosine coefficients fall on a quantiser's steps): "
        "the compression removes the fine noise the frame's noise estimate reads, while its own errors stay, so "
        "edges are accepted too readily and blur from texture reads low at large blur. Pass noise= (--noise on the "
        "command line): the camera's noise std in grey levels, which blurlib.measure_noise ('blurlib noise') "
        "measures from a few still frames (docs/own-camera.md, 'JPEG frames')",
        JPEGWarning,
        stacklevel=_outside_blurlib(),
    )


def _outside_blurlib() -> int:
    """The ``stacklevel`` of the first caller outside the blurlib package, seen from the
    function that calls this one: a warning then names the user's line (a notebook cell, a
    script), and Python's once-per-place filter shows it once per such line."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep  # blurlib/
    frame, level = sys._getframe(2), 2  # the caller of _warn_jpeg is at stacklevel 2
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(root):
        frame, level = frame.f_back, level + 1
    return level
