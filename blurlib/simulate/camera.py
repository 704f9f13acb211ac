"""Render what a :class:`~blurlib.simulate.optics.Camera` sees of a planar target facing it.

The paper's experiment is a camera focused at 1 m stepping towards a checkerboard on a wall.
This module makes those frames synthetically, with the thin-lens geometry of
:mod:`blurlib.simulate.optics` (docs/theory.md, "Thin lens and the circle of confusion"), a defocus point-spread function (PSF), the
area integration of each pixel and the sensor's shot and read noise.

Image formation, per frame (lengths in mm, image quantities in pixels):

1. **Geometry.** The target is a plane facing the camera at distance ``s`` with magnification
   ``m = f / (s - f)``. Pixel ``(u, v)`` (column, row; pixel centres at integer indices, the
   optical axis at the image centre ``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``) sees the target
   point ``X = (u - cx) p / m``, ``Y = (v - cy) p / m`` (pitch ``p``). ``X`` grows to the right
   and ``Y`` downwards, as in the delivered (already flipped) image.
2. **Pixel area.** Each pixel integrates the scene over its area: the image is a sampling of
   ``box * scene``. The checkerboard is integrated exactly (it is separable, and its 1-D
   antiderivatives are a clipped ramp and a triangle wave); a texture is sampled bilinearly on
   a ``supersample x supersample`` grid inside each pixel and averaged.
3. **Optics.** The reflectance image is convolved with the defocus PSF (a uniform disc of the
   thin-lens blur-circle diameter ``c``, or a Gaussian of ``sigma_d = k c / 2``) and the
   in-focus floor ``G(sigma0)``. Together with step 2 the image is a sampling of
   ``box * PSF * G(sigma0) * scene``: the pixel box is counted once, so an image-based
   estimator sees a per-axis blur variance ``sigma_psf**2 + sigma0**2 + 1/12`` px**2
   (:attr:`Frame.sigma_total_px`).
4. **Sensor.** Electrons ``= reflectance * exposure * full_well``, Poisson shot noise plus
   Gaussian read noise, then ``DN = electrons / full_well * 255`` rounded to ``uint8``.

Discretising the PSF. A kernel sampled at pixel centres is accurate only when it is wide
compared with a pixel: a small disc (``c`` below a few pixels) or the 0.4 px floor alone is
badly under-sampled, while box-integrating the kernel instead (the usual "anti-aliased" disc)
would count the pixel aperture twice. Two rules keep both the shape and the second moment:

* **a sub-pixel grid.** The scene is integrated over cells of ``1/n`` px, convolved with the
  kernel sampled on that grid, and the cells are averaged to pixels, so the result is a
  sampling of ``box * PSF_n * scene`` with the kernel ``PSF_n`` sampled every ``1/n`` px. The
  grid has at least 8 cells per sigma of the optics: ``n`` is the smallest power of two
  ``>= 8 / sigma``, at most 16 (checkerboard) or 4 (texture), 1 for sigma >= 8 px. The error
  of an edge profile falls as ``1/n**2``; against an independent 1-D computation it stays
  below 0.07 % of the step (0.1 DN) for every disc from 0 to 30 px on the checkerboard, and
  below 0.5 % for a texture at the in-focus floor (where the edge's second moment can be off
  by up to 4 %, depending on the edge's sub-pixel phase; under 1 % from a 5 px disc up).
* **moment matching.** The disc's weights are its cell-coverage fractions (anti-aliased edge),
  and the Gaussian that follows is sampled with its width tuned so that the discrete per-axis
  variance of the whole kernel equals the continuous one, ``(c/2)**2 / 4 + sigma0**2`` (disc)
  or ``sigma_d**2 + sigma0**2`` (Gaussian), exactly. (With ``sigma0 ~ 0`` the disc radius is
  shrunk instead, by the ~``1/(12 n**2)`` px**2 its anti-aliased edge adds.)

Speed. The checkerboard is a sum of two separable images, so it is blurred exactly by
splitting the 2-D kernel with an SVD into 1-D filters: a 640 x 480 frame takes a few
milliseconds whatever the blur (a 130 px disc for the 25 mm lens at 200 mm included); the
sensor noise costs more. A texture is convolved in 2-D with OpenCV's ``filter2D`` (a DFT for
large kernels). Either way the scene is rendered past the frame edge by the kernel radius, so
the frame border is what the camera would see: no reflected or replicated border value
reaches the returned image.

References
----------
.. [1] E. Hecht, *Optics*, 4th ed., Addison-Wesley, 2002, ch. 5 (thin lenses).
.. [2] A. P. Pentland, "A new sense for depth of field", IEEE TPAMI 9(4), 1987,
       doi:10.1109/TPAMI.1987.4767940 (defocus blur as a disc or a Gaussian).
.. [3] W. F. Sheppard, "On the calculation of the most probable values of frequency
       constants", Proc. London Math. Soc. s1-29, 1898, doi:10.1112/plms/s1-29.1.353
       (a box of width 1 adds 1/12 to a variance).
.. [4] EMVA Standard 1288, release 4.0, 2021 (photon-transfer noise model of a camera).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .._checks import _int
from .optics import Camera, blur_circle_px as _blur_circle_px, magnification as _magnification

__all__ = [
    "Checkerboard",
    "TextureTarget",
    "Frame",
    "render",
    "optical_image",
    "DEFAULT_BOARD_DOC",
    "PIXEL_BOX_VARIANCE",
]

#: The PSF is sampled on a grid of n cells per pixel per axis, n the smallest power of two
#: with n >= _CELLS_PER_SIGMA / sigma_opt, so the kernel spans >= 8 cells per sigma. The error
#: of a rendered edge profile falls as 1/n^2 (about 0.08 / n^2 of the step at the 0.4 px
#: floor, see ``tests/test_camera.py``).
_CELLS_PER_SIGMA = 8.0
#: Largest n for the separable (checkerboard) path, where fine grids cost almost nothing
#: (the 1-D filters grow with n, the 2-D work does not).
_MAX_CELLS_SEPARABLE = 16
#: Largest n for the general 2-D path (textures), where a grid of n^2 cells per pixel is
#: convolved in 2-D.
_MAX_CELLS_2D = 4
#: Largest accepted ``supersample``.
_MAX_SUPERSAMPLE = 16
#: Gaussian kernels are truncated at this many sigma (their discrete variance is matched).
_TRUNCATE = 4.5
#: Variance of the pixel box, 1/12 px^2 per axis.
PIXEL_BOX_VARIANCE = 1.0 / 12.0

DEFAULT_BOARD_DOC = """
Why 16 x 12 squares of 30 mm (a 480 x 360 mm printed poster). The field of view at range s is
W p (s - f) / f by H p (s - f) / f (7.4 um pixels, 640 x 480). At 1000 mm it is 185 x 139 mm
for the 25 mm lens, 587 x 440 mm for the 8 mm lens and 1096 x 822 mm for the 4.3 mm lens, so
the board fills the 25 mm frame over the whole approach, fills the 8 mm frame below about
820 mm and the 4.3 mm frame below about 440 mm, and shows the wall around it before that, as
in the paper's figure 2 (the 4.3 mm lens at the start of its sequence). A 30 mm square spans
104 px (25 mm lens), 33 px (8 mm) and 17 px (4.3 mm) at 1000 mm, always several times the blur
diameter (the 25 mm lens at 500 mm: 213 px squares, a 31 px disc), so the step-edge model of
the estimator holds. The default offset (1.37, 0.83) mm is deliberately not round: the centre
of the board would otherwise sit exactly on a pixel boundary at every range.
"""


# --- validation helpers ---------------------------------------------------------------------
def _real(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if math.isnan(v):
        raise ValueError(f"{name} must not be NaN, got {value!r}")
    return v


def _finite(name: str, value) -> float:
    v = _real(name, value)
    if math.isinf(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value) -> float:
    v = _finite(name, value)
    if not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _nonnegative(name: str, value) -> float:
    v = _finite(name, value)
    if v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _unit(name: str, value) -> float:
    v = _finite(name, value)
    if not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} must be a reflectance in [0, 1], got {value!r}")
    return v




# --- targets --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Checkerboard:
    """A printed checkerboard on a uniform wall, facing the camera.

    Parameters
    ----------
    square_mm : float
        Side of a square (mm). Default 30.
    n_cols, n_rows : int
        Squares across and down. Default 16 x 12 (a 480 x 360 mm poster); see Notes.
    dark, light : float
        Reflectances of the two kinds of square, in [0, 1]. Defaults 0.08 (black ink) and 0.85
        (white paper). The top-left square is dark.
    background : float
        Reflectance of the wall around the board, in [0, 1]. Default 0.45.
    offset_mm : tuple of float
        Position (X, Y) of the board centre relative to the optical axis (mm); X to the right,
        Y downwards. Default (1.37, 0.83): not round, so edges do not land on pixel boundaries.

    Notes
    -----
    The renderer integrates the board exactly over each pixel (or sub-pixel cell), so edges
    are exact at any sub-pixel position; :meth:`reflectance` evaluates it at points.
    """

    square_mm: float = 30.0
    n_cols: int = 16
    n_rows: int = 12
    dark: float = 0.08
    light: float = 0.85
    background: float = 0.45
    offset_mm: tuple[float, float] = (1.37, 0.83)

    def __post_init__(self):
        _positive("square_mm", self.square_mm)
        _int("n_cols", self.n_cols, 1)
        _int("n_rows", self.n_rows, 1)
        for name in ("dark", "light", "background"):
            _unit(name, getattr(self, name))
        off = self.offset_mm
        if not isinstance(off, (tuple, list, np.ndarray)) or len(off) != 2:
            raise TypeError(f"offset_mm must be a pair (X, Y) of numbers (mm), got {off!r}")
        object.__setattr__(
            self, "offset_mm", (_finite("offset_mm[0]", off[0]), _finite("offset_mm[1]", off[1]))
        )

    @property
    def width_mm(self) -> float:
        """Width of the board (mm)."""
        return self.n_cols * self.square_mm

    @property
    def height_mm(self) -> float:
        """Height of the board (mm)."""
        return self.n_rows * self.square_mm

    def _axis(self, coord_mm: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """Inside-indicator and square-parity sign (+1 / -1) along one axis."""
        n = self.n_cols if axis == 0 else self.n_rows
        start = self.offset_mm[axis] - 0.5 * n * self.square_mm
        k = np.floor((coord_mm - start) / self.square_mm)
        inside = ((k >= 0) & (k < n)).astype(np.float64)
        sign = 1.0 - 2.0 * np.mod(k, 2.0)
        return inside, inside * sign

    def reflectance(self, x_mm, y_mm) -> np.ndarray:
        """Reflectance at target points (X, Y) (mm, broadcast against each other)."""
        x_mm, y_mm = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
        bx, sx = self._axis(x_mm, 0)
        by, sy = self._axis(y_mm, 1)
        mid, half = 0.5 * (self.dark + self.light), 0.5 * (self.light - self.dark)
        return self.background + bx * by * (mid - self.background) - half * sx * sy

    def _antiderivatives(self, coord_mm: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """Antiderivatives (mm) of the inside-indicator and of the signed indicator."""
        n = self.n_cols if axis == 0 else self.n_rows
        sq = self.square_mm
        t = np.clip(coord_mm - (self.offset_mm[axis] - 0.5 * n * sq), 0.0, n * sq)
        k = np.minimum(np.floor(t / sq), n - 1)
        odd = np.mod(k, 2.0)
        return t, sq * odd + (1.0 - 2.0 * odd) * (t - k * sq)

    def _terms(self, edges_x: np.ndarray, edges_y: np.ndarray):
        """Exact cell means as ``(constant, [(coef, y_means, x_means), ...])``.

        The board is separable, ``bg + (mid - bg) Bx(X) By(Y) - half (Bx sx)(X) (By sy)(Y)``
        (B an inside-indicator, s the square-parity sign), so the mean of each term over a
        rectangular cell is a product of 1-D means, each a difference of antiderivatives (a
        clipped ramp and a triangle wave) at the cell edges.
        """

        def means(edges, axis):
            a_in, a_sg = self._antiderivatives(edges, axis)
            w = np.diff(edges)
            return np.diff(a_in) / w, np.diff(a_sg) / w

        bx, sx = means(edges_x, 0)
        by, sy = means(edges_y, 1)
        mid, half = 0.5 * (self.dark + self.light), 0.5 * (self.light - self.dark)
        return self.background, [(mid - self.background, by, bx), (-half, sy, sx)]

    def _cells(self, edges_x: np.ndarray, edges_y: np.ndarray) -> np.ndarray:
        """Exact mean reflectance of each cell of the grid with the given edges (mm)."""
        const, terms = self._terms(edges_x, edges_y)
        img = np.full((edges_y.size - 1, edges_x.size - 1), const)
        for coef, yv, xv in terms:
            img += np.outer(yv, coef * xv)
        return img


@dataclass(frozen=True, eq=False)
class TextureTarget:
    """Any grey texture printed at a physical width, centred on the optical axis.

    Parameters
    ----------
    image : array_like
        2-D texture: floats in [0, 1] (reflectance) or ``uint8`` (0-255 mapped to [0, 1]).
        Stored as a read-only float64 copy. Texel (row 0, column 0) is at the top left.
    width_mm : float
        Printed width (mm); the height is ``width_mm * rows / cols`` (square texels).
    background : float
        Reflectance of the wall outside the texture, in [0, 1]. Default 0.45.

    Notes
    -----
    The texture is sampled with bilinear interpolation (edge texels replicated up to the
    printed border) at each sub-sample; a texture much finer than the sub-sample spacing on
    the target aliases, so low-pass it first. Equality is identity (the field is an array).
    """

    image: np.ndarray
    width_mm: float
    background: float = 0.45

    def __post_init__(self):
        img = self.image
        if not isinstance(img, np.ndarray):
            if isinstance(img, (list, tuple)):
                img = np.asarray(img)
            else:
                raise TypeError(
                    f"image must be a 2-D array (floats in [0, 1] or uint8), got {type(img).__name__}"
                )
        if img.ndim != 2 or min(img.shape) < 1:
            raise ValueError(f"image must be a non-empty 2-D array, got shape {img.shape}")
        if img.dtype == np.uint8:
            arr = img.astype(np.float64) / 255.0
        elif img.dtype.kind in "fiu" and img.dtype != np.bool_:
            arr = img.astype(np.float64)
            if not np.all(np.isfinite(arr)):
                raise ValueError("image must hold finite reflectances in [0, 1], got NaN or inf")
            if arr.min() < 0 or arr.max() > 1:
                raise ValueError(
                    "image must hold reflectances in [0, 1] (or be uint8), got values in "
                    f"[{arr.min()!r}, {arr.max()!r}]"
                )
        else:
            raise TypeError(f"image must be a float or uint8 array, got dtype {img.dtype}")
        arr.setflags(write=False)
        object.__setattr__(self, "image", arr)
        _positive("width_mm", self.width_mm)
        _unit("background", self.background)

    @property
    def height_mm(self) -> float:
        """Printed height (mm)."""
        return self.width_mm * self.image.shape[0] / self.image.shape[1]

    def _weights(self, coord_mm: np.ndarray, axis: int):
        n = self.image.shape[1 - axis]
        size = self.width_mm if axis == 0 else self.height_mm
        inside = (np.abs(coord_mm) <= 0.5 * size).astype(np.float64)
        t = np.clip((coord_mm + 0.5 * size) / (size / n) - 0.5, 0.0, n - 1.0)
        i0 = np.minimum(np.floor(t).astype(np.intp), max(n - 2, 0))
        i1 = np.minimum(i0 + 1, n - 1)
        frac = t - i0
        return inside, i0, i1, frac

    def reflectance(self, x_mm, y_mm) -> np.ndarray:
        """Reflectance at target points (X, Y) (mm, broadcast against each other)."""
        x_mm, y_mm = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
        inx, j0, j1, fx = self._weights(x_mm, 0)
        iny, i0, i1, fy = self._weights(y_mm, 1)
        t = self.image
        val = (t[i0, j0] * (1 - fx) + t[i0, j1] * fx) * (1 - fy) + (
            t[i1, j0] * (1 - fx) + t[i1, j1] * fx
        ) * fy
        inside = inx * iny
        return self.background + inside * (val - self.background)

    def _cells(self, edges_x: np.ndarray, edges_y: np.ndarray, nsub: int) -> np.ndarray:
        # Bilinear interpolation on an axis-aligned grid is separable: interpolate along X for
        # every texel row, average the sub-samples of each cell, then the same along Y.
        x_mm, y_mm = _subsamples(edges_x, nsub), _subsamples(edges_y, nsub)
        t = (self.image - self.background).astype(np.float32)
        inx, j0, j1, fx = self._weights(x_mm, 0)
        rows = t[:, j0] * ((1 - fx) * inx).astype(np.float32)
        rows += t[:, j1] * (fx * inx).astype(np.float32)
        rows = _cell_mean(rows, nsub, axis=1)
        iny, i0, i1, fy = self._weights(y_mm, 1)
        img = rows[i0]
        img *= ((1 - fy) * iny).astype(np.float32)[:, None]
        img += rows[i1] * (fy * iny).astype(np.float32)[:, None]
        img = _cell_mean(img, nsub, axis=0)
        img += np.float32(self.background)
        return img


def _subsamples(edges: np.ndarray, nsub: int) -> np.ndarray:
    """Centres of ``nsub`` equal sub-intervals of each cell between consecutive ``edges``."""
    frac = (np.arange(nsub) + 0.5) / nsub
    return (edges[:-1, None] + np.diff(edges)[:, None] * frac[None, :]).ravel()


def _cell_mean(a: np.ndarray, nsub: int, axis: int = 0) -> np.ndarray:
    """Mean over consecutive groups of ``nsub`` samples along ``axis``."""
    if nsub == 1:
        return a
    shape = list(a.shape)
    shape[axis : axis + 1] = [shape[axis] // nsub, nsub]
    return a.reshape(shape).mean(axis=axis + 1)


# --- the frame ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Frame:
    """One rendered frame and the ground truth it was made with.

    Attributes
    ----------
    image : numpy.ndarray
        The 8-bit grey image, ``uint8``, shape (H, W).
    distance_mm : float
        Target distance s from the lens (mm).
    focus_mm : float
        Focus distance s_f of the camera (mm).
    blur_circle_px : float
        Blur-circle diameter c used for the render (px): the thin-lens value at the target, or
        the caller's override.
    sigma_px : float
        Gaussian-equivalent sigma of the optics, ``sqrt(sigma_d**2 + sigma0**2)`` with
        ``sigma_d = psf_factor * c / 2`` (px); equal to ``optics.blur_sigma_px`` without
        overrides. (For ``psf="disc"`` the rendered disc's own per-axis standard deviation
        is ``c / 4``, which equals ``sigma_d`` for the default ``psf_factor = 0.5``.)
    sigma_total_px : float
        ``sqrt(sigma_px**2 + 1/12)`` (px): the blur an image-based estimator can measure,
        including the pixel's area integration.
    psf : str
        ``"disc"`` or ``"gaussian"``.
    seed : int or None
        The integer seed of the noise, or None (no seed, or a Generator was passed).
    magnification : float
        Lateral magnification m = f / (s - f).
    noise : bool
        Whether sensor noise was added.
    """

    image: np.ndarray
    distance_mm: float
    focus_mm: float
    blur_circle_px: float
    sigma_px: float
    sigma_total_px: float
    psf: str
    seed: int | None
    magnification: float
    noise: bool = True

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the image (px)."""
        return self.image.shape


