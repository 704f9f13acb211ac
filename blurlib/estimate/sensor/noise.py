"""Before the estimator, when a frame cannot tell its own noise (JPEG frames): the camera's noise.

Part of :mod:`blurlib.estimate` (:func:`measure_noise`; the JPEG check itself,
:func:`~blurlib.estimate.jpeg.jpeg_steps` and :class:`~blurlib.estimate.jpeg.JPEGWarning`, is
:mod:`blurlib.estimate.jpeg`; ``blur_map(image, noise=...)`` and every estimator that takes
``noise=`` use the noise given instead of the frame's own estimate). docs/own-camera.md,
"JPEG frames: give the camera's noise", says when it matters and what was measured.

The estimator reads the noise from the frame itself (:func:`.luminance.noise_sigma`, the
median of a Laplacian response: the finest frequencies, where a scene has least structure).
It needs it twice: edges must stand ``snr`` times above the noise, and the texture model
subtracts the noise's energy at each scale before it compares the scales. A JPEG encoder
quantises each 8 x 8 block's cosine coefficients, and the finest ones of a camera's noise
mostly round to zero: the estimate falls (sensor noise of 1.24 grey levels reads 0.29-0.49
at quality 95, and 0.29, its floor, at 90 and below). The errors the compression leaves are
not smaller, only moved to coarser frequencies and the block edges, where the texture
model's scales see them (a noise-equivalent 1.25-1.32 grey levels on the 1 px gradient scale
at quality 85-90, 1.4-1.8 at 60-30, on the rendered textures of docs/lines_and_texture.md:
``scripts/jpeg_table.py``). Too little is subtracted, a blurred texture keeps fine-scale
energy it does not have, and large blurs read low (4 px: 0.5-0.9 x). One JPEG frame cannot
tell the camera's noise from its compression errors, so:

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
import warnings

import cv2
import numpy as np

from ...io.images import estimator_input, frame_sequence
from ..jpeg import JPEGWarning, jpeg_steps
from ..luminance import as_luminance

__all__ = ["measure_noise", "NOISE_SCALE"]

#: Gradient scale (px) :func:`measure_noise` reads the fluctuation at: the finest scale of
#: the texture model's levels (``texture.model.default_levels``: 1, 2 and 4 px on each plane).
NOISE_SCALE = 1.0
#: Tiles (:data:`_MOTION_TILE` px) whose mean frame-to-frame gradient energy exceeds this
#: many times the other tiles' are left out of :func:`measure_noise` (something changed in
#: part of the frame); white noise's tiles vary by about 15 %. (Against the mean, not the
#: median: in JPEG frames of a still scene most blocks may not change at all from one frame
#: to the next.)
_OUTLIER = 10.0
#: Above this share of the tiles' pixels left out: a warning that something changed.
_MOVED_SHARE = 0.01
#: A tile where more than this share of the frame-to-frame difference follows the scene's
#: gradient (a shift there), and whose energy is above :data:`_MOVING_ENERGY` x the median
#: tile's, moved: it is left out, with a warning. Measured per tile: white noise at most 0.04,
#: still JPEG frames up to 0.69 (at the noise's energy); a shift of 1 px at least 0.69, of
#: 0.3 px 0.13-0.27 (not told apart).
_MOTION_SHARE = 0.5
_MOVING_ENERGY = 3.0
_MOTION_TILE = 32
#: A pair of frames where more than this share of the tiles follows the gradient moved as a
#: whole (no still part to compare with): it is left out, with a warning.
_MOVED_MOST = 0.5
#: A tile where more than this share of the pixels is the same in both frames is one the
#: compression repeats (a flat part of a JPEG): it says nothing of the noise, and is left out.
#: Frames never compressed, of noise std 1 grey level or more, have about 0.2-0.3.
_QUIET_SHARE = 0.9
#: A pair whose difference follows the mean frame's brightness by more than this share of its
#: variance changed exposure, gain or light: it is left out, with a warning.
_EXPOSURE_SHARE = 0.2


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

    ``raw`` is the image as given, ``image`` what :func:`blurlib.io.images.estimator_input`
    made of it.
    """
    if isinstance(noise, (bool, np.bool_)) or not isinstance(noise, (int, float, np.integer, np.floating)):
        raise TypeError(f"noise must be a non-negative number (the noise std in the image's grey levels) or None, "
                        f"got {noise!r}")
    try:
        v = float(noise)
    except OverflowError:  # a Python int beyond float's range
        v = math.inf
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"noise must be a non-negative finite number (the noise std in the image's grey levels), "
                         f"got {noise!r}")
    return v / _grey_scale(raw, image)


