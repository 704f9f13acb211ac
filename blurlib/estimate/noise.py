"""Stage 0 of the estimator, when a frame cannot tell its own noise: JPEG frames.

Part of :mod:`blurlib.estimate` (:func:`measure_noise`, :func:`jpeg_steps`,
:class:`JPEGWarning`; ``blur_map(image, noise=...)`` and every estimator that takes
``noise=`` use the noise given instead of the frame's own estimate). docs/own-camera.md,
"JPEG frames: give the camera's noise", says when it matters and what was measured.

The estimator reads the noise from the frame itself (:func:`.luminance.noise_sigma`, the
median of a Laplacian response: the finest frequencies, where a scene has least structure).
It needs it twice: edges must stand ``snr`` times above the noise, and the texture model
subtracts the noise's energy at each scale before it compares the scales. A JPEG encoder
quantises each 8 x 8 block's cosine coefficients, and the finest ones of a camera's noise
mostly round to zero: the estimate falls (sensor noise 1.24 grey levels reads 0.29 at
quality 90, 0.25 at 75). The errors the compression leaves are not smaller, only moved to
coarser frequencies and the block edges, where the texture model's scales see them (a
noise-equivalent 1.2-1.5 grey levels at quality 90 on the 1 px gradient scale, 1.1-2.1 at
75, on the rendered textures of docs/lines_and_texture.md). Too little is subtracted, a
blurred texture keeps fine-scale energy it does not have, and large blurs read low (4 px:
0.5-0.9 x). One JPEG frame cannot tell the camera's noise
from its compression errors, so:

* :func:`measure_noise` measures it from a few frames of a still scene (a tripod, the same
  exposure): the fluctuation from frame to frame, at the 1 px gradient scale the texture
  model's finest level reads, as the std of the white noise that would give it. Compression
  included; for white noise it is the pixel std.
* :func:`jpeg_steps` tells a decoded JPEG frame by its 8 x 8 blocks' cosine coefficients,
  which fall on the steps of the encoder's quantiser; the estimator warns (:class:`JPEGWarning`)
  when such a frame is measured without ``noise=``.
"""

from __future__ import annotations

import math
import os
import warnings

import cv2
import numpy as np

from .._images import estimator_input
from .luminance import as_luminance

__all__ = ["JPEGWarning", "jpeg_steps", "measure_noise", "NOISE_SCALE", "JPEG_BLOCKS", "JPEG_FREQUENCIES",
           "JPEG_SCORE"]

#: Gradient scale (px) :func:`measure_noise` reads the fluctuation at: the finest scale of
#: the texture model's levels (``texture.default_levels``: 1, 2 and 4 px on each plane).
NOISE_SCALE = 1.0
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
#: (orthonormal DCT units): a decoder's rounding gives about 0.3, a camera's noise 1 or more,
#: so a few tight clusters of values of a noisy frame (a checkerboard's edge blocks) that
#: happen to lie near multiples of a large step are not taken for a quantiser.
_JPEG_MAX_RMS = 0.6
#: Distinct multiples of a step above 2 the coefficients must fall on (a quantiser fills many;
#: a noiseless pattern's few clusters may lie on one or two by chance).
_JPEG_MIN_MULTIPLES = 4
#: The orthonormal 8-point DCT-II (rows: frequencies), JPEG's transform.
_DCT = np.sqrt(2.0 / 8.0) * np.cos(np.pi * (2 * np.arange(8)[None, :] + 1) * np.arange(8)[:, None] / 16.0)
_DCT[0] /= np.sqrt(2.0)
#: Pixels whose frame-to-frame gradient energy exceeds this many times the median are left
#: out of :func:`measure_noise` (motion, flicker); pure noise has 1e-6 of its pixels there.
_OUTLIER = 20.0
#: Above this share of pixels left out, the scene or the camera moved: a warning.
_MOVED_SHARE = 0.01
#: The coarser scale (x ``scale``) :func:`measure_noise` also reads, to tell motion: a still
#: camera's noise, JPEG's errors included, reads about the same std there (1.0-1.3 x at
#: quality 50-100; 2.4 x at quality 30 and 4 px blur), a scene that moved by a pixel 3.8 x.
_MOTION_SCALE = 4.0
#: Above this ratio of the coarse to the fine reading: a warning that the scene moved.
_MOTION_RATIO = 3.0