# --- PSF kernels ----------------------------------------------------------------------------
@dataclass(frozen=True)
class _Kernel:
    """A discrete PSF on a grid of ``step`` px: an optional 2-D disc, then a separable 1-D."""

    step: float
    disc: np.ndarray | None = field(default=None, repr=False)
    gauss: np.ndarray | None = field(default=None, repr=False)

    @property
    def radius_cells(self) -> int:
        r = 0
        if self.disc is not None:
            r += self.disc.shape[0] // 2
        if self.gauss is not None:
            r += self.gauss.shape[0] // 2
        return r

    def full_2d(self) -> np.ndarray | None:
        """The disc convolved with the separable Gaussian as one 2-D kernel (None if no disc)."""
        if self.disc is None:
            return None
        if self.gauss is None:
            return self.disc
        n = self.gauss.size // 2
        d = np.pad(self.disc, n)
        return cv2.sepFilter2D(d, -1, self.gauss, self.gauss, borderType=cv2.BORDER_CONSTANT)

    def variance_px2(self) -> float:
        """Per-axis variance of the whole discrete kernel (px^2)."""
        v = 0.0
        if self.disc is not None:
            v += _disc_variance(self.disc)
        if self.gauss is not None:
            n = np.arange(self.gauss.size) - self.gauss.size // 2
            v += float(np.sum(self.gauss * n * n))
        return v * self.step**2