def _frames(frames, who: str):
    """Yield ``(index, raw, image)`` of each frame, refusing one image and paths."""
    it = frame_sequence(frames, f"{who} needs two frames or more", "noise")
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
        Two or more frames of one shape and dtype, of a scene that does not move, taken at
        the same exposure (a tripod; 5-10 frames are plenty): ``(H, W)`` grey or
        ``(H, W, 3|4)`` colour (its luminance, Rec. 601), any dtype :func:`blurlib.blur_map`
        reads (or an ``(N, H, W)`` stack). JPEG frames as the camera stores them; not the
        frames of a video whose codec predicts one frame from the last (MPEG-4, H.264: they
        copy unchanged blocks, and the noise reads low), only an intra-frame codec's (MJPG,
        FFV1).
    scale : float, optional
        Gradient scale (px) the fluctuation is read at (:data:`NOISE_SCALE`, 1 px: the
        texture model's finest).

    Returns
    -------
    float
        The std (grey levels of the frames: 0-255 for uint8) of the white noise whose
        gradient at ``scale`` fluctuates as much as the frames' does from one frame to the
        next: for white noise the pixel std; for a JPEG frame the noise the estimator should
        subtract, to pass as ``blur_map(..., noise=...)``. 0 (with a warning) for identical
        frames. NaN, with a warning, where no pixel is far enough from a clipped one (at 0
        or the dtype's maximum, in some frame) to be read.

    Raises
    ------
    TypeError, ValueError
        ``frames`` one image, a path, not a sequence, fewer than two, or of different
        shapes or dtypes; a frame that is not an image; ``scale`` not a positive finite
        number. The message names it.

    Warns
    -----
    RuntimeWarning
        The frames differ by more than noise: in some 32 px tiles more than
        :data:`_MOTION_SHARE` of the frame-to-frame difference follows the scene's own
        gradient (the scene or the camera moved there), or changed more than 10 x the rest
        (something moved in them, a light flickered): those tiles are left out, and the
        value may still read high. Also: identical frames; no pixel to read.

    Notes
    -----
    For each pair of consecutive frames, the difference ``d`` of their luminances is filtered
    by the Gaussian derivatives of std ``scale`` along both axes; the mean of the squared
    gradient over the pixels (without the border, pixels within the filter's reach of one
    clipped in either frame, and the 32 px tiles that moved or changed far more than the
    rest, :data:`_OUTLIER`) is divided by the white noise's (the filters' squared sums, times 2 for a difference). The pairs'
    variances are averaged, weighted by their pixels. A still scene's structure cancels in
    the difference; what fluctuates is the sensor's noise as the camera's processing and
    compression leave it. Motion: in each 32 px tile ``d`` is regressed on the mean frame's
    two gradient components (a shift); the share of ``d``'s variance that explains is about
    0 for noise (JPEG's errors: up to 0.32), 0.7-0.8 for a shift of a pixel; a tile above
    0.5 is left out. A sub-pixel shift (vibration) is not told from noise and reads high.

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
    from ..derivatives import _kernels

    g, dg = _kernels(float(scale))
    g64, dg64 = g.astype(np.float64), dg.astype(np.float64)
    gain = float((g64 @ g64) * (dg64 @ dg64))  # one component's variance for unit white noise
    m = g.size // 2
    prev = None
    kind = None
    unit0 = None
    pairs = []  # (variance, pixels) of the pairs read
    dropped = {"identical": [], "moved": [], "exposure": [], "quiet": [], "clipped": []}
    left = {"moved": 0, "changed": 0, "total": 0}
    n = 0
    for i, raw, image in _frames(frames, "measure_noise"):
        lum, clipped = as_luminance(image)
        this = (lum.shape, image.dtype, image.ndim)
        if kind is None:
            kind = this
            if min(lum.shape) <= 2 * m + 2:
                raise ValueError(f"frames must be larger than {2 * m + 2} x {2 * m + 2} px for the {scale:g} px "
                                 f"gradient, got {lum.shape[0]} x {lum.shape[1]}")
        elif this != kind:
            raise ValueError(f"frames must all have one shape and dtype: frames[0] is {_describe_frame(kind)}, "
                             f"frames[{i}] is {_describe_frame(this)}")
        units = _grey_scale(raw, image)
        if unit0 is None:
            unit0 = units
        # in the first frame's luminance units (a float frame's power-of-two rescaling may
        # differ from frame to frame; grey levels of 1e300 would overflow the energies)
        cur = (lum.astype(np.float64) * (units / unit0), clipped)
        n += 1
        if prev is not None:
            why, v = _pair_variance(prev, cur, g64, dg64, gain, m, left)
            if why is None:
                pairs.append(v)
            else:
                dropped[why].append(i)
        prev = cur
    if n < 2:
        raise ValueError(f"frames must hold at least two frames of a still scene, got {n}")
    npairs = n - 1
    said = []
    for why, text in (("identical", "identical (a repeated frame)"),
                      ("exposure", "of another exposure, gain or light (the difference follows the scene's own "
                                   "brightness)"),
                      ("moved", "moved as a whole (the difference follows the scene's gradient in most of it)"),
                      ("quiet", "without a pixel that changes (flat, or every block repeated by the compression)"),
                      ("clipped", "without a pixel far enough from a clipped one (at 0 or the maximum) to be read")):
        if dropped[why]:
            ks = ", ".join(f"{k - 1}-{k}" for k in dropped[why][:6]) + (" ..." if len(dropped[why]) > 6 else "")
            said.append(f"{len(dropped[why])} of {npairs} pairs of frames {text}: left out ({ks})")
    if not pairs:
        if len(dropped["identical"]) == npairs:
            warnings.warn("measure_noise: the frames are identical: copies of one frame (or a codec repeating it), "
                          "not a camera's successive frames; returning 0", RuntimeWarning, stacklevel=2)
            return 0.0
        reason = "; ".join(said)
        if dropped["clipped"]:
            reason += "; expose so that less of the scene is black or white"
        warnings.warn(f"measure_noise: no noise to read: {reason}; returning NaN (use frames of a still scene, a "
                      "tripod, at one exposure)", RuntimeWarning, stacklevel=2)
        return math.nan
    if left["moved"] or left["changed"] > _MOVED_SHARE * left["total"]:
        parts = []
        if left["moved"]:
            parts.append(f"{100.0 * left['moved'] / left['total']:.1f} % of it moved (its difference follows the "
                         "scene's gradient)")
        if left["changed"]:
            parts.append(f"{100.0 * left['changed'] / left['total']:.1f} % changed far more than the rest")
        said.append(" and ".join(parts) + ": left out")
    if said:
        warnings.warn(f"measure_noise: the frames differ by more than noise: {'; '.join(said)}. The value is the "
                      "rest's, and may read high if more moved than was found", RuntimeWarning, stacklevel=2)
    var = float(np.average([v for v, _ in pairs], weights=[w for _, w in pairs]))
    return float(math.sqrt(var) * unit0)


def _pair_variance(prev, cur, g64, dg64, gain, m, left):
    """``(None, (variance, pixels))`` of one pair of frames, or ``(reason, None)`` where the
    pair is left out: ``clipped`` (no pixel far enough from a clipped one), ``identical``,
    ``exposure`` (the difference follows the mean frame's brightness), ``moved`` (more than
    :data:`_MOVED_MOST` of the tiles moved) or ``quiet`` (no tile with pixels that change). ``left`` counts the pixels of tiles left out."""
    keep = np.ones((prev[0].shape[0] - 2 * m, prev[0].shape[1] - 2 * m), bool)
    for c in (prev[1], cur[1]):
        if c is not None and c.any():
            near = cv2.dilate(c.astype(np.uint8), np.ones((2 * m + 1, 2 * m + 1), np.uint8))
            keep &= near[m:-m, m:-m] == 0
    if not keep.any():
        return "clipped", None
    d = prev[0] - cur[0]
    inner = d[m:-m, m:-m]
    if not np.any(inner[keep]):
        return "identical", None
    mean_frame = 0.5 * (prev[0] + cur[0])
    # a change of exposure or gain (or flicker) scales the scene: the difference follows its
    # brightness (a constant offset cancels in the gradients and is no matter)
    bright = mean_frame[m:-m, m:-m][keep][::4]
    t = inner[keep][::4]
    bright, t = bright - bright.mean(), t - t.mean()
    bb, tt = float(bright @ bright), float(t @ t)
    if bb > 0 and tt > 0 and float(bright @ t) ** 2 / (bb * tt) > _EXPOSURE_SHARE:
        return "exposure", None
    gx = cv2.sepFilter2D(d, cv2.CV_64F, dg64, g64, borderType=cv2.BORDER_REFLECT)[m:-m, m:-m]
    gy = cv2.sepFilter2D(d, cv2.CV_64F, g64, dg64, borderType=cv2.BORDER_REFLECT)[m:-m, m:-m]
    e = gx * gx + gy * gy
    tiles = _tiles(inner, mean_frame, e, g64, dg64, m, keep)
    active = tiles["n"] >= 32
    active &= tiles["same"] <= _QUIET_SHARE * tiles["n"]  # not a tile every frame repeats
    if not active.any():
        return "quiet", None
    shifted = active & (tiles["r2"] > _MOTION_SHARE)
    if shifted.sum() > _MOVED_MOST * active.sum():
        return "moved", None
    # a part that moved stands out from the still rest by its energy too (a still JPEG's tile
    # may follow the gradient by chance, at the noise's energy)
    per_px = tiles["e"] / np.maximum(tiles["n"], 1)
    ref = float(np.median(per_px[active]))
    moving = shifted & (per_px > _MOVING_ENERGY * ref)
    loud = _loud(tiles["e"], tiles["n"], active & ~moving)
    use = active & ~moving & ~loud
    left["moved"] += int(tiles["n"][moving].sum())
    left["changed"] += int(tiles["n"][loud].sum())
    left["total"] += int(tiles["n"][active].sum())
    npx = float(tiles["n"][use].sum())
    # two components, and the difference of two frames holds twice one frame's noise
    return None, (float(tiles["e"][use].sum()) / npx / (4.0 * gain), npx)


def _tiles(inner, mean_frame, e, g64, dg64, m, keep) -> dict:
    """Per :data:`_MOTION_TILE` px tile: kept pixels ``n``, their energy sum ``e``, pixels
    whose difference is exactly 0 (``same``), and ``r2``: the share of the difference's
    variance its regression on the mean frame's two gradient components (a shift of the
    scene there) explains, fitted on every second pixel (0 where it cannot be)."""
    gx = cv2.sepFilter2D(mean_frame, cv2.CV_64F, dg64, g64, borderType=cv2.BORDER_REFLECT)[m:-m, m:-m]
    gy = cv2.sepFilter2D(mean_frame, cv2.CV_64F, g64, dg64, borderType=cv2.BORDER_REFLECT)[m:-m, m:-m]
    T = _MOTION_TILE
    H, W = keep.shape
    ny, nx = -(-H // T), -(-W // T)
    out = {k: np.zeros((ny, nx)) for k in ("n", "e", "same", "r2")}
    for iy in range(ny):
        for ix in range(nx):
            sl = (slice(iy * T, iy * T + T), slice(ix * T, ix * T + T))
            k = keep[sl]
            nk = int(k.sum())
            if nk == 0:
                continue
            v = inner[sl]
            out["n"][iy, ix] = nk
            out["e"][iy, ix] = float(e[sl][k].sum())
            out["same"][iy, ix] = int(np.count_nonzero(v[k] == 0))
            k2 = k[::2, ::2]
            if k2.sum() < 32:
                continue
            a, b, t = gx[sl][::2, ::2][k2], gy[sl][::2, ::2][k2], v[::2, ::2][k2]
            t = t - t.mean()
            tot = float(t @ t)
            if tot <= 0:
                continue
            A = np.stack([a - a.mean(), b - b.mean()], axis=1)
            coef, *_ = np.linalg.lstsq(A, t, rcond=None)
            r = t - A @ coef
            out["r2"][iy, ix] = max(0.0, 1.0 - float(r @ r) / tot)
    return out


def _loud(e, n, cand) -> np.ndarray:
    """Tiles of ``cand`` whose mean energy is above :data:`_OUTLIER` x the other candidates'
    (iterated): a part of the frame that changed without following the gradient."""
    loud = np.zeros_like(cand)
    for _ in range(3):
        rest = cand & ~loud
        if not rest.any():
            break
        ref = e[rest].sum() / n[rest].sum()
        new = cand & (e > _OUTLIER * ref * n) & (ref > 0)
        if np.array_equal(new, loud):
            break
        loud = new
    return loud


def _describe_frame(kind) -> str:
    (h, w), dtype, ndim = kind
    return f"{h} x {w} px {'colour' if ndim == 3 else 'grey'} {np.dtype(dtype).name}"