class JPEGWarning(UserWarning):
    """A frame decoded from a JPEG was measured with its own noise estimate (docs/own-camera.md)."""


def _grey_scale(raw: np.ndarray, image: np.ndarray) -> float:
    """Grey levels of the input per unit of the estimator's luminance (255 for uint8,
    65535 for uint16, the power-of-two rescaling undone for a float image)."""
    if image.dtype.kind in "ui":
        return float(np.iinfo(image.dtype).max)
    top = float(np.max(np.abs(image)))
    vals = np.asarray(raw)
    big = float(np.max(np.abs(vals[..., :3] if vals.ndim == 3 else vals)))
    return big / top if top > 0 else 1.0


def noise_in_luminance(raw, image, noise) -> float:
    """``noise`` (grey levels of ``raw``) in the estimator's luminance units, checked.

    ``raw`` is the image as given, ``image`` what :func:`blurlib._images.estimator_input`
    made of it.
    """
    if isinstance(noise, (bool, np.bool_)) or not isinstance(noise, (int, float, np.integer, np.floating)):
        raise TypeError(f"noise must be a non-negative number (the noise std in the image's grey levels) or None, "
                        f"got {noise!r}")
    v = float(noise)
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"noise must be a non-negative finite number (the noise std in the image's grey levels), "
                         f"got {noise!r}")
    return v / _grey_scale(raw, image)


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
    :data:`JPEG_BLOCKS` blocks, evenly spread, are read (0.6 ms for a VGA frame).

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
    image = estimator_input(image)
    if image.dtype != np.uint8:
        return {}
    H, W = image.shape[0] // 8, image.shape[1] // 8
    if H * W < _JPEG_MIN_COUNT:
        return {}
    # every k-th block row and column, up to JPEG_BLOCKS blocks
    k = max(1, int(math.ceil(math.sqrt(H * W / JPEG_BLOCKS))))
    rows = np.arange(0, H, k)
    cols = np.arange(0, W, k)
    px = (rows[:, None] * 8 + np.arange(8)[None, :]).ravel()
    pc = (cols[:, None] * 8 + np.arange(8)[None, :]).ravel()
    sub = image[np.ix_(px, pc)].astype(np.float64)
    if sub.ndim == 3:
        sub = sub @ np.array([0.299, 0.587, 0.114])
    b = sub.reshape(rows.size, 8, cols.size, 8).transpose(0, 2, 1, 3).reshape(-1, 8, 8)
    u = [f[0] for f in JPEG_FREQUENCIES]
    v = [f[1] for f in JPEG_FREQUENCIES]
    d = (_DCT @ b @ _DCT.T)[:, u, v].T  # (frequency, block)
    q = np.arange(2, _JPEG_MAX_STEP + 1, dtype=np.float64)[None, :, None]
    far = np.abs(d)[:, None, :] >= q / 2.0
    cnt = far.sum(axis=2)
    score = (np.cos(2.0 * np.pi * d[:, None, :] / q) * far).sum(axis=2) / np.maximum(cnt, 1)
    k = np.rint(d[:, None, :] / q)
    rms = np.sqrt(((d[:, None, :] - k * q) ** 2 * far).sum(axis=2) / np.maximum(cnt, 1))
    ok = (cnt >= _JPEG_MIN_COUNT) & (score >= JPEG_SCORE) & (rms <= _JPEG_MAX_RMS)
    out = {}
    for i, f in enumerate(JPEG_FREQUENCIES):
        for j in np.nonzero(ok[i])[0][::-1]:  # the largest step first
            step = int(q[0, j, 0])
            ks = np.unique(k[i, j][far[i, j]])
            if ks.size >= (_JPEG_MIN_MULTIPLES if step > 2 else 2):
                out[f] = step
                break
    return out