def _disc_weights(radius_cells: float) -> np.ndarray:
    """Uniform disc of radius ``radius_cells`` with coverage-fraction (anti-aliased) edges."""
    n = int(math.ceil(radius_cells + 0.5)) - 1  # cells with coverage > 0: |x| < r + 1/2
    x = np.arange(-n, n + 1, dtype=np.float64)
    d = np.hypot(x[:, None], x[None, :])
    w = np.clip(radius_cells - d + 0.5, 0.0, 1.0)
    w /= w.sum()
    return w


def _disc_variance(w: np.ndarray) -> float:
    """Per-axis variance (cells^2) of a centred, normalised 2-D kernel."""
    x = np.arange(w.shape[1]) - w.shape[1] // 2
    return float(np.sum(w.sum(axis=0) * x * x))


def _gauss_1d(var_cells: float) -> np.ndarray:
    """Sampled, truncated, normalised Gaussian whose *discrete* variance is ``var_cells``."""

    def make(s: float) -> np.ndarray:
        n = int(math.ceil(_TRUNCATE * s)) + 1
        x = np.arange(-n, n + 1, dtype=np.float64)
        g = np.exp(-0.5 * (x / s) ** 2)
        return g / g.sum()

    def var(g: np.ndarray) -> float:
        x = np.arange(g.size) - g.size // 2
        return float(np.sum(g * x * x))

    lo, hi = 1e-3, math.sqrt(var_cells) + 1.0
    if var_cells > 4.0:  # well sampled: start from s = sqrt(v), bracket tightly
        lo, hi = 0.99 * math.sqrt(var_cells), 1.01 * math.sqrt(var_cells)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if var(make(mid)) < var_cells:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-14 * hi:
            break
    return make(0.5 * (lo + hi))


