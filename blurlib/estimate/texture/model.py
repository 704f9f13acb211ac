"""The texture model: blur from the gradient energy of a texture at three scales.

Part of :mod:`blurlib.estimate` (``blur_map(image, texture=True)``). The edge models (step,
bar, grating) invert the derivative *peaks* of an isolated structure; a natural texture has
no isolated structure, and its peaks' ratio depends on its spectral slope as much as on the
blur (docs/lines_and_texture.md, "Natural texture"). This model reads the *energy* of the
gradient instead. For a texture of radial power spectrum ``A f^-beta`` blurred by a Gaussian
``sigma`` and seen through a Gaussian derivative of scale ``t`` the gradient energy per pixel
is ``E(t) = C (sigma^2 + t^2)^(-gamma)``, ``gamma = (4 - beta) / 2``; an isolated step
(``gamma = 1/2``) and a thin line (``3/2``) have the same form. With three scales
``t0 < t1 < t2`` the ratio of log-energy differences

    q = ln(E(t0) / E(t1)) / ln(E(t1) / E(t2))
      = ln((s + t1^2) / (s + t0^2)) / ln((s + t2^2) / (s + t1^2)),   s = sigma^2,

depends on neither ``C`` nor ``gamma``: it falls from ``ln(t1^2/t0^2) / ln(t2^2/t1^2)`` at
``sigma = 0`` to ``(t1^2 - t0^2) / (t2^2 - t1^2)`` as ``sigma`` grows, and ``sigma`` follows
from ``q`` alone. The derivation is in docs/lines_and_texture.md, "The texture model".

Per block the three energies are summed over the block's pixels and pooled over a
neighbourhood of about :data:`TEXTURE_SUPPORT` px (a block holds too few independent samples
of a random field), the noise's energy at each scale (the estimated noise std times the
filters' squared sums, through the pyramid) is subtracted, and ``q`` is inverted by a table
measured, like :mod:`.psf_tables`, by running this very measurement on noiseless power-law
random textures of several slopes (:data:`TABLE_BETAS`) blurred by the PSF model, through the
estimator's pyramid: the sampling and the pyramid's filters are in the table. The same runs
give each level's predicted precision (the measured spread of block estimates). The levels
are those of the edge estimator (scales ``(presmooth, sigma_a, sigma_b)``, on its pyramid
planes) up to :data:`MAX_DEPTH`; a block's levels are blended in log-blur with inverse
variance weights, without the finest level where its slope says it folds under a disc
(:data:`FOLD_GAMMA_RATIO`).

A reading must imply a power law at its blur (:data:`GAMMA_RANGE`), or the block gets no
number. The model is used only where the edge models leave a block without a value because
its structure is not an isolated edge (:data:`APPLIES_TO`), and not where they read most of
the neighbourhood (:data:`MAX_STEP_SHARE`); every block an edge model reads is left as it
is. It is opt-in (``blur_map(..., texture=True)``): docs/lines_and_texture.md, "Why it is
not on by default", gives the measurements.

Only the blocks it is used on and the neighbours they pool with are measured
(:func:`measure_blocks` with ``blocks``, the rectangles of :func:`_cover`); the energies'
block sums are compiled (:func:`._kernels.block_energy`, adding in NumPy's order) and pooled
by the estimator's one block pooling (:func:`blurlib.estimate.pooling.pool_sums`): each block
reads, bit for bit, what measuring the whole grid gives (docs/realtime.md, "How the fast path
works", 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from .. import _kernels as _jit
from ..blurmap import BlockModel, BlockStatus
from ..derivatives import PYRDOWN_VAR, _kernels, _Pyramid, _pyramid_depth
from ..models import PSFModel
from ..models import GAUSSIAN
from ..pooling import pool_sums
from ..scales import _resolve_levels

__all__ = ["TEXTURE_SUPPORT", "NOISE_FLOOR", "MAX_DEPTH", "TEXTURE_MAX_EPS", "TABLE_BETAS", "APPLIES_TO",
           "GAMMA_RANGE", "FOLD_GAMMA_RATIO", "FOLD_ONSET", "BETA_TOL", "MAX_STEP_SHARE",
           "energy_ratio", "power_law_texture", "texture_tables", "default_levels", "TextureTable", "measure_blocks",
           "pool_radius"]

#: Side (px, full resolution) of the neighbourhood a block's energies are pooled over.
TEXTURE_SUPPORT = 80.0
#: A scale's energy must exceed the noise's by this factor (after subtracting it).
NOISE_FLOOR = 1.0
#: Deepest pyramid plane (level) the texture model uses: levels 0-2, blur to about 19 px
#: with the Gaussian, 8 px with the disc (docs/lines_and_texture.md).
MAX_DEPTH = 2
#: The energy's exponent ``gamma = (4 - beta) / 2`` a reading must imply (spectral slopes
#: beta from 0 to 3.5; a step has 1/2, a thin line 3/2).
GAMMA_RANGE = (0.25, 2.0)
#: A level's reading is used while its predicted relative std is at most this.
TEXTURE_MAX_EPS = 0.35
#: The finest level is not used where the ``gamma`` its reading implies is below this
#: fraction of the next level's, and that level reads, precisely enough to be used, a blur
#: beyond :data:`FOLD_ONSET` times the finest level's largest scale: under a disc of that
#: size the finest scales see the disc's side lobes, whose energies fall more slowly with
#: scale than a blur as small as the one they read gives (a fold; docs/lines_and_texture.md,
#: "Where it fails"). 0 turns it off.
FOLD_GAMMA_RATIO = 0.75
#: See :data:`FOLD_GAMMA_RATIO` (3 px with the default levels: the finest level's largest
#: scale is 4 px).
FOLD_ONSET = 0.75
#: A block is read as texture only where the edge models read at most this share of the
#: blocks it pools with.
MAX_STEP_SHARE = 0.5
#: Spectral slopes of the power-law textures the tables are measured on (natural images
#: have about 2; the table is their mean, docs/lines_and_texture.md says how much it moves).
TABLE_BETAS = (1.5, 2.0, 2.5)
#: A table's blur is used only where every slope's own table reads it within this fraction
#: (the disc's tables part near the end of each level's range, where its ratio turns).
BETA_TOL = 0.05
#: Blurs (moment-matched sigma, px) the tables are measured at.
TABLE_SIGMAS = tuple(float(v) for v in np.geomspace(0.25, 24.0, 22))
#: Seeds of the table's textures: the same random phases for every slope (so that the
#: slopes' tables differ by the slope alone), two draws averaged.
TABLE_SEEDS = (0, 1)
#: Side (px) of the table's textures.
TABLE_SIZE = 512
#: Block statuses the texture model fills: structure no edge model fits.
APPLIES_TO = (BlockStatus.AMBIGUOUS, BlockStatus.TOO_FINE)


def energy_ratio(sigma, scales) -> np.ndarray:
    """The continuous model's ratio ``q(sigma)`` of log-energy differences (dimensionless).

    Parameters
    ----------
    sigma : float or array
        Gaussian blur (px).
    scales : (t0, t1, t2)
        The three derivative scales (px), increasing.

    Returns
    -------
    numpy.ndarray
        ``ln((s + t1^2) / (s + t0^2)) / ln((s + t2^2) / (s + t1^2))`` with ``s = sigma^2``:
        independent of the texture's contrast and spectral slope (module docstring).
    """
    t0, t1, t2 = (float(t) for t in scales)
    s = np.asarray(sigma, float) ** 2
    return np.log((s + t1 * t1) / (s + t0 * t0)) / np.log((s + t2 * t2) / (s + t1 * t1))


def _otf(model: PSFModel, size: float, f: np.ndarray) -> np.ndarray:
    """Transfer function at radial frequency ``f`` (cycles/px) of ``model`` at ``size``.

    The Gaussian's is exact; any other model's is the line-spread transfer of its straight
    edge ``model.profile(size, 0)`` (pixel aperture included) applied radially (exact for a
    radially symmetric PSF but for the pixel's square, taken as round).
    """
    if model.analytic:
        return np.exp(-2.0 * math.pi**2 * float(size) ** 2 * f**2)
    sig = float(model.sigma(size))
    half = max(32.0, 8.0 * sig)
    dx = 1.0 / 16.0
    x = np.arange(-half, half + dx / 2, dx)
    e = np.asarray(model.profile(size, 0.0)(x), float)
    lsf = np.gradient(e, dx)
    lsf /= lsf.sum()
    fr = np.linspace(0.0, float(f.max()) + 1e-9, 512)
    mtf = (lsf[None, :] * np.cos(2.0 * math.pi * fr[:, None] * x[None, :])).sum(axis=1)
    return np.interp(f, fr, mtf)


def _model_sizes(model: PSFModel, sigmas=TABLE_SIGMAS) -> tuple[np.ndarray, np.ndarray]:
    """(sizes, sigmas) the tables are measured at (``sigmas`` for the Gaussian; a tabulated
    model's own sizes over their range, about as dense)."""
    if model.analytic:
        s = np.array(sigmas, float)
        return s, s
    sizes = np.asarray(model.sizes, float)
    sig = model.sigmas()
    keep = (sig >= sigmas[0] * 0.99) & (sig <= sigmas[-1] * 1.01)
    sizes, sig = sizes[keep], sig[keep]
    if sizes.size > len(sigmas):  # about as dense as the Gaussian's
        idx = np.unique(np.round(np.linspace(0, sizes.size - 1, len(sigmas))).astype(int))
        sizes, sig = sizes[idx], sig[idx]
    return sizes, sig


@lru_cache(maxsize=16)
def _spectrum(beta: float, shape: tuple, seed: int):
    """Fourier coefficients of an unblurred ``f^-beta`` random texture of unit std, and the
    radial frequency (cycles/px) of each."""
    rng = np.random.default_rng(seed)
    h, w = shape
    f = np.hypot(np.fft.fftfreq(h)[:, None], np.fft.fftfreq(w)[None, :])
    f0 = f.copy()
    f0[0, 0] = 1.0
    amp = f0 ** (-beta / 2.0)
    amp[0, 0] = 0.0
    w2 = w // 2 + 1  # the spectrum of a real image: half of it (rfft2)
    spec = np.fft.rfft2(rng.normal(size=shape)) * amp[:, :w2]
    spec /= np.fft.irfft2(spec, s=shape).std()
    return spec, f[:, :w2]


def power_law_texture(beta: float, sigma: float = 0.0, shape=(TABLE_SIZE, TABLE_SIZE), *,
                      psf: PSFModel | None = None, seed: int = 0) -> np.ndarray:
    """A noiseless Gaussian random texture of radial power spectrum ``f^-beta``, blurred.

    Parameters
    ----------
    beta : float
        Spectral slope (natural images: about 2).
    sigma : float
        The blur: a Gaussian's std (px), or with ``psf`` that model's *size*.
    shape : (int, int)
        Image shape (px).
    psf : PSFModel, optional
        The PSF (default the Gaussian), applied in the Fourier domain (:func:`_otf`).
    seed : int
        Seed of the random phases (the same texture at every blur).

    Returns
    -------
    numpy.ndarray
        float64, zero mean, unit std before blurring (periodic: no border).
    """

    psf = GAUSSIAN if psf is None else psf
    shape = tuple(int(v) for v in shape)
    spec, f = _spectrum(float(beta), shape, int(seed))
    # a tabulated model's size 0 is a PSF too (the disc's: the pixel aperture alone)
    H = _otf(psf, sigma, f) if (sigma > 0 or not psf.analytic) else 1.0
    return np.fft.irfft2(spec * H, s=shape)


# --- the measurement ----------------------------------------------------------------------------
def pool_radius(block: int, support: float | None = None) -> int:
    """Neighbour blocks pooled on each side so the pooled side is >= ``support`` px
    (default :data:`TEXTURE_SUPPORT`)."""
    support = TEXTURE_SUPPORT if support is None else float(support)
    return max(0, int(math.ceil((support / float(block) - 1.0) / 2.0 - 1e-9)))


@lru_cache(maxsize=64)
def _noise_gain(t: float, depth: int) -> float:
    """Gradient energy per plane px (both components) of unit white noise at full resolution,
    seen on pyramid plane ``depth`` through the derivative of scale ``t`` (plane px): the
    squared sums of the filters' full-resolution equivalents (pyrDown's 5-tap binomial, then
    decimation, per plane)."""
    b = np.array([1.0, 4.0, 6.0, 4.0, 1.0]) / 16.0
    chain = np.array([1.0])
    for k in range(depth):  # plane k+1 = decimate(binomial * plane k)
        chain = np.convolve(chain, _upsample(b, 2**k))
    g, dg = _kernels(float(t))
    eg = np.convolve(chain, _upsample(g.astype(float), 2**depth))
    edg = np.convolve(chain, _upsample(dg.astype(float), 2**depth))
    return float(2.0 * (eg @ eg) * (edg @ edg))


def _upsample(k: np.ndarray, m: int) -> np.ndarray:
    if m == 1:
        return k
    out = np.zeros((k.size - 1) * m + 1)
    out[::m] = k
    return out


def _plane_rows(r0: int, r1: int, block: int, f: int, n: int, margin: int) -> tuple[int, int]:
    """Plane rows (or columns) ``[i0, i1)`` whose pixels belong to blocks ``r0 .. r1 - 1``
    (a plane pixel ``i`` belongs to block ``floor(i f / block)``), inside the plane's margin."""
    i0 = -((-r0 * block) // f)
    i1 = -((-r1 * block) // f)
    return max(i0, margin), min(i1, n - margin)


def _block_energies(lum: np.ndarray, scales, f: int, block: int, grid, *,
                    fast: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per-block sums of the gradient energy at the three plane scales, and pixel counts.

    ``lum`` is a pyramid plane (float32), ``f = 2^depth``, ``grid = (r0, r1, c0, c1)`` the
    blocks (full-resolution block grid) to measure. The plane is filtered only on those blocks'
    pixels plus the filters' reach (every value is the one a whole-plane filter gives there);
    pixels within ``2 t2`` of the plane's border (mirrored) are left out. ``fast`` sums the
    energies with the compiled :func:`._kernels.block_energy`, ``False`` with NumPy (the
    reference: the same bits).
    """
    r0, r1, c0, c1 = grid
    nby, nbx = r1 - r0, c1 - c0
    H, W = lum.shape
    t2 = float(scales[2])
    margin = int(math.ceil(2.0 * t2))
    y0, y1 = _plane_rows(r0, r1, block, f, H, margin)
    x0, x1 = _plane_rows(c0, c1, block, f, W, margin)
    sums = np.zeros((3, nby * nbx))
    if y1 <= y0 or x1 <= x0:
        return sums, np.zeros(nby * nbx)
    pad = max(1, int(math.ceil(4.0 * t2))) + 1
    cy0, cy1, cx0, cx1 = max(0, y0 - pad), min(H, y1 + pad), max(0, x0 - pad), min(W, x1 + pad)
    crop = np.ascontiguousarray(lum[cy0:cy1, cx0:cx1])
    # block index of each plane row / column (non-decreasing): the rows of blocks r0 .. r1 - 1
    # form one run, so they are a slice
    by = (np.arange(y0, y1) * f) // block - r0
    bx = (np.arange(x0, x1) * f) // block - c0
    iy = np.nonzero((by >= 0) & (by < nby))[0]
    ix = np.nonzero((bx >= 0) & (bx < nbx))[0]
    if iy.size == 0 or ix.size == 0:
        return sums, np.zeros(nby * nbx)
    ya, yb, xa, xb = int(iy[0]), int(iy[-1]) + 1, int(ix[0]), int(ix[-1]) + 1
    by, bx = by[ya:yb], bx[xa:xb]
    # runs of equal block index along each axis: block sums by np.add.reduceat, a run at a
    # time in a fixed order (a block's sum depends on its own pixels alone, whatever the crop)
    ry = np.concatenate([[0], np.flatnonzero(np.diff(by)) + 1]).astype(np.int64)
    rx = np.concatenate([[0], np.flatnonzero(np.diff(bx)) + 1]).astype(np.int64)
    bid = (by[ry][:, None] * nbx + bx[rx][None, :]).ravel()
    oy, ox = y0 - cy0 + ya, x0 - cx0 + xa
    sl = (slice(oy, oy + yb - ya), slice(ox, ox + xb - xa))
    part = np.empty((ry.size, rx.size))
    for k, t in enumerate(scales):
        g, dg = _kernels(float(t))
        gx = cv2.sepFilter2D(crop, cv2.CV_32F, dg, g, borderType=cv2.BORDER_REFLECT)
        gy = cv2.sepFilter2D(crop, cv2.CV_32F, g, dg, borderType=cv2.BORDER_REFLECT)
        if fast:
            _jit.block_energy(gx, gy, oy, ox, yb - ya, xb - xa, ry, rx, part)
        else:
            e = np.multiply(gx[sl], gx[sl], dtype=np.float64)
            e += np.multiply(gy[sl], gy[sl], dtype=np.float64)
            part = np.add.reduceat(np.add.reduceat(e, rx, axis=1), ry, axis=0)
        sums[k, bid] = part.ravel()
    cnt = np.outer(np.diff(np.append(ry, by.size)), np.diff(np.append(rx, bx.size))).astype(float)
    npix = np.zeros(nby * nbx)
    npix[bid] = cnt.ravel()
    return sums, npix


def _q(s: np.ndarray) -> np.ndarray:
    """q from pooled signal energies ``s`` (3, n); NaN unless they fall with scale."""
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = (s[2] > 0) & (s[1] > s[2]) & (s[0] > s[1])
        q = np.log(s[0] / s[1]) / np.log(s[1] / s[2])
    return np.where(ok, q, np.nan)


# --- tables -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TextureTable:
    """One level's measured inversion ``q -> sigma`` and predicted precision.

    Attributes
    ----------
    scales : (t0, t1, t2)
        Plane scales (plane px).
    depth : int
        Pyramid plane.
    sigma : numpy.ndarray
        Blur (moment-matched sigma, full-resolution px), increasing.
    q : numpy.ndarray
        Mean ratio over :data:`TABLE_BETAS` at each ``sigma`` (decreasing on the part kept).
    q_beta : numpy.ndarray
        ``(len(TABLE_BETAS), len(sigma))``: each slope's own ratio.
    spread : numpy.ndarray
        Measured relative std of one block's estimate at ``sigma`` (pooled over
        ``ref_pixels`` plane px; noiseless textures).
    ref_pixels : float
        Plane pixels behind one block's pooled energies in the runs that measured ``spread``.
    """

    scales: tuple
    depth: int
    sigma: np.ndarray
    q: np.ndarray
    q_beta: np.ndarray
    spread: np.ndarray
    ref_pixels: float

    def invert(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sigma (px), below, beyond) for ratios ``q``: NaN where ``q`` is outside the
        table's monotone part, ``below`` where above its largest (blur below the table),
        ``beyond`` where below its smallest."""
        q = np.asarray(q, float)
        qs, ss = self.q[::-1], np.log(self.sigma[::-1])  # increasing q
        with np.errstate(invalid="ignore"):
            below = q > qs[-1]
            beyond = q < qs[0]
            est = np.exp(np.interp(q, qs, ss))
        est = np.where(np.isfinite(q) & ~below & ~beyond, est, np.nan)
        return est, below, beyond

    def precision(self, sigma: np.ndarray, pixels: np.ndarray) -> np.ndarray:
        """Predicted relative std of a block's estimate ``sigma`` (px) from ``pixels`` plane px."""
        with np.errstate(invalid="ignore", divide="ignore"):
            sp = np.exp(np.interp(np.log(sigma), np.log(self.sigma), np.log(self.spread)))
            return np.where(pixels > 0, sp * np.sqrt(self.ref_pixels / pixels), np.inf)

    def precise_range(self) -> tuple[float, float]:
        """(lowest, highest) blur (px) the table reads with a predicted relative std of at
        most :data:`TEXTURE_MAX_EPS` at its reference support; (inf, 0) where none."""
        precise = self.sigma[self.spread <= TEXTURE_MAX_EPS]
        return float(precise.min(initial=np.inf)), float(precise.max(initial=0.0))

    def beta_dependence(self) -> np.ndarray:
        """Per slope and table sigma: its own reading's ratio to the table's (the sigma a
        texture of that slope would read at the table's q, divided by the table's sigma)."""
        out = np.empty_like(self.q_beta)
        for i, qb in enumerate(self.q_beta):
            out[i] = self.invert(qb)[0] / self.sigma
        return out


def _levels_key(pairs, scales, pyramid: bool, max_depth: int | None = None):
    """The texture model's levels: ``(index into pairs, plane scales, depth)`` for each level
    whose plane is at most ``max_depth`` (default :data:`MAX_DEPTH`), one per plane (the
    finest level on it; without the pyramid the first ``max_depth + 1`` levels)."""
    max_depth = MAX_DEPTH if max_depth is None else int(max_depth)
    out, seen = [], set()
    for j, sc in enumerate(scales):
        d = _pyramid_depth(sc) if pyramid else 0
        f = 2.0**d
        scl = tuple(float(t) / f for t in sc)
        key = d if pyramid else j
        if d > max_depth or (not pyramid and j > max_depth) or key in seen:
            continue
        seen.add(key)
        out.append((j, scl, d))
    return tuple(out)


def default_levels(model: PSFModel, pyramid: bool = True, *, sigma_a=None, sigma_b=None,
                   presmooth=None, max_depth: int | None = None) -> tuple:
    """``((plane scales, depth), ...)`` of the texture model with ``model``'s default levels
    (or those of the given ``sigma_a``, ``sigma_b``, ``presmooth``, as :func:`blur_map` takes
    them). ``texture_tables(model, default_levels(model))`` builds the tables a first
    ``blur_map(..., texture=True)`` would (a few seconds; :class:`blurlib.LoomingMonitor`
    does it when it is made, so that its first frame does not wait). ``max_depth``: the
    deepest plane (default :data:`MAX_DEPTH`; the window reading of :mod:`.window`
    goes one plane deeper)."""

    pairs, scales = _resolve_levels(sigma_a, sigma_b, presmooth, not model.analytic)
    return tuple((scl, d) for _, scl, d in _levels_key(pairs, scales, pyramid, max_depth))


@lru_cache(maxsize=16)
def texture_tables(model: PSFModel, levels, support: float | None = None,
                   size: int | None = None, sigmas: tuple | None = None) -> tuple[TextureTable, ...]:
    """Measure the texture tables of ``model`` for ``levels`` (``((scales, depth), ...)``).

    For each slope of :data:`TABLE_BETAS` and each blur of the model (:func:`_model_sizes`),
    a noiseless :func:`power_law_texture` of TABLE_SIZE px is blurred, run through the
    estimator's pyramid, and each level's energies are measured as :func:`measure_blocks`
    does: over the whole interior (the table's ``q``) and per 16 px block pooled over
    ``support`` px (default :data:`TEXTURE_SUPPORT`; the spread of single-block estimates,
    what the precision of a reading over that many pixels is scaled from), on textures of
    ``size`` px (default :data:`TABLE_SIZE`; a level on plane 3 needs 1024: its scales see
    frequencies a 512 px texture holds only a few modes of), at the blurs ``sigmas`` (px,
    increasing; default :data:`TABLE_SIGMAS`). Deterministic (fixed seeds); cached per
    process (about 3 s for three levels at 512 px).
    """
    sizes, sig = _model_sizes(model, TABLE_SIGMAS if sigmas is None else tuple(sigmas))
    nb, ns = len(TABLE_BETAS), len(TABLE_SEEDS)
    block = 16
    k = pool_radius(block, support)
    size = TABLE_SIZE if size is None else int(size)
    n = size // block
    qg = np.full((len(levels), nb, ns, sizes.size), np.nan)
    blocks = [[[[None] * sizes.size for _ in range(ns)] for _ in range(nb)] for _ in levels]
    pix = [None] * len(levels)
    inner = np.zeros((n, n), bool)
    inner[k + 2:n - k - 2, k + 2:n - k - 2] = True
    inner = inner.ravel()
    for ib, beta in enumerate(TABLE_BETAS):
        for iz, seed in enumerate(TABLE_SEEDS):
            for js, blur in enumerate(sizes):
                img = power_law_texture(beta, float(blur), (size, size), psf=model, seed=seed).astype(np.float32)
                planes = _Pyramid(img, None, 0.0)
                for il, (scl, d) in enumerate(levels):
                    sums, npix = _block_energies(planes.get(d).lum, scl, 2**d, block, (0, n, 0, n))
                    qg[il, ib, iz, js] = _q(sums.sum(axis=1)[:, None])[0]
                    ps, pp = pool_sums(sums, k, n, n), pool_sums(npix, k, n, n)
                    blocks[il][ib][iz][js] = _q(ps)[inner]
                    pix[il] = float(np.median(pp[inner]))
    qg = qg.mean(axis=2)  # per slope, over the seeds
    out = []
    for il, (scl, d) in enumerate(levels):
        q = qg[il].mean(axis=0)
        # keep the part where q falls strictly with sigma, from the finest blur on
        keep = np.ones(sig.size, bool)
        for j in range(1, sig.size):
            keep[j] = keep[j - 1] and np.isfinite(q[j]) and q[j] < q[j - 1] - 1e-4
        t = TextureTable(tuple(scl), int(d), sig[keep], q[keep], qg[il][:, keep],
                         np.ones(int(keep.sum())), pix[il])
        # spread: robust relative std of single-block readings, per blur, over the slopes
        spread = np.empty(t.sigma.size)
        kidx = np.nonzero(keep)[0]
        for i, js in enumerate(kidx):
            ls = []
            for ib in range(nb):
                for iz in range(ns):
                    e = t.invert(blocks[il][ib][iz][js])[0]
                    ls.append(np.log(e[np.isfinite(e)] / sig[js]) if np.isfinite(e).mean() > 0.5 else None)
            if any(v is None for v in ls):
                spread[i] = np.inf
            else:
                v = np.concatenate(ls)
                spread[i] = 1.4826 * np.median(np.abs(v - np.median(v)))
        spread[~np.isfinite(spread)] = 1e3
        # where the slopes' own tables part by more than BETA_TOL, the reading depends on the
        # slope: no precision (never used)
        dep = t.beta_dependence()
        with np.errstate(invalid="ignore"):
            apart = ~np.all(np.abs(dep - 1.0) <= BETA_TOL, axis=0)
        spread[apart] = 1e3
        out.append(TextureTable(t.scales, t.depth, t.sigma, t.q, t.q_beta, np.maximum(spread, 1e-3), t.ref_pixels))
    # the textures' spectra are needed only while tables are built (six 1024 px ones hold
    # about 75 MB): not for the rest of the process
    _spectrum.cache_clear()
    return tuple(out)


# --- which rectangles to measure ------------------------------------------------------------------
#: The cost of one rectangle's call, in filtered plane pixels (the Python and OpenCV set-up of
#: six filters and a kernel: about 60 us, as long as some 3,500 px of filtering take).
TILE_CALL_PX = 4000.0


def _tile_cost(shape, scales, f: int, block: int, grid):
    """``cost(r0, r1, c0, c1)`` of measuring those blocks (relative to ``grid``) of a plane
    of ``shape`` at ``scales``: the filtered crop's pixels plus :data:`TILE_CALL_PX`."""
    H, W = shape
    pad = max(1, int(math.ceil(4.0 * float(scales[2])))) + 1
    bp = block / float(f)

    def cost(r0, r1, c0, c1):
        h = min(H, (grid[0] + r1) * bp + pad) - max(0, (grid[0] + r0) * bp - pad)
        w = min(W, (grid[2] + c1) * bp + pad) - max(0, (grid[2] + c0) * bp - pad)
        return TILE_CALL_PX + max(h, 0.0) * max(w, 0.0)

    return cost


def _cover(need: np.ndarray, cost) -> list:
    """Disjoint rectangles ``(r0, r1, c0, c1)`` (block rows and columns) that hold every
    True block of ``need`` (2-D bool), chosen to cost little: each rectangle is shrunk to
    its True blocks, then cut where whole rows (or columns) of it are False when the parts,
    each covered the same way, cost less (guillotine cuts; deterministic)."""
    memo = {}

    def best(r0, r1, c0, c1):
        sub = need[r0:r1, c0:c1]
        rows, cols = np.flatnonzero(sub.any(axis=1)), np.flatnonzero(sub.any(axis=0))
        if rows.size == 0:
            return 0.0, []
        r0, r1, c0, c1 = r0 + int(rows[0]), r0 + int(rows[-1]) + 1, c0 + int(cols[0]), c0 + int(cols[-1]) + 1
        key = (r0, r1, c0, c1)
        if key in memo:
            return memo[key]
        out = (cost(r0, r1, c0, c1), [key])
        sub = need[r0:r1, c0:c1]
        for axis in (0, 1):
            used = sub.any(axis=1 - axis)
            if used.all():
                continue
            # runs of used rows (columns): the parts between the unused ones
            edges = np.flatnonzero(np.diff(np.concatenate([[False], used, [False]]).astype(np.int8)))
            total, boxes = 0.0, []
            for a, b in zip(edges[0::2], edges[1::2]):
                part = (r0 + a, r0 + b, c0, c1) if axis == 0 else (r0, r1, c0 + a, c0 + b)
                c, bx = best(*part)
                total += c
                boxes += bx
            if total < out[0]:
                out = (total, boxes)
        memo[key] = out
        return out

    return best(0, need.shape[0], 0, need.shape[1])[1]


# --- in the estimator ---------------------------------------------------------------------------
def _tables_of(prep, pyramid: bool, model: PSFModel) -> tuple[TextureTable, ...]:
    """The texture tables of ``prep``'s levels (built at first use, cached)."""
    levels = _levels_key(prep.pairs, prep.scales, pyramid)
    return texture_tables(model, tuple((scl, d) for _, scl, d in levels))


def measure_blocks(prep, block: int, pyramid: bool, model: PSFModel, grid=None, blocks=None) -> dict:
    """The texture model's reading of the blocks of ``prep``'s grid (every one, or ``blocks``).

    Parameters
    ----------
    prep : blurlib.estimate.luminance._Prepared
        The prepared image (luminance, levels, noise std in luminance units).
    block : int
        Block size (px).
    pyramid : bool
        Levels on pyramid planes, as the edge estimator runs them.
    model : PSFModel
        The PSF model the tables are measured with.
    grid : (r0, r1, c0, c1) or None
        Only these blocks of the image's grid (a window of :func:`blurlib.mean_blur`); the
        caller includes :func:`pool_radius` blocks of margin.
    blocks : bool array or None
        Flat over the grid: only these blocks are wanted. Each level then measures them and
        the neighbours they pool with (:func:`pool_radius`), in the rectangles
        :func:`_cover` chooses, and every wanted block reads exactly what it reads when the
        whole grid is measured (a block's pooled sums hold its neighbours' pixels alone);
        the other blocks get no reading (sigma NaN, level -1, every flag False).

    Returns
    -------
    dict
        Flat arrays over the blocks: ``sigma`` (px, NaN where none), ``eps`` (predicted
        relative std), ``level`` (index into ``prep.pairs``, -1), ``below`` / ``beyond`` (the
        ratio says the blur is below / beyond every level), ``noisy`` (every level's energy at
        the noise floor), ``unstable`` (readings, none precise enough).

    Notes
    -----
    The stages: per level, :func:`_level_sums` (the blocks' pooled energies) and
    :func:`_read_level` (through the level's table); then :func:`_usable_levels` (the fold
    and nesting vetoes) and :func:`_blend_blocks` (the inverse-variance blend in log blur).
    """
    levels = _levels_key(prep.pairs, prep.scales, pyramid)
    tables = _tables_of(prep, pyramid, model)
    if grid is None:
        grid = (0, prep.nby, 0, prep.nbx)
    nby, nbx = grid[1] - grid[0], grid[3] - grid[2]
    nb = nby * nbx
    k = pool_radius(block)
    planes = _Pyramid(prep.lum, None, 0.0)
    need = sel = None
    n = nb
    if blocks is not None:
        want = np.asarray(blocks, bool).reshape(nb)
        need = (pool_sums(want.astype(float)[None, :], k, nby, nbx)[0] > 0).reshape(nby, nbx)
        sel = np.flatnonzero(want)  # the blocks read from the pooled sums on (element-wise)
        n = sel.size
    lest = np.full((len(levels), n), np.nan)
    leps = np.full((len(levels), n), np.inf)
    lgam = np.full((len(levels), n), np.nan)
    any_reading = np.zeros(n, bool)
    below0 = np.zeros(n, bool)
    beyond_last = np.zeros(n, bool)
    quiet = np.ones(n, bool)
    for il, ((j, scl, d), tab) in enumerate(zip(levels, tables)):
        sums, npix = _level_sums(planes.get(d).lum, scl, d, block, grid, k, need)
        if sel is not None:
            sums, npix = sums[:, sel], npix[sel]
        est, eps, gam, loud, below, beyond = _read_level(tab, sums, npix, scl, d, prep.noise)
        lgam[il] = np.where(np.isfinite(est), gam, np.nan)
        lest[il] = est
        leps[il] = np.where(np.isfinite(est), eps, np.inf)
        any_reading |= np.isfinite(est)
        quiet &= ~loud
        if il == 0:
            below0 = below & loud
        beyond_last = np.where(loud, beyond, beyond_last)
    use = _usable_levels(levels, tables, lest, leps, lgam)
    sigma, eps, level, misfit, found = _blend_blocks(levels, use, lest, leps)
    out = {"sigma": np.where(found, sigma, np.nan), "eps": eps, "level": np.where(found, level, -1),
           "misfit": np.where(found, misfit, np.nan),
           "below": below0 & ~found, "beyond": beyond_last & ~found & ~below0, "noisy": quiet,
           "unstable": any_reading & ~found}
    if sel is not None:  # back on the grid; the blocks not wanted: no reading
        for key, none in (("sigma", np.nan), ("eps", np.inf), ("level", -1), ("misfit", np.nan),
                          ("below", False), ("beyond", False), ("noisy", False),
                          ("unstable", False)):
            full = np.full(nb, none, out[key].dtype)
            full[sel] = out[key]
            out[key] = full
    return out


def _level_sums(lum: np.ndarray, scl, d: int, block: int, grid, k: int, need) -> tuple:
    """One level's three gradient energies per block of ``grid``, pooled over the
    ``(2k+1)^2`` neighbouring blocks.

    Parameters
    ----------
    lum : numpy.ndarray
        The level's pyramid plane ``d`` (luminance; ``2**d`` full px per plane px).
    scl : tuple of float
        The level's three scales (plane px).
    d, block, grid, k
        The plane, the block size (full px), the block rows and columns ``(r0, r1, c0, c1)``
        and the pooling radius (blocks).
    need : 2-D bool array or None
        The blocks (relative to ``grid``) to measure, in the rectangles :func:`_cover`
        chooses; None: the whole grid in one call. The others' sums are 0 before pooling.

    Returns
    -------
    sums : numpy.ndarray
        ``(3, nblocks)`` pooled energies (luminance units squared, summed over pixels).
    npix : numpy.ndarray
        Pooled pixel counts per block.
    """
    f = 2**d
    nby, nbx = grid[1] - grid[0], grid[3] - grid[2]
    if need is None:
        sums, npix = _block_energies(lum, scl, f, block, grid)
    else:
        nb = nby * nbx
        sums, npix = np.zeros((3, nb)), np.zeros(nb)
        for a, b, c, e in _cover(need, _tile_cost(lum.shape, scl, f, block, grid)):
            ts, tn = _block_energies(lum, scl, f, block, (grid[0] + a, grid[0] + b, grid[2] + c, grid[2] + e))
            idx = (np.arange(a, b)[:, None] * nbx + np.arange(c, e)[None, :]).ravel()
            sums[:, idx] = ts
            npix[idx] = tn
    return pool_sums(sums, k, nby, nbx), pool_sums(npix, k, nby, nbx)


def _read_level(tab: TextureTable, sums: np.ndarray, npix: np.ndarray, scl, d: int, noise_std: float) -> tuple:
    """One level's reading of each block from its pooled energies: the noise's energy
    subtracted, the ratio ``q`` read through ``tab``, and readings whose energies fall with
    a slope outside :data:`GAMMA_RANGE` dropped.

    Parameters
    ----------
    tab : TextureTable
        The level's table.
    sums, npix : numpy.ndarray
        ``(3, n)`` pooled energies and ``(n,)`` pooled pixel counts (:func:`_level_sums`).
    scl : tuple of float
        The level's scales (plane px); ``d`` its pyramid plane.
    noise_std : float
        The image's noise std (luminance units).

    Returns
    -------
    (sigma, eps, gamma, loud, below, beyond)
        Per block: the reading (px, NaN where none), its predicted relative std, the slope
        the energies' fall implies, whether every scale is above :data:`NOISE_FLOOR` times
        the noise's energy, and whether the ratio is below / beyond the table.
    """
    f = 2**d
    noise = np.array([_noise_gain(t, d) for t in scl]) * float(noise_std) ** 2
    sig = sums - npix[None, :] * noise[:, None]
    loud = np.all(sig >= NOISE_FLOOR * npix[None, :] * noise[:, None], axis=0) & (npix > 0)
    q = np.where(loud, _q(sig), np.nan)
    est, below, beyond = tab.invert(q)
    # the slope the energies' fall implies at that blur, E(t1)/E(t2) = ((s + t2^2) /
    # (s + t1^2))^gamma (s on the plane, the pyramid's blur added): a fall that no
    # power law of GAMMA_RANGE gives (a ratio of two tiny differences, under a blur far
    # beyond the level) is no reading
    with np.errstate(invalid="ignore", divide="ignore"):
        sp = (est * est + (4.0**d - 1.0) / 3.0 * PYRDOWN_VAR) / float(f * f)
        gam = np.log(sig[1] / sig[2]) / np.log((sp + scl[2] ** 2) / (sp + scl[1] ** 2))
        est = np.where((gam >= GAMMA_RANGE[0]) & (gam <= GAMMA_RANGE[1]), est, np.nan)
    return est, tab.precision(est, npix), gam, loud, below, beyond


def _usable_levels(levels, tables, lest: np.ndarray, leps: np.ndarray, lgam: np.ndarray) -> np.ndarray:
    """``(levels, n)`` bool: the readings that enter the blend. A reading is usable where it
    is finite and its relative std at most :data:`TEXTURE_MAX_EPS`, except (a) the finest
    level's where its energies fall more slowly than the next level's imply and that level
    reads a blur past :data:`FOLD_ONSET` of the finest level's largest scale (a disc's side
    lobes: a fold), and (b) a level's where a coarser one reads beyond its table."""
    use = np.isfinite(lest) & (leps <= TEXTURE_MAX_EPS)
    if len(levels) >= 2:
        # the finest level's energies fall more slowly with scale than the next level's,
        # where that one reads precisely, imply (a lower gamma): scales below a disc's radius
        # see its side lobes, a fold
        with np.errstate(invalid="ignore"):
            wide = use[1] & (lest[1] > FOLD_ONSET * levels[0][1][2] * 2.0 ** levels[0][2])
            use[0] &= ~(wide & (lgam[0] < FOLD_GAMMA_RATIO * lgam[1]))
    # the ranges nest: a level whose coarser neighbour reads a blur beyond what the level's
    # table uses does not see that blur (a disc's ratio turns back past its range: a fold)
    for il in range(len(levels) - 2, -1, -1):
        tab = tables[il]
        top = tab.precise_range()[1]
        coarse = use[il + 1:] & (lest[il + 1:] > top)
        use[il] &= ~np.any(coarse, axis=0)
    return use


def _blend_blocks(levels, use: np.ndarray, lest: np.ndarray, leps: np.ndarray) -> tuple:
    """The usable readings of each block blended in log blur with inverse-variance weights.

    Returns
    -------
    (sigma, eps, level, misfit, found)
        Per block: the blend (px), its relative std (inf where none), the level weighing most
        (index into the prepared pairs), the weighted std of the levels' log sigma (NaN with
        fewer than two levels) and whether any level weighs.
    """
    wgt = np.where(use, 1.0 / np.maximum(leps, 1e-6) ** 2, 0.0)
    wsum = wgt.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        logs = np.where(use, np.log(np.where(use, lest, 1.0)), 0.0)
        sigma = np.where(wsum > 0, np.exp((wgt * logs).sum(axis=0) / wsum), np.nan)
        eps = np.where(wsum > 0, 1.0 / np.sqrt(wsum), np.inf)
        # how far the levels disagree: the weighted std of log sigma (the edge blend's misfit),
        # reported (BlurMap.misfit), not a gate: the levels also disagree where the PSF is not
        # the model's (a real lens), and a gate on it took the fpd-xp005 far side from rho
        # 0.999 to 0.990 (docs/lines_and_texture.md)
        dev = np.where(use, logs - np.log(np.where(wsum > 0, sigma, 1.0))[None, :], 0.0)
        nuse = use.sum(axis=0)
        misfit = np.where(nuse >= 2, np.sqrt((wgt * dev * dev).sum(axis=0) / np.maximum(wsum, 1e-300)), np.nan)
    best = np.argmax(wgt, axis=0)
    level = np.where(wsum > 0, np.array([j for j, _, _ in levels])[best], -1)
    return sigma, eps, level, misfit, wsum > 0


def fill_blocks(prep, block: int, pyramid: bool, model: PSFModel, grid, sigma, status, level, bmodel,
                misfit, wanted=None) -> None:
    """Give the blocks of :data:`APPLIES_TO` the texture model's reading (modifies the flat
    arrays ``sigma``, ``status``, ``level``, ``bmodel`` and ``misfit`` in place: the misfit
    of a texture block is the weighted std of its levels' log sigma, NaN with one level).
    ``wanted = (r0, r1, c0, c1)`` (rows and columns of ``prep``'s grid): only those blocks
    are read (a window of :func:`blurlib.mean_blur`; the others keep the edge models' status).

    A block with a reading becomes VALID with model TEXTURE; one whose ratio is outside every
    level's table BELOW_RANGE or BEYOND_RANGE; one with readings none precise enough
    UNSTABLE; one whose energy is at the noise floor keeps its status (its reason stands).
    """
    where = np.isin(status, np.array([int(s) for s in APPLIES_TO], status.dtype))
    if wanted is not None:
        keep = np.zeros((prep.nby, prep.nbx), bool)
        keep[wanted[0]:wanted[1], wanted[2]:wanted[3]] = True
        where &= keep.ravel()
    if not where.any():
        return
    if MAX_STEP_SHARE < 1.0:
        # where the edge models read most of the neighbourhood, its energy is theirs: isolated
        # edges at the spacing of a pattern (a checkerboard's corners), not a texture
        nby, nbx = (prep.nby, prep.nbx)
        k = pool_radius(block)
        read = pool_sums((status == BlockStatus.VALID).astype(float)[None, :], k, nby, nbx)[0]
        every = pool_sums(np.ones((1, status.size)), k, nby, nbx)[0]
        where &= read <= MAX_STEP_SHARE * every
        if not where.any():
            return
    # where the edge models read, in the pooled neighbourhood, a blur beyond the coarsest
    # texture level's table, a texture reading could be a fold (a disc's ratio turns back
    # past a level's range): no reading there
    top = max(t.precise_range()[1] for t in _tables_of(prep, pyramid, model))
    with np.errstate(invalid="ignore"):
        far = ((status == BlockStatus.VALID) & (sigma > top)).astype(float)[None, :]
    where &= pool_sums(far, pool_radius(block), prep.nby, prep.nbx)[0] == 0
    if not where.any():
        return
    rd = measure_blocks(prep, block, pyramid, model, grid, blocks=where)
    ok = where & np.isfinite(rd["sigma"])
    sigma[ok] = rd["sigma"][ok]
    status[ok] = BlockStatus.VALID
    level[ok] = rd["level"][ok]
    bmodel[ok] = BlockModel.TEXTURE
    misfit[ok] = rd["misfit"][ok]
    rest = where & ~ok & ~rd["noisy"]
    status[rest & rd["below"]] = BlockStatus.BELOW_RANGE
    status[rest & rd["beyond"]] = BlockStatus.BEYOND_RANGE
    status[rest & ~rd["below"] & ~rd["beyond"] & rd["unstable"]] = BlockStatus.UNSTABLE
