"""The estimator's result: :class:`BlurMap`, :class:`BlockStatus`, :class:`WindowStats`, windows.

Part of :mod:`blurlib.estimate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["BlockStatus", "BlurMap", "WindowStats", "central_window"]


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
    LINE = 2  #: bars, thin lines: an opposite edge on one side (:mod:`blurlib.estimate.lines.model`)
    GRATING = 3  #: gratings: opposite edges at equal spacing on both sides (same module)
    TEXTURE = 4  #: texture: gradient energy at three scales (:mod:`blurlib.estimate.texture.model`)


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
    """Per-block blur estimates of an image (moment-matched sigma of a PSF model, px).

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
    psf : str
        Name of the PSF model the edges were inverted for; ``sigma`` is that PSF's
        moment-matched sigma (docs/psf-models.md).
    misfit : numpy.ndarray or None
        ``(n_rows, n_cols)``: how far the levels that measured a block disagree, the
        blending-weighted std of their log sigma (0.05 ~ 5 %); NaN where fewer than two
        levels took part. Small where the PSF model fits the image (see
        :func:`blurlib.estimate.psf_fit`).
    model : numpy.ndarray or None
        ``(n_rows, n_cols)`` int8 array of :class:`BlockModel` codes: the edge model (step,
        line, grating) of the level that weighs most in each block's estimate (NONE where NaN).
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
    psf: str = "gaussian"
    misfit: np.ndarray | None = None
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


def _classify_blocks(w, blended, cnt, below, over, had_sat, had_unstable, had_ambiguous,
                     min_edge_pixels):
    """Per block (flat arrays): sigma, status, level and edge-pixel count of the map.

    ``w`` (levels x blocks) are the blending weights and ``blended`` the blended blur (px);
    a block with a positive weight is VALID, every other gets the reason it is NaN.
    """
    from . import _kernels as kn

    # block by block (_kernels.classify_blocks): VALID where a level weighs; else BELOW_RANGE
    # where the finest level's ratio says so; else, where a level has edge pixels,
    # BEYOND_RANGE if one is past its range, UNSTABLE if not; else (no level has edge pixels)
    # SATURATED, UNSTABLE or AMBIGUOUS by the flags the edge pixels left, or NO_EDGE
    codes = np.array([BlockStatus.VALID, BlockStatus.NO_EDGE, BlockStatus.BEYOND_RANGE, BlockStatus.SATURATED,
                      BlockStatus.UNSTABLE, BlockStatus.BELOW_RANGE, BlockStatus.AMBIGUOUS], np.int8)
    sigma, status, level, n_edge = kn.classify_blocks(
        np.ascontiguousarray(w, np.float64), np.ascontiguousarray(blended, np.float64),
        np.ascontiguousarray(cnt, np.int64), np.ascontiguousarray(below[0], np.bool_),
        np.ascontiguousarray(over, np.bool_), np.ascontiguousarray(had_sat, np.bool_),
        np.ascontiguousarray(had_unstable, np.bool_), np.ascontiguousarray(had_ambiguous, np.bool_),
        int(min_edge_pixels), codes)
    return sigma, status, level, n_edge


def _block_models(readings, w, status):
    """BlockModel of the level that weighs most in each valid block; AMBIGUOUS blocks whose
    line pixels were all finer than the tables reach become TOO_FINE (modifies ``status``)."""
    nb = status.size
    models = np.stack([rd.model if rd.model is not None else np.zeros(nb, np.int8) for rd in readings])
    jbest = np.argmax(w, axis=0)
    valid = status == BlockStatus.VALID
    out = np.where(valid, models[jbest, np.arange(nb)], BlockModel.NONE).astype(np.int8)
    fine = [rd.too_fine for rd in readings if rd.too_fine is not None]
    nofit = [rd.nofit for rd in readings if rd.nofit is not None]
    if fine:
        too_fine = np.any(fine, axis=0) & ~np.any(nofit, axis=0)
        status[(status == BlockStatus.AMBIGUOUS) & too_fine] = BlockStatus.TOO_FINE
    return out