def _warn_jpeg(image) -> None:
    """:class:`JPEGWarning` if ``image`` (as :func:`blurlib._images.estimator_input` gives
    it) is a decoded JPEG. The message is the same for every frame (Python shows it once
    per place, not once per frame)."""
    if not jpeg_steps(image):
        return
    warnings.warn(
        "the frame looks JPEG-compressed (its 8 x 8 blocks' cosine coefficients fall on a quantiser's steps): "
        "the compression removes the fine noise the frame's noise estimate reads, while its own errors stay, so "
        "edges are accepted too readily and blur from texture reads low at large blur. Pass noise= (--noise on the "
        "command line): the camera's noise std in grey levels, which blurlib.measure_noise ('blurlib noise') "
        "measures from a few still frames (docs/own-camera.md, 'JPEG frames')",
        JPEGWarning,
        stacklevel=3,
    )


def _frames(frames, who: str):
    """Yield ``(index, raw, image)`` of each frame, refusing one image and paths."""
    if isinstance(frames, np.ndarray) and (frames.ndim == 2 or (frames.ndim == 3 and frames.shape[2] in (3, 4))):
        raise TypeError(f"frames must be a sequence of frames (a list of images, or an (N, H, W) stack), "
                        f"got one image of shape {frames.shape}: {who} needs two frames or more")
    if isinstance(frames, (str, bytes, os.PathLike)):
        raise TypeError(f"frames must be a sequence of images (arrays), got the path {str(frames)!r}: read "
                        "them first (blurlib.load_image_folder, blurlib.read_image), or use 'blurlib noise'")
    try:
        it = iter(frames)
    except TypeError:
        raise TypeError(f"frames must be a sequence or iterable of images, got {type(frames).__name__}") from None
    for i, frame in enumerate(it):
        try:
            image = estimator_input(frame)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"frames[{i}]: {exc}") from None
        yield i, frame, image


