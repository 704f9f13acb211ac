"""Stage 0 of the estimator, before the luminance: a camera's hot, dead and stuck pixels.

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
capped), so it is found from several frames:

1. **Residual.** In each frame, every pixel's luminance minus the median of its eight
   neighbours (edge pixels take the border's), in the input's grey levels.
2. **Across frames.** The per-pixel median of the residuals over the frames: the scene's
   own fine structure moves and averages out; a defect keeps its sign and size.
3. **Threshold.** A pixel is a defect where that median exceeds :data:`DEFECT_THRESHOLD`
   local robust standard deviations: 1.4826 x the median of the absolute median residual
   over the :data:`DEFECT_NEIGHBOURHOOD` px square around it, and at least the residual's
   std for the frames' noise alone (:data:`NOISE_RESIDUAL` x the noise std that
   :func:`blurlib.estimate.noise_sigma` measures, their median over the frames). The scale
   is local because a scene's residuals are: small on a wall, large in foliage, and one
   frame-wide scale takes a textured region's ordinary pixels for defects; the noise floor
   keeps a quantised dark frame (most residuals exactly 0) from a zero scale.

:func:`repair_defects` replaces each defect by the median of its non-defect neighbours, per
colour channel, in the frame's own dtype: the frame the estimator then reads has no isolated
outlier and no false clipped pixel. Nothing else in the frame changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._images import estimator_input

__all__ = ["DEFECT_THRESHOLD", "DEFECT_NEIGHBOURHOOD", "NOISE_RESIDUAL", "DefectMap", "find_defects",
           "repair_defects"]

#: A pixel is a defect where the median over frames of its residual (its luminance minus the
#: median of its eight neighbours) exceeds this many local robust standard deviations of
#: that median. At 6 a Gaussian residual gives a false defect on about 2 pixels in a
#: billion; the scene's sharp points (heavier tailed) are what the median over moving
#: frames removes.
DEFECT_THRESHOLD = 6.0
#: Side (px) of the square over which the residual's local robust std is taken.
DEFECT_NEIGHBOURHOOD = 9
#: The std of a pixel minus the median of its eight neighbours, for white noise of std 1
#: (1.09 measured on 10^6 pixels; 1.16 for noise of std 1 rounded to integers).
NOISE_RESIDUAL = 1.1

_RING = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], bool)
_OFFSETS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


@dataclass(frozen=True)
class DefectMap:
    """A camera's defective pixels, as :func:`find_defects` found them.

    Attributes
    ----------
    mask : numpy.ndarray
        ``(H, W)`` bool: True at a defective pixel.
    residual : numpy.ndarray
        ``(H, W)`` float32: the median over the frames of each pixel's luminance minus the
        median of its eight neighbours, in the input's grey levels (0-255 for uint8 frames;
        a float frame's own units). Hot pixels are positive, dead ones negative.
    scale : numpy.ndarray
        ``(H, W)`` float32: the local robust standard deviation of ``residual`` (grey
        levels), which ``threshold`` multiplies.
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


def _grey(frame, i: int) -> tuple[np.ndarray, float, float]:
    """A frame's luminance in its own grey levels (float32), its quantisation step's std and
    its noise std (grey levels)."""
    from .luminance import _image_noise, as_luminance

    try:
        image = estimator_input(frame)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"frames[{i}]: {exc}") from None
    if image.ndim not in (2, 3):
        raise ValueError(f"frames[{i}] must be an (H, W) or (H, W, 3|4) image, got shape {image.shape}")
    lum, clipped = as_luminance(image)
    if min(lum.shape) < 3:
        raise ValueError(f"frames must be at least 3 x 3 px, got {lum.shape[0]} x {lum.shape[1]}")
    noise = _image_noise(image, lum, clipped)
    if image.dtype.kind in "ui":
        hi = float(np.iinfo(image.dtype).max)
        return lum * np.float32(hi), 1.0 / math.sqrt(12.0), noise * hi
    return lum, 0.0, noise