def _design_kernel(psf: str, c_px: float, sigma_d_px: float, sigma0_px: float, step: float):
    """Moment-matched discrete PSF on a grid of ``step`` px (see the module notes)."""
    if psf == "gaussian":
        var = (sigma_d_px**2 + sigma0_px**2) / step**2
        return _Kernel(step, None, _gauss_1d(var) if var > 1e-12 else None)
    # disc of diameter c, then G(sigma0); variances in cells^2
    target_disc = (0.5 * c_px / step) ** 2 / 4.0
    target = target_disc + (sigma0_px / step) ** 2
    r = 0.5 * c_px / step
    disc = _disc_weights(r)
    resid = target - _disc_variance(disc)
    if resid < 0:
        # The anti-aliased edge adds ~step^2/12 more than sigma0^2 can absorb (sigma0 ~ 0):
        # shrink the radius until the disc alone carries the target variance.
        lo, hi = 0.0, r
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            if _disc_variance(_disc_weights(mid)) < target:
                lo = mid
            else:
                hi = mid
        disc, resid = _disc_weights(0.5 * (lo + hi)), 0.0
    if disc.shape[0] == 1:
        disc = None
    return _Kernel(step, disc, _gauss_1d(resid) if resid > 1e-12 else None)


# --- rendering ------------------------------------------------------------------------------
def _blur_params(camera, distance_mm, psf, sigma_px, blur_circle_px):
    if sigma_px is not None and blur_circle_px is not None:
        raise ValueError(
            f"give at most one of sigma_px and blur_circle_px, got sigma_px={sigma_px!r} and "
            f"blur_circle_px={blur_circle_px!r}"
        )
    k = camera.psf_factor
    if sigma_px is not None:
        sd = _nonnegative("sigma_px", sigma_px)
        c = 2.0 * sd / k
    elif blur_circle_px is not None:
        c = _nonnegative("blur_circle_px", blur_circle_px)
        sd = k * 0.5 * c
    else:
        c = float(_blur_circle_px(camera, distance_mm))
        sd = k * 0.5 * c
    return c, sd


