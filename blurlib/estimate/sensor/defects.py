"""Before stage 0 of the estimator: a camera's hot, dead and stuck pixels.

Part of :mod:`blurlib.estimate` (:func:`find_defects`, :func:`repair_defects`,
:class:`DefectMap`; ``blur_map(image, defects=...)`` and every estimator that takes
``defects=`` repair the frame with this module first). docs/own-camera.md, "Hot, dead and
stuck pixels", says when it matters and what was measured.

An optical image has no isolated pixels: even a point is spread by the lens and the pixel's
area. A sensor's defective pixels are exactly that, and they mislead the estimator in two
ways. A pixel stuck at the grey-level limit counts as clipped, and clipped pixels take every
edge within the coarse scale's reach out of the step model (the block becomes
``SATURATED``). A pixel that is only too bright or too dark (not clipped) adds fine-scale
gradient energy that the texture model reads as sharpness.

A single frame cannot tell a defect from a sharp point of the scene. A defect stays at the
same pixel from frame to frame while the scene moves, and stands out in a dark frame (lens
capped), so it is found from several frames, in each colour channel (a defect may be in one):

1. **Residual.** In each frame, how far every pixel lies outside the middle pair of its
   eight neighbours' values (above the 5th smallest, positive, or below the 4th, negative;
   0 between them), in the input's grey levels. At the border the neighbours are mirrored
   about the edge pixel, so a pixel is never its own neighbour. A defect stands out from
   all its neighbours but at most three (a pair, a line, a 2 x 2 cluster); a pixel of a
   smooth edge lies between its neighbours and has none.
2. **Across frames.** The per-pixel median of the residuals over the frames: the scene's own
   fine structure moves and averages out; a defect keeps its sign and size.
3. **Threshold.** A pixel is a defect where the median residual exceeds
   :data:`DEFECT_THRESHOLD` local robust standard deviations. The scale is 1.4826 x the
   median, over the :data:`DEFECT_NEIGHBOURHOOD` px square around the pixel, of the
   absolute median (over frames) of the pixel minus its neighbours' median: local, because
   a scene's residuals are small on a wall and large in foliage; not of the residual
   itself, which is 0 for half the pixels. On the border rows and columns it is at least
   that row's or column's own. And the scale is at least the noise's own in one frame:
   :data:`NOISE_RESIDUAL` x the frames' noise std (:func:`blurlib.estimate.noise_sigma`,
   with the pixels at 0 counted: a dark frame clips its noise there), and one grey level
   for an integer image. The floor is one frame's even for the median of many (whose noise
   is smaller): lowered, it also takes more of a moving photograph's persistent structure
   for defects, and more so with more frames (``scripts/defects_table.py`` prints both), so
   more frames do not find fainter defects.

What is not found: larger clusters (of a 3 x 3 only its corners stand out) and runs two
pixels wide (two adjacent columns), whose pixels have more than three defective neighbours;
on the frame's outermost rows and columns, whose neighbours are mirrored, a run along the
border or a cluster touching it; defects less than about 10 x the noise std from their
neighbours only in part, and less than 6 x not at all (``scripts/defects_table.py``). Growing a found defect into its
neighbours, tested against their good neighbours, was tried on an earlier variant: it spread
through a sharp photograph's texture (brick, one frame: 5471 false defects with it, 1166
without).

:func:`repair_defects` replaces each defect by the median of its good neighbours, per colour
channel, in the frame's own dtype: the frame the estimator then reads has no isolated
outlier and no false clipped pixel. Nothing else in the frame changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ...io.images import estimator_input, frame_sequence
from ..luminance import noise_sigma

__all__ = ["DEFECT_THRESHOLD", "DEFECT_NEIGHBOURHOOD", "NOISE_RESIDUAL", "DefectMap", "find_defects",
           "repair_defects", "check_defects"]

#: A pixel is a defect where the median over frames of its residual (how far it lies outside
#: the middle pair of its eight neighbours) exceeds this many local robust standard
#: deviations of that median. For white noise the residual's 1-in-10^6 level is 5.4 of its
#: std; the scene's sharp points (heavier tailed) are what the median over moving frames
#: removes.
DEFECT_THRESHOLD = 6.0
#: Side (px) of the square over which the residual's local robust std is taken.
DEFECT_NEIGHBOURHOOD = 9
#: The noise floor of the residual's scale, for white noise of std 1: the std of a pixel
#: minus its eight neighbours' median (1.09 measured on 4 x 10^6 pixels; 1.13 for noise
#: rounded to integers), a little above the residual's own (0.97; 1.04 rounded).
NOISE_RESIDUAL = 1.1
#: Elements per strip of the neighbour stack (frames x 8 x rows x columns): about 64 MB.
_STRIP_ELEMENTS = 1 << 23

_OFFSETS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


@dataclass(frozen=True, eq=False)
class DefectMap:
    """A camera's defective pixels, as :func:`find_defects` found them.

    Attributes
    ----------
    mask : numpy.ndarray
        ``(H, W)`` bool: True at a defective pixel.
    residual : numpy.ndarray
        ``(H, W)`` float: the median over the frames of how far each pixel lies outside
        the middle pair of its eight neighbours' values, in the input's grey levels (0-255
        for uint8 frames; a float frame's values), in the colour channel where it stands
        out most. Hot pixels are positive, dead ones negative.
    scale : numpy.ndarray
        ``(H, W)`` float: the local robust std of the pixels' residuals from their
        neighbours' median (grey levels), with its noise floor, which ``threshold``
        multiplies: a pixel is a defect where ``abs(residual) > threshold * scale``.
    threshold : float
        The threshold used, in robust standard deviations.
    n_frames : int
        Frames the map was found from.
    """

    mask: np.ndarray
    residual: np.ndarray
    scale: np.ndarray
    threshold: float
    n_frames: int

    @property
    def count(self) -> int:
        """Number of defective pixels."""
        return int(self.mask.sum())

    @property
    def shape(self) -> tuple:
        """``(H, W)`` of the frames."""
        return tuple(self.mask.shape)

    def __repr__(self) -> str:
        return (f"DefectMap({self.count} defective pixels of {self.mask.size} ({self.shape[0]} x "
                f"{self.shape[1]}), from {self.n_frames} frame{'s' if self.n_frames != 1 else ''}; "
                f"threshold {self.threshold:g} x the local robust std, median "
                f"{float(np.median(self.scale)):.3g} grey levels)")


def _reflect(i: np.ndarray, n: int) -> np.ndarray:
    """Indices mirrored about the edge pixels (numpy's 'reflect': -1 -> 1, n -> n - 2)."""
    i = np.abs(i)
    return np.where(i >= n, 2 * (n - 1) - i, i)


def _planes(frame, i: int):
    """A frame as ``(H, W, C)`` grey levels in its own dtype (C = 1 grey, 3 colour; floats
    as float64), its scale's floor (one grey level for an integer frame, else 0) and the
    noise std of each channel (grey levels)."""

    try:
        image = estimator_input(frame)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"frames[{i}]: {exc}") from None
    if min(image.shape[:2]) < 3:
        raise ValueError(f"frames must be at least 3 x 3 px, got frames[{i}] of {image.shape[0]} x {image.shape[1]}")
    if image.dtype.kind == "f":  # its own values, not the estimator's power-of-two rescaling
        raw = np.asarray(frame)
        vals = (raw[..., :3] if raw.ndim == 3 else raw).astype(np.float64)  # no float32 overflow
        top = float(np.max(np.abs(image)))
        unit = float(np.max(np.abs(vals))) / top if top > 0 else 1.0  # the rescaling undone
        hi, quant, levels = 1.0, 0.0, None
    else:
        unit = 1.0
        vals = image
        hi = float(np.iinfo(image.dtype).max)
        quant, levels = 1.0, int(hi) + 1  # a grey level: a defect is at least 6 of them out
    vals = vals.reshape(vals.shape[0], vals.shape[1], -1)
    # only the top clips a defect's neighbourhood; a dark frame sits at 0 with its noise cut
    # there, and leaving out every pixel next to a 0 would leave no noise to measure
    clipped = None if image.dtype.kind == "f" else (vals == hi)
    # the noise on the estimator's own (rescaled, float32-safe) values, in the frame's units
    est = image.reshape(image.shape[0], image.shape[1], -1)
    noise = [noise_sigma(np.ascontiguousarray(est[..., c], np.float32) / np.float32(hi),
                         None if clipped is None else clipped[..., c], levels) * hi * unit
             for c in range(vals.shape[2])]
    return vals, quant, noise


def _statistics(stack: list, c: int, H: int, W: int) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of channel ``c``: the median over frames of the residual (how far it lies
    outside its eight neighbours' middle pair) and of the pixel minus its neighbours'
    median (whose spread gives the scale), computed in strips of rows."""
    n = len(stack)
    m = np.empty((H, W))
    plain = np.empty((H, W))
    cols = _reflect(np.arange(-1, W + 1), W)
    rows_per = max(1, _STRIP_ELEMENTS // (8 * n * (W + 2)))
    for y0 in range(0, H, rows_per):
        y1 = min(H, y0 + rows_per)
        rows = _reflect(np.arange(y0 - 1, y1 + 1), H)
        blk = np.stack([f[rows][:, cols, c] for f in stack]).astype(np.float64)  # (n, h + 2, W + 2)
        h = y1 - y0
        centre = blk[:, 1:h + 1, 1:W + 1]
        nb = np.stack([blk[:, 1 + dy:h + 1 + dy, 1 + dx:W + 1 + dx] for dy, dx in _OFFSETS], axis=1)
        nb.sort(axis=1)
        res = np.maximum(centre - nb[:, 4], 0) - np.maximum(nb[:, 3] - centre, 0)
        med = centre - 0.5 * (nb[:, 3] + nb[:, 4])
        m[y0:y1] = res[0] if n == 1 else np.median(res, axis=0)
        plain[y0:y1] = med[0] if n == 1 else np.median(med, axis=0)
    return m, plain


def _local_scale(a: np.ndarray) -> np.ndarray:
    """1.4826 x the median of ``a`` (an absolute median residual) over the
    :data:`DEFECT_NEIGHBOURHOOD` square about each pixel; on the frame's border rows and
    columns over that row or column alone (their neighbours are mirrored, fewer are
    distinct, and their residuals vary more than the inside's)."""
    k = DEFECT_NEIGHBOURHOOD
    local = 1.4826 * ndimage.median_filter(a, size=k, mode="reflect")
    H, W = a.shape
    for sl in ((0, slice(None)), (H - 1, slice(None)), (slice(None), 0), (slice(None), W - 1)):
        edge = 1.4826 * ndimage.median_filter(a[sl], size=k, mode="reflect")
        local[sl] = np.maximum(local[sl], edge)
    return local


def find_defects(frames, *, threshold: float = DEFECT_THRESHOLD) -> DefectMap:
    """Find a camera's hot, dead and stuck pixels from several of its frames.

    Parameters
    ----------
    frames : sequence or iterable of numpy.ndarray
        Frames of one camera, all of one shape: ``(H, W)`` grey or ``(H, W, 3|4)`` colour, any
        dtype :func:`blurlib.blur_map` reads (or an ``(N, H, W)`` stack). Best are frames in
        which the scene moves (an approach, a walk with the camera: 10-50 frames) or dark
        frames (the lens capped), where one frame is enough.
        In a still scene its sharp points stay too and may be taken for defects.
    threshold : float, optional
        In robust standard deviations of the median residual (:data:`DEFECT_THRESHOLD`).

    Returns
    -------
    DefectMap
        The mask, the median residual, its scale and the threshold.

    Raises
    ------
    TypeError, ValueError
        ``frames`` not a sequence of images, empty, or of different shapes; a frame that is
        not an image; a ``threshold`` that is not a positive finite number. The message
        names it.

    Notes
    -----
    The frames are kept in memory as given (one byte per pixel and channel for uint8), and
    the statistics are taken in strips of rows. A pixel stuck at about the scene's own grey
    level (a mid-grey in a mid-grey texture) barely differs from its neighbours and may not
    be found; it also barely changes a reading.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> dark = [np.clip(rng.normal(8, 1, (60, 80)), 0, 255).astype(np.uint8) for _ in range(3)]
    >>> for d in dark:
    ...     d[10, 20] = 200          # a hot pixel
    >>> find_defects(dark).count
    1
    """
    if isinstance(threshold, (bool, np.bool_)) or not isinstance(threshold, (int, float, np.integer, np.floating)):
        raise TypeError(f"threshold must be a positive finite number (robust standard deviations), "
                        f"got {threshold!r}")
    try:
        finite = math.isfinite(float(threshold))
    except OverflowError:
        finite = False
    if not (finite and threshold > 0):
        raise ValueError(f"threshold must be a positive finite number (robust standard deviations), "
                         f"got {threshold!r}")
    keep_as_given = isinstance(frames, (list, tuple, np.ndarray))
    it = frame_sequence(frames, "pass [image]", "defects")
    stack, shape, quant, noises = [], None, 0.0, []
    for i, frame in enumerate(it):
        vals, q, noise = _planes(frame, i)
        if shape is None:
            shape = vals.shape
        elif vals.shape != shape:
            raise ValueError(f"frames must all have one shape: frames[0] is {shape[0]} x {shape[1]}"
                             f"{' x %d' % shape[2] if shape[2] > 1 else ''}, frames[{i}] is "
                             f"{vals.shape[0]} x {vals.shape[1]}{' x %d' % vals.shape[2] if vals.shape[2] > 1 else ''}")
        # an iterator (a camera loop) may refill one buffer: keep a copy of each frame
        stack.append(vals if keep_as_given else vals.copy())
        quant = max(quant, q)
        noises.append(noise)
    if shape is None:
        raise ValueError("frames is empty: find_defects needs at least one frame")
    n = len(stack)
    H, W, C = shape
    mask = np.zeros((H, W), bool)
    best = np.full((H, W), -1.0)
    residual = np.zeros((H, W))
    scale_out = np.zeros((H, W))
    for c in range(C):
        m, plain = _statistics(stack, c, H, W)
        a = np.abs(m)
        local = _local_scale(np.abs(plain))
        noise = float(np.median([nz[c] for nz in noises]))
        # the noise's own residual; a noiseless float frame: no zero scale either
        floor = max(quant, NOISE_RESIDUAL * noise, 1e-6 * float(a.max()), 1e-30)
        scale = np.maximum(local, floor)
        limit = float(threshold) * scale
        mask |= a > limit
        z = a / scale
        take = z > best
        best = np.where(take, z, best)
        residual = np.where(take, m, residual)
        scale_out = np.where(take, scale, scale_out)
    return DefectMap(mask, residual, scale_out, float(threshold), n)


def check_defects(defects) -> np.ndarray:
    """``defects`` (a DefectMap or a 2-D bool/integer mask) as a bool ``(H, W)`` mask, or a
    TypeError/ValueError naming it (a sequence's estimators check it once, at construction)."""
    mask = defects.mask if isinstance(defects, DefectMap) else defects
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"defects must be a DefectMap or a 2-D bool array (True at a defective pixel), "
                        f"got {type(defects).__name__}")
    if mask.dtype != bool and mask.dtype.kind not in "ui":
        raise TypeError(f"defects must be a bool (or integer, nonzero = defective) mask, got dtype {mask.dtype}")
    if mask.ndim != 2:
        raise ValueError(f"defects must be a 2-D (H, W) mask, got shape {mask.shape}")
    mask = mask.astype(bool, copy=False)
    if mask.size and mask.all():
        raise ValueError(f"defects covers every pixel of its {mask.shape[0]} x {mask.shape[1]} mask: "
                         "nothing to repair them from (a mask image must be 0 where the pixels are good)")
    return mask


def _check_mask(defects, shape) -> np.ndarray:
    """:func:`check_defects`, and the mask's shape the image's ``(H, W)``."""
    mask = check_defects(defects)
    if tuple(mask.shape) != tuple(shape):
        raise ValueError(f"defects must be a mask of the image's shape {shape[0]} x {shape[1]}, "
                         f"got shape {mask.shape}")
    return mask


def repair_defects(image, defects) -> np.ndarray:
    """The image with each defective pixel replaced by the median of its good neighbours.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey or ``(H, W, 3|4)`` colour, any dtype :func:`blurlib.blur_map` reads.
    defects : DefectMap or numpy.ndarray
        From :func:`find_defects`, or a bool ``(H, W)`` mask (an integer mask counts nonzero
        as defective, as a mask PNG reads).

    Returns
    -------
    numpy.ndarray
        A copy in the image's dtype (integers rounded); only the defective pixels differ.
        Each takes, per channel, the median of its eight neighbours that are not defective
        (mirrored at the border); a pixel whose neighbours all are (a cluster) is filled
        from the cluster's edge inwards. The image itself is not changed.

    Raises
    ------
    TypeError, ValueError
        An image :func:`blurlib.blur_map` would refuse (the same message); a mask that is
        not bool or integer, of another shape than the image, or covering every pixel.
    """
    estimator_input(image)  # the estimator's own checks and messages (a list, a masked array)
    img = np.asarray(image)
    mask = _check_mask(defects, img.shape[:2])
    out = img.copy()
    if not mask.any():
        return out
    H, W = img.shape[:2]
    flat = out.reshape(H, W, -1)
    good = ~mask
    todo = mask.copy()
    dy = np.array([d for d, _ in _OFFSETS])
    dx = np.array([d for _, d in _OFFSETS])
    while todo.any():
        ys, xs = np.nonzero(todo)
        yy, xx = _reflect(ys[:, None] + dy, H), _reflect(xs[:, None] + dx, W)
        ok = good[yy, xx]  # (k, 8)
        ready = ok.any(axis=1)  # a cluster's inside waits for its edge
        ys, xs, yy, xx, ok = ys[ready], xs[ready], yy[ready], xx[ready], ok[ready]
        nb = flat[yy, xx].astype(np.float64)  # (k, 8, C): only the defects' neighbours
        nb[~ok] = np.inf  # sorted last: the good ones are the first g
        nb.sort(axis=1)
        g = ok.sum(axis=1)
        rows = np.arange(g.size)
        fill = 0.5 * (nb[rows, (g - 1) // 2] + nb[rows, g // 2])  # their median (k, C)
        if img.dtype.kind in "ui":
            info = np.iinfo(img.dtype)
            fill = np.clip(np.rint(fill), info.min, info.max)
        flat[ys, xs] = fill.astype(img.dtype)
        good[ys, xs] = True
        todo[ys, xs] = False
    return out