def find_defects(frames, *, threshold: float = DEFECT_THRESHOLD) -> DefectMap:
    """Find a camera's hot, dead and stuck pixels from several of its frames.

    Parameters
    ----------
    frames : sequence or iterable of numpy.ndarray
        Frames of one camera, all of one shape: ``(H, W)`` grey or ``(H, W, 3|4)`` colour, any
        dtype :func:`blurlib.blur_map` reads. Best are frames in which the scene moves (an
        approach, a walk with the camera: 10-50 frames) or dark frames (the lens capped),
        where one frame is enough. In a still scene its sharp points stay too and may be
        taken for defects.
    threshold : float, optional
        In robust standard deviations of the median residual (:data:`DEFECT_THRESHOLD`).

    Returns
    -------
    DefectMap
        The mask, the median residual, its scale and the threshold.

    Raises
    ------
    TypeError, ValueError
        No frame, frames of different shapes, a frame that is not an image, or a
        ``threshold`` that is not a positive finite number; the message names it.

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
    if isinstance(threshold, (bool, np.bool_)) or not isinstance(threshold, (int, float, np.integer, np.floating)) \
            or not (math.isfinite(float(threshold)) and threshold > 0):
        raise ValueError(f"threshold must be a positive finite number (robust standard deviations), "
                         f"got {threshold!r}")
    if isinstance(frames, np.ndarray) and (frames.ndim == 2 or (frames.ndim == 3 and frames.shape[2] in (3, 4))):
        raise TypeError(f"frames must be a sequence of frames (a list of images, or an (N, H, W) stack), "
                        f"got one image of shape {frames.shape}: pass [image]")
    residuals, shape, quant, noises = [], None, 0.0, []
    for i, frame in enumerate(frames):
        lum, q, noise = _grey(frame, i)
        if shape is None:
            shape = lum.shape
        elif lum.shape != shape:
            raise ValueError(f"frames must all have one shape: frames[0] is {shape[0]} x {shape[1]}, "
                             f"frames[{i}] is {lum.shape[0]} x {lum.shape[1]}")
        quant = max(quant, q)
        noises.append(noise)
        med = ndimage.median_filter(lum, footprint=_RING, mode="nearest")
        residuals.append((lum - med).astype(np.float32))
    if shape is None:
        raise ValueError("frames is empty: find_defects needs at least one frame")
    stack = np.stack(residuals)
    m = np.median(stack, axis=0).astype(np.float32) if len(residuals) > 1 else residuals[0]
    a = np.abs(m)
    local = 1.4826 * ndimage.median_filter(a, size=DEFECT_NEIGHBOURHOOD, mode="reflect")
    # the noise's own residual; a noiseless float frame: no zero scale either
    floor = max(quant, NOISE_RESIDUAL * float(np.median(noises)), 1e-12 * float(a.max()))
    scale = np.maximum(local, np.float32(floor)).astype(np.float32)
    mask = a > float(threshold) * scale
    return DefectMap(mask, m, scale, float(threshold), len(residuals))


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
    return mask.astype(bool, copy=False)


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
        ``(H, W)`` grey or ``(H, W, C)`` colour, any dtype :func:`blurlib.blur_map` reads.
    defects : DefectMap or numpy.ndarray
        From :func:`find_defects`, or a bool ``(H, W)`` mask (an integer mask counts nonzero
        as defective, as a mask PNG reads).

    Returns
    -------
    numpy.ndarray
        A copy in the image's dtype (integers rounded); only the defective pixels differ.
        Each takes, per channel, the median of its eight neighbours that are not defective;
        a pixel whose neighbours all are (a cluster) is filled from the cluster's edge
        inwards. The image itself is not changed.

    Raises
    ------
    TypeError, ValueError
        A mask that is not bool or integer, of another shape than the image, or covering
        every pixel; the message names it.
    """
    img = np.asarray(image)
    if img.ndim not in (2, 3):
        raise ValueError(f"image must be (H, W) or (H, W, C), got shape {img.shape}")
    mask = _check_mask(defects, img.shape[:2])
    out = img.copy()
    todo = mask.copy()
    if not todo.any():
        return out
    if todo.all():
        raise ValueError(f"defects covers every pixel of the {img.shape[0]} x {img.shape[1]} image: "
                         "nothing to repair it from")
    H, W = img.shape[:2]
    vals = out.reshape(H, W, -1).astype(np.float64)
    good = ~todo
    while todo.any():
        ys, xs = np.nonzero(todo)
        nb = np.empty((ys.size, 8, vals.shape[2]))
        ok = np.empty((ys.size, 8), bool)
        for k, (dy, dx) in enumerate(_OFFSETS):
            yy, xx = ys + dy, xs + dx
            inside = (yy >= 0) & (yy < H) & (xx >= 0) & (xx < W)
            yy, xx = np.clip(yy, 0, H - 1), np.clip(xx, 0, W - 1)
            ok[:, k] = inside & good[yy, xx]
            nb[:, k] = vals[yy, xx]
        ready = ok.any(axis=1)  # a cluster's inside waits for its edge
        nb[~ok] = np.nan
        fill = np.nanmedian(nb[ready], axis=1)
        vals[ys[ready], xs[ready]] = fill
        good[ys[ready], xs[ready]] = True
        todo[ys[ready], xs[ready]] = False
    if img.dtype.kind in "ui":
        info = np.iinfo(img.dtype)
        vals = np.clip(np.rint(vals), info.min, info.max)
    res = vals.astype(img.dtype).reshape(img.shape)
    out[mask] = res[mask]
    return out