def _check_common(camera, target, distance_mm, psf, supersample):
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a blurlib.simulate.optics.Camera, got {type(camera).__name__}")
    if not isinstance(target, (Checkerboard, TextureTarget)):
        raise TypeError(
            f"target must be a Checkerboard or a TextureTarget, got {type(target).__name__}"
        )
    s = _real("distance_mm", distance_mm)
    f = camera.lens.focal_length_mm
    if not (math.isfinite(s) and s > f):
        raise ValueError(
            f"distance_mm must be finite and greater than the focal length {f} mm, got {distance_mm!r}"
        )
    if not isinstance(psf, str):
        raise TypeError(f"psf must be 'disc' or 'gaussian', got {psf!r}")
    if psf not in ("disc", "gaussian"):
        raise ValueError(f"psf must be 'disc' or 'gaussian', got {psf!r}")
    q = _int("supersample", supersample, 1)
    if q > _MAX_SUPERSAMPLE:
        raise ValueError(f"supersample must be between 1 and {_MAX_SUPERSAMPLE}, got {supersample!r}")
    return s, q


def _grid_cells(sigma_opt: float, cap: int) -> int:
    """PSF grid cells per pixel per axis: a power of two >= 8 / sigma_opt, within [1, cap]."""
    if sigma_opt <= 0:
        return 1  # no blur at all: the kernel is a delta on any grid
    n = 2 ** max(0, math.ceil(math.log2(_CELLS_PER_SIGMA / sigma_opt)))
    return int(min(n, cap))