def measure_noise(frames, *, scale: float = NOISE_SCALE) -> float:
    """The noise std of a camera (grey levels) from frames of a still scene, compression included.

    Parameters
    ----------
    frames : sequence or iterable of numpy.ndarray
        Two or more frames of one shape, of a scene that does not move, taken at the same
        exposure (a tripod; 5-10 frames are plenty): ``(H, W)`` grey or ``(H, W, 3|4)``
        colour (its luminance, Rec. 601), any dtype :func:`blurlib.blur_map` reads (or an
        ``(N, H, W)`` stack). JPEG frames as the camera stores them.
    scale : float, optional
        Gradient scale (px) the fluctuation is read at (:data:`NOISE_SCALE`, 1 px: the
        texture model's finest).

    Returns
    -------
    float
        The std (grey levels of the frames: 0-255 for uint8) of the white noise whose
        gradient at ``scale`` fluctuates as much as the frames' does from one frame to the
        next: for white noise the pixel std; for a JPEG frame the noise the estimator should
        subtract, to pass as ``blur_map(..., noise=...)``. NaN, with a warning, if every
        pixel is clipped (at 0 or the dtype's maximum) in some frame.

    Raises
    ------
    TypeError, ValueError
        ``frames`` one image, a path, not a sequence, fewer than two, or of different
        shapes; a frame that is not an image; ``scale`` not a positive finite number. The
        message names it.

    Warns
    -----
    RuntimeWarning
        The frames differ by more than noise (the scene or the camera moved, or the light
        flickered): more than 1 % of the pixels fluctuate far beyond the rest, or the
        fluctuation at 4 x ``scale`` reads more than 3 x the std it reads at ``scale`` (a
        still camera's noise reads about the same at both). The value may read high.

    Notes
    -----
    For each pair of consecutive frames, the difference of their luminances is filtered by
    the Gaussian derivatives of std ``scale`` along both axes; the mean of the squared
    gradient over the pixels (without the border the coarse scale needs, pixels near a
    clipped one in either frame, and those beyond 20 x the median, :data:`_OUTLIER`) is
    divided by the white noise's
    (the filters' squared sums, times 2 for a difference). The pairs' variances are
    averaged. A still scene's structure cancels in the difference; what fluctuates is the
    sensor's noise as the camera's processing and compression leave it.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> scene = np.tile(np.linspace(40, 200, 320), (240, 1))
    >>> frames = [np.clip(np.rint(scene + rng.normal(0, 2, scene.shape)), 0, 255).astype(np.uint8)
    ...           for _ in range(4)]
    >>> round(measure_noise(frames), 1)
    2.0
    """
    if isinstance(scale, (bool, np.bool_)) or not isinstance(scale, (int, float, np.integer, np.floating)) or not (
            math.isfinite(float(scale)) and scale > 0):
        raise ValueError(f"scale must be a positive finite number of pixels, got {scale!r}")
    scales = (float(scale), float(scale) * _MOTION_SCALE)
    m = int(np.ceil(4.0 * scales[1]))  # the coarse kernel's radius: both read the same pixels
    prev = None
    shape = None
    variances, left_out, n = [], 0, 0
    for i, raw, image in _frames(frames, "measure_noise"):
        lum, clipped = as_luminance(image)
        units = _grey_scale(raw, image)
        if shape is None:
            shape = lum.shape
            if min(shape) <= 2 * m:
                raise ValueError(f"frames must be larger than {2 * m} x {2 * m} px for the {scale:g} px gradient "
                                 f"(and the {scales[1]:g} px one that tells motion), got {shape[0]} x {shape[1]}")
        elif lum.shape != shape:
            raise ValueError(f"frames must all have one shape: frames[0] is {shape[0]} x {shape[1]}, frames[{i}] is "
                             f"{lum.shape[0]} x {lum.shape[1]}")
        cur = (lum.astype(np.float64) * units, clipped)
        n += 1
        if prev is not None:
            keep = np.ones((shape[0] - 2 * m, shape[1] - 2 * m), bool)
            for c in (prev[1], cur[1]):
                if c is not None and c.any():
                    near = cv2.dilate(c.astype(np.uint8), np.ones((2 * m + 1, 2 * m + 1), np.uint8))
                    keep &= near[m:-m, m:-m] == 0
            if keep.any():
                v = [_gradient_variance(prev[0] - cur[0], t, m, keep) for t in scales]
                left_out += v[0][2]
                variances.append((v[0][0], v[0][1], int(keep.sum()), v[1][0]))
        prev = cur
    if n < 2:
        raise ValueError(f"frames must hold at least two frames of a still scene, got {n}")
    if not variances:
        warnings.warn("measure_noise: every pixel is clipped (at 0 or the maximum) in some frame: no noise to "
                      "measure; returning NaN", RuntimeWarning, stacklevel=2)
        return math.nan
    total = sum(v[2] for v in variances)
    coarse = float(np.mean([v[3] for v in variances]))
    fine = float(np.mean([v[0] for v in variances]))
    if left_out > _MOVED_SHARE * total or coarse > _MOTION_RATIO**2 * fine:
        warnings.warn("measure_noise: the frames differ by more than noise from one to the next (the scene or the "
                      "camera moved, or the light flickered): the value may read high", RuntimeWarning, stacklevel=2)
    weights = np.array([v[1] for v in variances], float)
    return float(math.sqrt(np.sum(weights * np.array([v[0] for v in variances])) / weights.sum()))


def _gradient_variance(d: np.ndarray, t: float, m: int, keep: np.ndarray) -> tuple[float, int, int]:
    """``(variance, pixels used, pixels left out)``: the white noise's variance (per frame,
    ``d`` being the difference of two) whose gradient at scale ``t`` has the mean energy of
    ``d``'s over the pixels ``keep`` (inside the margin ``m``), without those beyond
    :data:`_OUTLIER` times the median."""
    from .derivatives import _kernels

    g, dg = _kernels(t)
    g64, dg64 = g.astype(np.float64), dg.astype(np.float64)
    gain = float((g64 @ g64) * (dg64 @ dg64))  # one component's variance for unit white noise
    gx = cv2.sepFilter2D(d, cv2.CV_64F, dg64, g64, borderType=cv2.BORDER_REFLECT)
    gy = cv2.sepFilter2D(d, cv2.CV_64F, g64, dg64, borderType=cv2.BORDER_REFLECT)
    e = (gx * gx + gy * gy)[m:-m, m:-m][keep]
    med = float(np.median(e))
    ok = e <= _OUTLIER * med if med > 0 else np.ones(e.size, bool)
    # two components, and the difference of two frames holds twice one frame's noise
    return float(e[ok].mean()) / (4.0 * gain), int(ok.sum()), int(e.size - ok.sum())
