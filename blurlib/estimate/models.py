"""Stage 4 of the estimator: edge models (PSFs) and the Gaussian inversion, ratio -> sigma (px).

Part of :mod:`blurlib.estimate` (docs/theory.md, "The re-blur estimator"; docs/psf-models.md).

The Gaussian edge model has a closed form (:func:`reblur_ratio`, inverted by
:func:`invert_ratio`). Any other point-spread function is a :class:`PSFModel`: a family of
edge profiles indexed by a size, with the moment-matched sigma of each size. Its inversion is
not derived but measured (:mod:`blurlib.estimate.psf_tables`): the estimator's own measurement
is run on noiseless edges the model's :meth:`PSFModel.edge_image` draws.

A model is a *profile generator*: ``profile(size, theta)`` returns the function ``E(d)``
giving the value (0 dark, 1 bright) of a pixel whose centre lies at signed distance ``d``
(px) from a straight step edge whose normal points at angle ``theta``. Nothing else about
the PSF is needed, so other edge-like structures (a thin line, say) can be tabulated the
same way with another profile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

__all__ = ["reblur_ratio", "invert_ratio", "SIGMA_MIN", "PSFModel", "GAUSSIAN", "DISC",
           "disc_edge_spread", "PIXEL_BOX_VARIANCE"]

#: Variance (px^2) a pixel's square aperture adds along any direction: 1/12.
PIXEL_BOX_VARIANCE = 1.0 / 12.0

#: Smallest blur the inversion reports (px); below it the block is marked BELOW_RANGE.
SIGMA_MIN = 0.05


def reblur_ratio(sigma, scales) -> np.ndarray:
    """Ratio of gradient differences at an edge of blur ``sigma`` (px) for ``scales``.

    Parameters
    ----------
    sigma : float or array_like
        Edge blur (px).
    scales : (t0, t1, t2)
        Total Gaussian scales (px) of the three measurements, ``t0 < t1 < t2``; ``t0 = 0``
        is the original image of Hu & de Haan.

    Returns
    -------
    numpy.ndarray
        ``(1/sqrt(s^2+t0^2) - 1/sqrt(s^2+t1^2)) / (1/sqrt(s^2+t1^2) - 1/sqrt(s^2+t2^2))``.
        With ``t0 = 0`` this is the ``r_0`` of docs/theory.md, "The re-blur estimator": decreasing in sigma,
        tending to ``t1^2 / (t2^2 - t1^2)`` as sigma grows.
    """
    s = np.asarray(sigma, dtype=float)
    t0, t1, t2 = scales
    g0 = 1.0 / np.sqrt(s * s + t0 * t0)
    g1 = 1.0 / np.sqrt(s * s + t1 * t1)
    g2 = 1.0 / np.sqrt(s * s + t2 * t2)
    return (g0 - g1) / (g1 - g2)


@lru_cache(maxsize=64)
def _lut(scales: tuple) -> tuple[np.ndarray, np.ndarray]:
    grid = np.geomspace(SIGMA_MIN, 400.0, 4096)
    r = reblur_ratio(grid, scales)
    return r[::-1].copy(), grid[::-1].copy()  # increasing r


def invert_ratio(r, scales, inversion: str = "exact") -> np.ndarray:
    """Blur sigma (px) from a measured ratio ``r`` at ``scales`` = (t0, t1, t2).

    ``"exact"`` inverts :func:`reblur_ratio` by a monotone lookup table (4096 log-spaced
    nodes, linear interpolation: relative error below 1e-5 over 0.05-400 px). ``"approx"``
    applies Hu & de Haan's closed form to the pre-smoothed image and removes the
    pre-smoothing in quadrature. Ratios beyond the model's range give NaN.
    """
    r = np.asarray(r, dtype=float)
    t0, t1, t2 = scales
    if inversion == "exact":
        rr, ss = _lut(tuple(float(t) for t in scales))
        out = np.interp(r, rr, ss, left=np.nan, right=np.nan)
        return out
    if inversion == "approx":
        sa = math.sqrt(t1 * t1 - t0 * t0)
        sb = math.sqrt(t2 * t2 - t0 * t0)
        with np.errstate(invalid="ignore", divide="ignore"):
            sp = sa * sb / ((sb - sa) * r + sb)
            out = np.sqrt(np.maximum(sp * sp - t0 * t0, 0.0))
        return np.where(r > 0, out, np.nan)
    raise ValueError(f"inversion must be 'exact' or 'approx', got {inversion!r}")



# --- PSF models -------------------------------------------------------------------------------
def _is_number(x) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float, np.integer, np.floating))


@dataclass(frozen=True, eq=False)
class PSFModel:
    """A point-spread function family, as :func:`blurlib.blur_map` inverts it (``psf=``).

    Parameters
    ----------
    name : str
        Name shown in maps and tables (``BlurMap.psf``).
    profile : callable
        ``profile(size, theta) -> E`` with ``E(d)`` the noiseless value (0 to 1) of a pixel
        whose centre lies at signed distance ``d`` (px, array) from a straight step edge of
        normal angle ``theta`` (radians), pixel aperture included.
    sigma : callable
        ``sigma(size)``: the moment-matched sigma (px) of the PSF of that size, the per-axis
        standard deviation of the point's image on the sensor (pixel aperture included).
        This is what :func:`blurlib.blur_map` reports for the model.
    sizes : tuple of float
        Sizes, increasing in ``sigma``, at which the inversion is tabulated (dense enough to
        interpolate linearly in log sigma; 40-60 log-spaced values serve).
    analytic : bool
        True only for the Gaussian, whose inversion is the closed form :func:`invert_ratio`.

    Notes
    -----
    Equality is identity: a model's tables are cached per object. Build one with
    :meth:`from_kernel` or :meth:`from_kernels` from 2-D kernels; :data:`GAUSSIAN` and
    :data:`DISC` are the built-in ones. See docs/psf-models.md.
    """

    name: str
    profile: Callable | None = field(default=None, repr=False)
    sigma: Callable | None = field(default=None, repr=False)
    sizes: tuple = field(default=(), repr=False)
    analytic: bool = False

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name must be a non-empty string, got {self.name!r}")
        if self.analytic:
            return
        for nm in ("profile", "sigma"):
            if not callable(getattr(self, nm)):
                raise TypeError(f"{nm} must be callable, got {getattr(self, nm)!r}")
        sizes = tuple(float(v) for v in np.asarray(self.sizes, dtype=float).ravel())
        if len(sizes) < 4:
            raise ValueError(f"sizes must hold at least 4 sizes to tabulate, got {self.sizes!r}")
        sig = np.array([float(self.sigma(v)) for v in sizes])
        if not (np.all(np.isfinite(sig)) and np.all(sig > 0) and np.all(np.diff(sig) > 0)):
            raise ValueError(
                f"sigma(size) must be positive and increase along sizes, got {np.round(sig, 4).tolist()}"
            )
        object.__setattr__(self, "sizes", sizes)

    def sigmas(self) -> np.ndarray:
        """Moment-matched sigma (px) of every tabulated size."""
        return np.array([float(self.sigma(v)) for v in self.sizes])

    def edge_image(self, size: float, shape, theta: float = 0.0, offset: float = 0.0) -> np.ndarray:
        """Noiseless straight edge (float64, 0 dark to 1 bright) through the image centre.

        ``theta`` is the direction of the edge normal (radians), ``offset`` the shift (px) of
        the edge along it; pixel centres at integer indices, as in :mod:`blurlib.simulate.patterns`.
        """
        h, w = shape
        e = self.profile(size, theta)
        y, x = np.mgrid[0:h, 0:w].astype(float)
        d = (x - (w - 1) / 2) * math.cos(theta) + (y - (h - 1) / 2) * math.sin(theta) - offset
        return np.asarray(e(d), dtype=float)

    @classmethod
    def from_kernel(cls, kernel: Callable, sizes, name: str = "kernel") -> "PSFModel":
        """A model from a callable ``kernel(size) -> 2-D array``, e.g. a measured lens PSF.

        Parameters
        ----------
        kernel : callable
            ``kernel(size)`` returns the PSF of that size sampled on the pixel grid: a 2-D
            array with odd sides, centred, non-negative, summing to 1, pixel aperture
            included (as a measured PSF is). Images are the discrete convolution of the
            scene's pixel samples with it.
        sizes : sequence of float
            The sizes to tabulate, increasing in the kernel's moment-matched sigma.
        name : str
            The model's name.

        Notes
        -----
        An edge is drawn from the kernel's projection on the edge normal: a pixel at
        distance ``d`` from the edge gets the kernel weight of the samples ``q`` with
        ``n . q < d`` (half of those exactly on it), which is the discrete convolution of the
        pixel-sampled step with the kernel, with no image border. The reported sigma is
        ``sqrt((var_x + var_y) / 2)`` of the kernel's samples.
        """
        if not callable(kernel):
            raise TypeError(f"kernel must be a callable size -> 2-D array, got {kernel!r}")
        cache: dict = {}

        def get(size):
            size = float(size)
            if size not in cache:
                cache[size] = _check_kernel(kernel(size), f"kernel({size!r})")
            return cache[size]

        return cls(name, profile=lambda size, theta: _kernel_profile(get(size), theta),
                   sigma=lambda size: _kernel_sigma(get(size)), sizes=tuple(sizes))

    @classmethod
    def from_kernels(cls, kernels, name: str = "kernels") -> "PSFModel":
        """A model from a sampled family: a sequence of 2-D kernels of increasing size.

        The sizes are the indices 0, 1, ...; each kernel as in :meth:`from_kernel`.
        """
        ks = [_check_kernel(k, f"kernels[{i}]") for i, k in enumerate(kernels)]
        return cls.from_kernel(lambda i: ks[int(round(i))], sizes=tuple(range(len(ks))), name=name)


def _check_kernel(k, what: str) -> np.ndarray:
    a = np.asarray(k, dtype=float)
    if a.ndim != 2 or a.shape[0] % 2 == 0 or a.shape[1] % 2 == 0:
        raise ValueError(f"{what} must be a 2-D array with odd sides, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or a.min() < 0:
        raise ValueError(f"{what} must hold finite, non-negative weights")
    total = a.sum()
    if not abs(total - 1.0) < 1e-6:
        raise ValueError(f"{what} must be normalised (sum 1), got sum {total!r}")
    return a


def _kernel_sigma(k: np.ndarray) -> float:
    y, x = np.mgrid[0:k.shape[0], 0:k.shape[1]].astype(float)
    y -= k.shape[0] // 2
    x -= k.shape[1] // 2
    vx = float((k * x * x).sum() - (k * x).sum() ** 2)
    vy = float((k * y * y).sum() - (k * y).sum() ** 2)
    return math.sqrt(max(0.5 * (vx + vy), 0.0))


def _kernel_profile(k: np.ndarray, theta: float) -> Callable:
    y, x = np.mgrid[0:k.shape[0], 0:k.shape[1]].astype(float)
    y -= k.shape[0] // 2
    x -= k.shape[1] // 2
    proj = np.round((x * math.cos(theta) + y * math.sin(theta)).ravel(), 12)
    order = np.argsort(proj, kind="stable")
    pos, wts = proj[order], k.ravel()[order]
    cum = np.concatenate([[0.0], np.cumsum(wts)])

    def e(d):
        d = np.round(np.asarray(d, dtype=float), 12)
        lo = cum[np.searchsorted(pos, d, side="left")]
        hi = cum[np.searchsorted(pos, d, side="right")]
        return 0.5 * (lo + hi)

    return e


def disc_edge_spread(x, radius: float) -> np.ndarray:
    """Fraction of a uniform disc of ``radius`` (px) on the near side of a line at ``x`` (px).

    ``1 - (acos(u) - u sqrt(1 - u^2)) / pi`` with ``u = x / radius`` clipped to [-1, 1]: the
    edge-spread function of a defocus disc, 0 at ``x = -radius``, 1/2 at 0, 1 at ``radius``.
    """
    x = np.asarray(x, dtype=float)
    if radius <= 0:
        return np.where(x > 0, 1.0, np.where(x < 0, 0.0, 0.5))
    u = np.clip(x / radius, -1.0, 1.0)
    return 1.0 - (np.arccos(u) - u * np.sqrt(1.0 - u * u)) / math.pi


def _box_average(xg: np.ndarray, v: np.ndarray, width: float, left: float, right: float) -> np.ndarray:
    """Running mean of ``v`` (sampled on the uniform grid ``xg``) over a box of ``width`` px."""
    h = xg[1] - xg[0]
    if width < 2.0 * h:
        return v
    a = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * h)])  # antiderivative
    ext_lo, ext_hi = xg[0], xg[-1]

    def anti(t):
        # beyond the grid v is constant (left / right): extend the antiderivative linearly
        inside = np.interp(t, xg, a)
        inside = np.where(t < ext_lo, (t - ext_lo) * left, inside)
        return np.where(t > ext_hi, a[-1] + (t - ext_hi) * right, inside)

    return (anti(xg + 0.5 * width) - anti(xg - 0.5 * width)) / width


@lru_cache(maxsize=4096)
def _disc_profile_table(radius: float, c: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """The pixel-integrated disc edge on a fine grid: ESF * box(c) * box(s) (widths in px)."""
    reach = radius + 0.5 * (c + s) + 1.0
    h = max(min(radius, 1.0) / 64.0, 1.0 / 1024.0)
    n = int(math.ceil(2 * reach / h)) + 1
    xg = np.linspace(-reach, reach, n)
    v = disc_edge_spread(xg, radius)
    v = _box_average(xg, v, c, 0.0, 1.0)
    v = _box_average(xg, v, s, 0.0, 1.0)
    return xg, v


def _disc_profile(radius: float, theta: float) -> Callable:
    """Edge of a disc of ``radius`` (px) integrated over a square pixel, for normal ``theta``.

    The pixel's square, projected on the edge normal, is a box of width |cos theta| convolved
    with one of width |sin theta|; the disc's edge-spread function is averaged over both.
    """
    c, s = abs(math.cos(theta)), abs(math.sin(theta))
    xg, v = _disc_profile_table(float(radius), round(c, 12), round(s, 12))
    return lambda d: np.interp(d, xg, v, left=0.0, right=1.0)


def _disc_sigma(radius: float) -> float:
    """Moment-matched sigma (px) of a disc of ``radius`` seen through a square pixel."""
    return math.sqrt(radius * radius / 4.0 + PIXEL_BOX_VARIANCE)


def _disc_radius(sigma: float) -> float:
    """The disc radius (px) whose pixel-integrated image has moment-matched ``sigma``."""
    return 2.0 * math.sqrt(max(sigma * sigma - PIXEL_BOX_VARIANCE, 0.0))


def _gaussian_profile(sigma: float, theta: float) -> Callable:
    from scipy.special import erf

    return lambda d: 0.5 * (1.0 + erf(np.asarray(d, float) / (math.sqrt(2.0) * sigma)))


#: Tabulated sigmas (px) of the built-in disc: 0.30-48 px, 64 log-spaced values.
DISC_SIGMAS = tuple(float(v) for v in np.geomspace(0.30, 48.0, 64))

#: The Gaussian edge of Hu & de Haan (erf profile sampled at pixel centres): the analytic
#: inversion :func:`invert_ratio`, no table.
GAUSSIAN = PSFModel("gaussian", profile=_gaussian_profile, sigma=float, analytic=True)

#: The uniform defocus disc (circle of confusion) seen through square pixels. Size = radius
#: (px); sigma = sqrt(radius^2 / 4 + 1/12), the std of the disc convolved with the pixel.
DISC = PSFModel("disc", profile=_disc_profile, sigma=_disc_sigma,
                sizes=tuple(_disc_radius(s) for s in DISC_SIGMAS))


#: PSF models :func:`blur_map` accepts by name.
PSF_MODELS = {"gaussian": GAUSSIAN, "disc": DISC}
PSF_NAMES = tuple(PSF_MODELS)


def _check_psf(psf) -> PSFModel:
    """The PSF model named by ``psf`` (or ``psf`` itself); a clear error for anything else."""
    if isinstance(psf, PSFModel):
        return psf
    if not isinstance(psf, str):
        raise TypeError(f"psf must be one of {PSF_NAMES} or a PSFModel, got {psf!r}")
    if psf not in PSF_NAMES:
        raise ValueError(f"psf must be one of {PSF_NAMES} or a PSFModel, got {psf!r}")
    return PSF_MODELS[psf]