def _optical(camera, target, s, psf, q, c, sd, *, cells=None, separable=None):
    """Noiseless blurred reflectance image (float64, H x W) and the magnification.

    ``cells`` (grid cells per pixel) and ``separable`` (the SVD path for the checkerboard)
    override the automatic choices; the tests use them to compare the two paths.
    """
    if separable is None:
        separable = isinstance(target, Checkerboard)
    if separable and not isinstance(target, Checkerboard):
        raise ValueError("the separable path needs a Checkerboard target")
    sigma_opt = math.sqrt(sd**2 + camera.sigma0_px**2)
    if cells is None:
        cells = _grid_cells(sigma_opt, _MAX_CELLS_SEPARABLE if separable else _MAX_CELLS_2D)
    kern = _design_kernel(psf, c, sd, camera.sigma0_px, 1.0 / cells)
    rk = kern.radius_cells
    margin = -(-rk // cells)  # px rendered beyond each frame edge
    W, H = camera.width_px, camera.height_px
    m = float(_magnification(camera.lens, s))
    mm_per_px = camera.pixel_pitch_mm / m

    def edges(npx: int) -> np.ndarray:
        """Target coordinates (mm) of the grid-cell boundaries, frame plus margin."""
        u = np.arange(-margin * cells, (npx + margin) * cells + 1, dtype=np.float64)
        return (u / cells - 0.5 - 0.5 * (npx - 1)) * mm_per_px

    ex, ey = edges(W), edges(H)
    if separable:
        const, terms = target._terms(ex, ey) if isinstance(target, Checkerboard) else (0, [])
        return const + _blur_separable(terms, kern, cells, margin * cells - rk, H, W), m

    if isinstance(target, Checkerboard):
        img = target._cells(ex, ey)
    else:
        img = target._cells(ex, ey, -(-q // cells))
    img = img.astype(np.float32)
    k2 = kern.full_2d()
    if k2 is not None:
        img = cv2.filter2D(img, -1, k2.astype(np.float32), borderType=cv2.BORDER_REFLECT)
    elif kern.gauss is not None:
        g = kern.gauss.astype(np.float32)
        img = cv2.sepFilter2D(img, -1, g, g, borderType=cv2.BORDER_REFLECT)
    b = margin * cells
    img = img[b : img.shape[0] - b, b : img.shape[1] - b]
    if cells > 1:
        img = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
    return img.astype(np.float64), m


def _blur_separable(terms, kern: _Kernel, cells: int, skip: int, H: int, W: int) -> np.ndarray:
    """Blur a sum of separable images ``sum coef * outer(y, x)`` by a 2-D kernel, exactly.

    The kernel is split by SVD, ``K = sum_r s_r u_r v_r^T``, so each term needs only 1-D
    correlations (as matrix products over sliding windows) and one small matrix product:
    ``outer(y, x) (*) K = sum_r (y (*) s_r u_r) outer (x (*) v_r)``. The grid cells are then
    averaged to pixels along each axis. ``skip`` cells of the 'valid' output lie outside the
    frame on each side.
    """
    k2 = kern.full_2d()
    if k2 is None:
        g = kern.gauss if kern.gauss is not None else np.ones(1)
        ky, kx = g[:, None], g[:, None]
    else:
        u, sv, vt = np.linalg.svd(k2)
        keep = max(1, int(np.sum(sv > sv[0] * 1e-12)))
        ky, kx = u[:, :keep] * sv[:keep], vt[:keep].T

    def axis(v: np.ndarray, k: np.ndarray, npx: int) -> np.ndarray:
        out = np.lib.stride_tricks.sliding_window_view(v, k.shape[0]) @ k
        out = out[skip : skip + npx * cells]
        return out.reshape(npx, cells, -1).mean(axis=1)

    img = np.zeros((H, W))
    for coef, yv, xv in terms:
        img += (coef * axis(yv, ky, H)) @ axis(xv, kx, W).T
    return img


def optical_image(
    camera: Camera,
    target,
    distance_mm: float,
    *,
    psf: str = "disc",
    supersample: int = 4,
    sigma_px: float | None = None,
    blur_circle_px: float | None = None,
) -> np.ndarray:
    """The noiseless, blurred reflectance image a camera forms of a target (float, H x W).

    This is :func:`render` before the sensor: ``box * PSF * G(sigma0) * scene`` sampled at the
    pixel centres, in reflectance units (0-1). Parameters are those of :func:`render`.

    Returns
    -------
    numpy.ndarray
        float64, shape (camera.height_px, camera.width_px), reflectance.
    """
    s, q = _check_common(camera, target, distance_mm, psf, supersample)
    c, sd = _blur_params(camera, s, psf, sigma_px, blur_circle_px)
    return _optical(camera, target, s, psf, q, c, sd)[0]


def _rng(seed):
    if isinstance(seed, np.random.Generator):
        return seed, None
    if seed is None:
        return np.random.default_rng(), None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(
            f"seed must be an int, None or a numpy.random.Generator, got {seed!r} "
            f"({type(seed).__name__})"
        )
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(int(seed)), int(seed)


def render(
    camera: Camera,
    target,
    distance_mm: float,
    *,
    psf: str = "disc",
    seed=None,
    noise: bool = True,
    supersample: int = 4,
    sigma_px: float | None = None,
    blur_circle_px: float | None = None,
) -> Frame:
    """Render the 8-bit frame a camera takes of a planar target at ``distance_mm``.

    Parameters
    ----------
    camera : Camera
        Lens, focus distance, pixel pitch, sensor size, PSF factor k, floor sigma0 and noise.
    target : Checkerboard or TextureTarget
        The plane facing the camera, centred on the optical axis.
    distance_mm : float
        Distance s from the lens to the target (mm), finite and > f.
    psf : {"disc", "gaussian"}
        Defocus PSF: a uniform disc of the thin-lens blur-circle diameter c (default; real
        defocus is close to a pillbox), or a Gaussian of sigma_d = psf_factor * c / 2 (the
        estimator's own model, for validation). The floor G(sigma0) follows either.
    seed : int, None or numpy.random.Generator
        Source of the sensor noise, through ``numpy.random.default_rng(seed)``; the same int
        gives a byte-identical frame. None draws fresh entropy (not reproducible).
    noise : bool
        Add photon shot noise and read noise (default). False gives the noiseless image,
        rounded to 8 bits, and draws nothing.
    supersample : int
        Sub-samples per pixel per axis for the pixel-area integration of a texture, 1-16.
        Default 4. Rounded up to a multiple of the sub-pixel PSF grid (module notes). The
        checkerboard is integrated exactly and ignores it.
    sigma_px, blur_circle_px : float, optional
        Overrides of the geometry's blur, for validation: the defocus Gaussian sigma_d (px) or
        the blur-circle diameter c (px), related by sigma_d = psf_factor * c / 2. At most one;
        the camera's sigma0 floor is still added (set ``Camera.sigma0_px = 0`` to remove it).
        The geometry (magnification) is unchanged.

    Returns
    -------
    Frame
        The ``uint8`` image and its ground truth (blur circle, sigmas, magnification).

    Notes
    -----
    Sensor model (EMVA 1288): electrons ``e = reflectance * exposure * full_well_e``; shot
    noise ``Poisson(e)`` plus read noise ``Normal(0, read_noise_e)``; ``DN = e / full_well_e *
    255`` rounded and clipped to 0-255. The noise std in DN is ``sqrt(e + read**2) * 255 /
    full_well_e`` (plus 1/12 DN^2 of rounding). The random draws are, in order, one Poisson
    and one normal array of the frame's shape.

    Examples
    --------
    >>> from blurlib.simulate.optics import paper_camera
    >>> fr = render(paper_camera("25mm"), Checkerboard(), 800.0, seed=1)
    >>> fr.image.shape, fr.image.dtype.name, round(fr.blur_circle_px, 2)
    ((480, 640), 'uint8', 7.73)
    """
    s, q = _check_common(camera, target, distance_mm, psf, supersample)
    if not isinstance(noise, (bool, np.bool_)):
        raise TypeError(f"noise must be a bool, got {noise!r}")
    c, sd = _blur_params(camera, s, psf, sigma_px, blur_circle_px)
    rng, seed_int = _rng(seed)  # validates the seed even when noise is off (nothing is drawn)
    refl, m = _optical(camera, target, s, psf, q, c, sd)

    scale = camera.exposure * 255.0
    if noise:
        electrons = np.maximum(refl, 0.0) * (camera.exposure * camera.full_well_e)
        e = rng.poisson(electrons).astype(np.float64)
        e += rng.normal(0.0, camera.read_noise_e, size=e.shape)
        dn = e * (255.0 / camera.full_well_e)
    else:
        dn = refl * scale
    image = np.clip(np.rint(dn), 0, 255).astype(np.uint8)
    sigma_opt = math.sqrt(sd**2 + camera.sigma0_px**2)
    return Frame(
        image=image,
        distance_mm=s,
        focus_mm=float(camera.focus_mm),
        blur_circle_px=c,
        sigma_px=sigma_opt,
        sigma_total_px=math.sqrt(sigma_opt**2 + PIXEL_BOX_VARIANCE),
        psf=psf,
        seed=seed_int,
        magnification=m,
        noise=bool(noise),
    )


Checkerboard.__doc__ += DEFAULT_BOARD_DOC
