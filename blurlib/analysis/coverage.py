"""Coverage and accuracy of the blur estimator on thin lines, gratings and natural texture.

The measurements behind ``scripts/texture_table.py`` and notebook 13 (the targets of the
issue on thin lines and texture). Three kinds of input:

* **bars and gratings** (:func:`bar_grating_rows`): :func:`blurlib.simulate.patterns.bar` and
  :func:`blurlib.simulate.patterns.grating`, exact erf images of a Gaussian-blurred bar of width
  ``w`` (or a square wave of half-period ``w``), any orientation and sub-pixel offset, 130 grey
  levels, noise std 1, 8-bit. A block is *on the structure* when the bar's centre line passes
  within ``w / 2 + 4`` px of the block centre (every interior block for a grating); blocks
  within 16 px of the border are left out (the estimator's derivative filters need a margin).
* **natural textures** (:func:`texture_rows`): photographs and textures bundled with
  scikit-image (no download), or a user's own photograph (:func:`load_texture`;
  :func:`scene_summary` and ``blurlib scene`` score it against the real-scene targets),
  printed as a :class:`blurlib.simulate.camera.TextureTarget` at two texels per pixel and rendered by
  :func:`blurlib.simulate.camera.render` with a Gaussian or a disc PSF of moment-matched sigma
  ``sigma`` (the disc's diameter is ``4 sigma``), the camera's 0.4 px floor and its sensor
  noise, and measured with the estimator's default (Gaussian) model in both cases, so that
  before and after are measured alike (docs/lines_and_texture.md). The truth is the frame's
  ``sigma_total_px`` (PSF, floor and pixel box in quadrature). The estimate of a 64 x 64 patch is the median of its valid
  blocks. The scene's own blur (the photograph's, and a spectrum that falls faster than a
  power law at the finest scales: 0.7-1.2 px for most textures) is not in the truth: it makes
  the smallest sigmas read high (:func:`scene_floor` measures it and takes it out).
The real frames' studies (the fpd-xp005 focal sweep) are ``scripts/studies.py``; the figures
of these measurements are :mod:`blurlib.plotting`'s (``plot_coverage``, ``plot_scene``, ...).

Nothing here asserts: the functions measure and return tables (pandas DataFrames).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import replace

import cv2
import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from ..collision.filters import moving_average
from ..collision.looming import looming
from ..estimate import BlockModel, BlockStatus, JPEGWarning, blur_map, measure_noise
from ..estimate.models import DISC, _disc_radius
from ..estimate.texture.window import TextureTracker
from ..io.datasets import read_image
from ..io.images import bit_depth
from ..simulate.camera import TextureTarget, render
from ..simulate.optics import magnification, paper_camera
from ..simulate.patterns import bar, grating, random_phase_texture
from .experiment import _blur_row, looming_table, summarise

__all__ = [
    "DEV_TEXTURES",
    "HELD_OUT_TEXTURES",
    "MORE_TEXTURES",
    "BUNDLED_TEXTURES",
    "load_texture",
    "disc_structure",
    "bar_grating_rows",
    "render_texture",
    "texture_rows",
    "summarise_textures",
    "patch_rank_correlation",
    "scene_floor",
    "scene_summary",
    "approach_frames",
    "texture_approach",
    "texture_approach_summary",
    "grating_bound",
    "spectral_slope",
    "random_texture_rows",
    "blur_map_pair",
    "coverage_table",
]

#: scikit-image images used to develop the estimator (bundled, no download).
DEV_TEXTURES = ("camera", "brick", "grass", "gravel", "text")
#: Held out: measured and reported, never used to choose anything.
HELD_OUT_TEXTURES = ("astronaut", "coffee", "chelsea", "rocket", "page", "coins")
#: More bundled images, first measured after every choice of the models was made (a third
#: check; ``texture_table.py --images``, ``blurlib scene``). ``clock`` is a motion-blurred
#: photograph, ``retina`` has a black surround, ``hubble_deep_field`` is stars on black.
MORE_TEXTURES = ("moon", "cell", "clock", "immunohistochemistry", "retina", "hubble_deep_field")
#: Every name :func:`load_texture` takes as a bundled image (anything else is a file).
BUNDLED_TEXTURES = DEV_TEXTURES + HELD_OUT_TEXTURES + MORE_TEXTURES
#: The issue's targets for a real scene's focal sweep: the share of patch estimates finite,
#: and the per-patch rank correlation of blur with defocus (median over the patches).
SCENE_FINITE, SCENE_RHO = 0.8, 0.9

#: Patch side (px) of the natural-texture measurement.
PATCH = 64
#: Texels per camera pixel when a texture is printed (the photograph's own blur is halved).
TEXELS_PER_PX = 2.0
#: Border (px) of a bar or grating image whose blocks are not scored.
BORDER = 16


def _estimate_kwargs(psf: str) -> dict:
    """The estimator's PSF model for images rendered with ``psf``: the Gaussian (its default)
    for both, so that before and after and last round's rows are measured alike (with
    ``psf="disc"`` the line model reads disc textures worse: mostly NaN at its folds,
    docs/lines_and_texture.md)."""
    return {}


# --- bars and gratings ------------------------------------------------------------------------
def _structure_mask(shape, block, kind, width, theta, offset) -> np.ndarray:
    h, w = shape
    nby, nbx = h // block, w // block
    cy = (np.arange(nby) + 0.5) * block
    cx = (np.arange(nbx) + 0.5) * block
    yy, xx = np.meshgrid(cy, cx, indexing="ij")
    interior = (
        (yy - block / 2 >= BORDER) & (yy + block / 2 <= h - BORDER)
        & (xx - block / 2 >= BORDER) & (xx + block / 2 <= w - BORDER)
    )
    if kind == "grating":
        return interior
    d = (xx - (w - 1) / 2) * math.cos(theta) + (yy - (h - 1) / 2) * math.sin(theta) - offset
    return interior & (np.abs(d) <= width / 2 + 4.0)


def disc_structure(kind: str, sigma: float, width: float, shape=(160, 160), *, theta: float = 0.0,
                   offset: float = 0.0, low: float = 60.0, amplitude: float = 130.0, noise: float = 1.0,
                   seed=None) -> np.ndarray:
    """A dark bar (``kind="bar"``) or a square-wave grating of half-period ``width`` (px)
    blurred by the defocus disc of moment-matched ``sigma`` (px) seen through square pixels:
    the disc model's exact edge (:data:`blurlib.estimate.models.DISC`, pixel aperture at the
    structure's orientation ``theta``) summed over the structure's edges, with the grey
    levels, noise and 8-bit rounding of :func:`blurlib.simulate.patterns.bar`."""

    if kind not in ("bar", "grating"):
        raise ValueError(f"kind must be 'bar' or 'grating', got {kind!r}")
    e = DISC.profile(_disc_radius(sigma), theta)
    h, w = shape
    y, x = np.mgrid[0:h, 0:w].astype(float)
    d = (x - (w - 1) / 2) * math.cos(theta) + (y - (h - 1) / 2) * math.sin(theta) - offset
    if kind == "bar":
        prof = 1.0 - (e(d + width / 2) - e(d - width / 2))
    else:
        span = 0.75 * math.hypot(h, w) + 4.0 * sigma
        n = int(math.ceil(span / width)) + 1
        n += n % 2
        prof = np.zeros(shape)
        for k in range(-n, n + 1):
            prof += (1.0 if k % 2 == 0 else -1.0) * e(d - (-width / 2 + k * width))
    rng = np.random.default_rng(seed)
    img = low + amplitude * prof + (rng.normal(0.0, noise, shape) if noise else 0.0)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def bar_grating_rows(sigmas=(0.5, 1.0, 2.0, 3.0, 4.0), widths=(2.0, 3.0, 4.0, 6.0, 8.0), *,
                     repeats: int = 4, shape=(160, 160), block: int = 16, seed: int = 0,
                     kinds=("bar", "grating"), lines: bool = True, psf: str = "gaussian",
                     texture: bool = False) -> pd.DataFrame:
    """Block estimates on blurred bars and gratings of width ``w >= max(sigma / 2, 2)`` px.

    Parameters
    ----------
    sigmas, widths : sequences of float
        True Gaussian blur and bar width (px); pairs with ``w < max(sigma / 2, 2)`` are skipped.
    repeats : int
        Images per (kind, sigma, w), each with a random orientation and sub-pixel offset.
    shape : (int, int)
        Image size (px).
    block : int
        Block size (px) of :func:`blurlib.blur_map`.
    seed : int
        Seed of ``numpy.random.default_rng`` (orientations, offsets, noise).
    kinds : sequence of {"bar", "grating"}
    lines : bool
        Passed to :func:`blurlib.blur_map` (the line model on or off: after / before).
    psf : {"gaussian", "disc"}
        The blur of the structures (:func:`blurlib.simulate.patterns.bar` / ``grating``, or
        :func:`disc_structure`) and the estimator's model (``blur_map(psf=...)``); sigma is
        the PSF's moment-matched sigma.
    texture : bool
        Passed to :func:`blurlib.blur_map` (the texture model on or off).

    Returns
    -------
    pandas.DataFrame
        One row per scored block: ``kind``, ``sigma``, ``width``, ``truth`` (= sigma), ``est`` (px, NaN if none),
        ``status`` (name), ``model`` (name, when the estimator reports one).
    """
    if psf not in ("gaussian", "disc"):
        raise ValueError(f"psf must be 'gaussian' or 'disc', got {psf!r}")
    rng = np.random.default_rng(seed)
    rows = []
    for kind in kinds:
        if psf == "gaussian":
            make = bar if kind == "bar" else grating
        else:
            def make(s, wd, shape, theta, offset, seed, kind=kind):
                return disc_structure(kind, s, wd, shape, theta=theta, offset=offset, seed=seed)
        for s in sigmas:
            for wd in widths:
                if wd < max(s / 2.0, 2.0):
                    continue
                for _ in range(repeats):
                    theta = float(rng.uniform(0, np.pi))
                    offset = float(rng.uniform(-0.5, 0.5))
                    img = make(s, wd, shape, theta=theta, offset=offset, seed=rng)
                    bm = blur_map(img, block=block, lines=lines, psf=psf, texture=texture)
                    m = _structure_mask(shape, block, kind, wd, theta, offset)
                    model = getattr(bm, "model", None)
                    for i, j in zip(*np.nonzero(m)):
                        rows.append({
                            "kind": kind, "sigma": s, "width": wd, "truth": s, "est": float(bm.sigma[i, j]),
                            "status": BlockStatus(int(bm.status[i, j])).name,
                            "model": _model_name(model, i, j),
                        })
    return pd.DataFrame(rows)


def _model_name(model, i, j) -> str:

    return BlockModel(int(model[i, j])).name


def grating_bound(sigmas=(0.5, 1.0, 2.0, 3.0, 4.0), widths=(2.0, 3.0, 4.0, 6.0, 8.0), *,
                  amplitude: float = 130.0, noise: float = 1.0, block: int = 16) -> pd.DataFrame:
    """What one block of a blurred square-wave grating can tell about its blur, at best.

    A grating of half-period ``w`` (period ``P = 2 w``) and unknown contrast ``A`` is the
    sum of its odd harmonics ``k`` of amplitude ``2 A / (pi k)``; a Gaussian blur ``sigma``
    scales each by ``exp(-2 pi^2 sigma^2 k^2 / P^2)``, so the blur is in the harmonics'
    *ratios* only (blur and contrast trade off on the fundamental alone). With the harmonics
    below the sampling's Nyquist frequency (k / P < 1/2 cycles/px, the axis-aligned case),
    each read over the block's ``block^2`` pixels with noise std ``sqrt(noise^2 + 1/12)``
    (8-bit rounding), the Cramer-Rao bound of the relative std of sigma with ``(A, sigma)``
    unknown is ``crb``; ``a1`` and ``a3`` are the blurred fundamental's and third harmonic's
    amplitudes (grey levels). ``crb`` inf: a single harmonic (no information on sigma).
    """
    rows = []
    na = math.sqrt(noise**2 + 1.0 / 12.0) * math.sqrt(2.0 / block**2)
    for s in sigmas:
        for w in widths:
            if w < max(s / 2.0, 2.0):
                continue
            P = 2.0 * w
            ks = [k for k in range(1, 200, 2) if k / P < 0.5]
            amp = {k: 2.0 * amplitude / (math.pi * k) * math.exp(-2.0 * math.pi**2 * s**2 * k**2 / P**2) for k in ks}
            J = np.zeros((2, 2))
            for k in ks:
                g = np.array([amp[k], -4.0 * math.pi**2 * s * k**2 / P**2 * amp[k]])
                J += np.outer(g, g) / na**2
            crb = math.inf
            if len(ks) > 1 and np.linalg.cond(J) < 1e14:
                crb = math.sqrt(max(np.linalg.inv(J)[1, 1], 0.0)) / s
            rows.append({"sigma": s, "width": w, "a1": amp[1], "a3": amp.get(3, 0.0),
                         "harmonics": len(ks), "crb": crb})
    return pd.DataFrame(rows)


def spectral_slope(image, f_lo: float = 0.02, f_hi: float = 0.12) -> float:
    """Slope ``beta`` of the radially averaged power spectrum ``f^-beta`` of ``image``
    between ``f_lo`` and ``f_hi`` cycles/px (a Hann-windowed square crop, log-log fit)."""
    img = np.asarray(image, float)
    n = min(img.shape)
    img = img[:n, :n] - img[:n, :n].mean()
    img = img * np.outer(np.hanning(n), np.hanning(n))
    P = np.abs(np.fft.fft2(img)) ** 2
    f = np.hypot(np.fft.fftfreq(n)[None, :], np.fft.fftfreq(n)[:, None])
    edges = np.geomspace(f_lo, f_hi, 12)
    lf, lp = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (f >= a) & (f < b)
        if sel.any():
            lf.append(math.log(f[sel].mean()))
            lp.append(math.log(P[sel].mean()))
    return float(-np.polyfit(lf, lp, 1)[0])


def random_texture_rows(betas=(1.0, 1.5, 2.0, 2.5, 3.0), sigmas=(1.0, 2.0, 4.0), *, seed: int = 0,
                        lines: bool = True, texture: bool = False) -> pd.DataFrame:
    """``blur_map`` on :func:`random_phase_texture` per spectral slope and sigma: fraction of
    valid blocks and median estimate / sigma (the read factor of a texture without edges), and
    the share and read factor of the blocks the texture model read (``texture``)."""
    rows = []
    for b in betas:
        for s in sigmas:
            bm = blur_map(random_phase_texture(b, s, seed=seed), lines=lines, texture=texture)
            v = bm.sigma[bm.valid]
            vt = bm.sigma[bm.model == BlockModel.TEXTURE]
            rows.append({"beta": b, "sigma": s, "finite": float(bm.valid.mean()),
                         "read_factor": float(np.median(v) / s) if v.size else math.nan,
                         "texture_share": float(vt.size / bm.sigma.size),
                         "read_factor_texture": float(np.median(vt) / s) if vt.size else math.nan})
    return pd.DataFrame(rows)


# --- natural textures -------------------------------------------------------------------------
def load_texture(source, *, max_side: int | None = None) -> np.ndarray:
    """A sharp photograph as grey uint8: an image bundled with scikit-image, or your own file.

    Parameters
    ----------
    source : str or os.PathLike
        One of :data:`DEV_TEXTURES`, :data:`HELD_OUT_TEXTURES` or :data:`MORE_TEXTURES`
        (bundled with scikit-image, never downloaded), or the path of an image file
        (:func:`blurlib.read_image`: grey, RGB or RGBA, 8 or 16 bit, or floats in [0, 1]).
        Colour is turned to grey (scikit-image's ``rgb2gray``, alpha dropped). A 16-bit file
        whose values stay below 1024, 4096 or 16384 (a 10-, 12- or 14-bit camera's) is read
        as data of that depth, with a warning: its range fills the 8-bit one as 0-255 do.
    max_side : int or None
        Keep at most this many pixels of each side, the centre (a large photograph renders
        slowly: each camera pixel is two of its pixels, :func:`render_texture`).

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` uint8 grey levels.

    Raises
    ------
    FileNotFoundError
        ``source`` is not a bundled name and no such file exists.
    ValueError
        The file is not a readable image, holds signed integers or floats outside [0, 1], or
        ``max_side`` is not a positive integer.
    """
    # scikit-image lazily: only the scene study needs it (declared in pyproject.toml)
    from skimage.color import rgb2gray
    from skimage.util import img_as_ubyte

    if max_side is not None and (isinstance(max_side, bool) or not isinstance(max_side, (int, np.integer))
                                 or max_side < 1):
        raise ValueError(f"max_side must be a positive integer number of pixels or None, got {max_side!r}")
    if isinstance(source, str) and source in BUNDLED_TEXTURES:
        import skimage.data  # lazily, as above

        img = getattr(skimage.data, source)()
    elif isinstance(source, (str, os.PathLike)):

        p = os.path.expanduser(os.fspath(source))
        if not os.path.exists(p) and not os.path.splitext(p)[1] and os.sep not in p:
            raise FileNotFoundError(
                f"source must be a bundled image ({', '.join(BUNDLED_TEXTURES)})"
                f" or an image file, got {os.fspath(source)!r}: no such file")
        img = read_image(p)
        if img.dtype.kind == "f" and not (np.all(np.isfinite(img)) and img.min() >= 0.0 and img.max() <= 1.0):
            raise ValueError(f"image {p!r} holds floats outside [0, 1] (or NaN): give grey levels as 8 or "
                             "16 bit, or floats in [0, 1]")
        if img.dtype not in (np.uint8, np.uint16, np.bool_) and img.dtype.kind != "f":
            raise ValueError(f"image {p!r} holds {img.dtype} values: give grey levels as unsigned 8 or 16 "
                             "bit, or floats in [0, 1]")
    else:
        raise TypeError(f"source must be a bundled image's name or a path, got {type(source).__name__}")
    scale = None
    if img.dtype == np.uint16:  # a 10-, 12- or 14-bit camera's values in a 16-bit file
        bits = bit_depth(img)
        scale = float(2**bits - 1)
        if bits < 16:
            top = int((img[..., :3] if img.ndim == 3 else img).max())
            warnings.warn(f"image {os.fspath(source)!r} is 16-bit with values up to {top}: read as {bits}-bit "
                          f"data (0-{2**bits - 1} is the full range)", UserWarning, stacklevel=2)
    if max_side is not None:  # the centre, before anything is converted (a large photograph)
        r0 = max((img.shape[0] - max_side) // 2, 0)
        c0 = max((img.shape[1] - max_side) // 2, 0)
        img = img[r0:r0 + max_side, c0:c0 + max_side]
    if scale is not None:
        img = np.minimum(img / scale, 1.0)
    if img.ndim == 3:
        img = rgb2gray(img[..., :3])
    img = img_as_ubyte(img)
    return np.ascontiguousarray(img, dtype=np.uint8)


def render_texture(texture: np.ndarray, sigma: float, psf: str = "gaussian", *, seed: int = 0,
                   noise: bool = True):
    """Render ``texture`` at two texels per pixel through the 25 mm paper camera.

    The frame's side is the texture's halved, rounded down to whole 64 px patches (the top
    left of the texture). ``sigma`` is the PSF's moment-matched sigma (px): a Gaussian's
    std, a disc's radius / 2. ``noise=False`` leaves the sensor's noise out.

    Returns
    -------
    blurlib.simulate.camera.Frame
    """

    rows, cols = texture.shape
    H = int(rows / TEXELS_PER_PX) // PATCH * PATCH
    W = int(cols / TEXELS_PER_PX) // PATCH * PATCH
    if H < PATCH or W < PATCH:
        need = int(PATCH * TEXELS_PER_PX)
        raise ValueError(f"texture of {cols} x {rows} px is too small: one {PATCH} px patch of the frame needs "
                         f"{need} x {need} px of it ({TEXELS_PER_PX:g} texture px per camera px)")
    cam = replace(paper_camera("25mm"), width_px=W, height_px=H)
    s = 1000.0
    mm_per_px = cam.pixel_pitch_mm / float(magnification(cam.lens, s))
    # crop the texture to exactly the frame (two texels per pixel), then print it
    tex = texture[: int(H * TEXELS_PER_PX), : int(W * TEXELS_PER_PX)]
    target = TextureTarget(tex, width_mm=tex.shape[1] / TEXELS_PER_PX * mm_per_px)
    if psf == "gaussian":
        return render(cam, target, s, psf="gaussian", sigma_px=sigma, seed=seed, noise=noise)
    if psf == "disc":
        return render(cam, target, s, psf="disc", blur_circle_px=4.0 * sigma, seed=seed, noise=noise)
    raise ValueError(f"psf must be 'gaussian' or 'disc', got {psf!r}")


def _patch_estimates(bm, H, W):
    """Median of the valid blocks of each 64 x 64 patch (NaN where none), row-major."""
    k = PATCH // bm.block
    sig = np.where(bm.valid, bm.sigma, np.nan)
    ny, nx = H // PATCH, W // PATCH
    p = sig[: ny * k, : nx * k].reshape(ny, k, nx, k).transpose(0, 2, 1, 3).reshape(ny, nx, -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(p, axis=2).ravel()


def jpeg_round_trip(image: np.ndarray, quality: int) -> np.ndarray:
    """``image`` stored as a JPEG of ``quality`` (1-100, OpenCV's encoder) and decoded."""
    if isinstance(quality, bool) or not isinstance(quality, (int, np.integer)) or not 1 <= quality <= 100:
        raise ValueError(f"jpeg quality must be an integer 1-100, got {quality!r}")
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes every uint8 image
        raise ValueError(f"OpenCV could not encode an image of shape {image.shape} as JPEG")
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)


#: Still frames :func:`texture_rows` measures the noise from (``measured_noise``).
NOISE_FRAMES = 5


def unsharp_mask(image: np.ndarray, amount: float, radius: float) -> np.ndarray:
    """``image`` sharpened as a camera's processing does: ``image + amount * (image - G_radius *
    image)`` (a Gaussian of std ``radius`` px), rounded and clipped to its 8-bit range."""
    if not (isinstance(amount, (int, float)) and math.isfinite(amount) and amount >= 0):
        raise ValueError(f"sharpen amount must be a non-negative number, got {amount!r}")
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
        raise ValueError(f"sharpen radius must be a positive number of pixels, got {radius!r}")
    f = np.asarray(image, np.float64)
    return np.clip(np.rint(f + amount * (f - cv2.GaussianBlur(f, (0, 0), radius))), 0, 255).astype(np.uint8)


def texture_rows(names=DEV_TEXTURES, sigmas=(0.5, 1.0, 1.5, 2.0, 3.0, 4.0), psfs=("gaussian", "disc"),
                 *, seed: int = 0, lines: bool = True, texture: bool = False,
                 own_psf: bool = False, jpeg: int | None = None, measured_noise: bool = False,
                 sharpen: tuple | None = None, max_side: int | None = None) -> pd.DataFrame:
    """Patch estimates on natural textures rendered at each sigma and PSF.

    ``names`` are bundled images or image files (:func:`load_texture`, with ``max_side``):
    your own sharp photograph of a scene, rendered at known blurs, shows how the estimator
    reads that scene (``blurlib scene``, :func:`scene_summary`).
    ``lines`` and ``texture`` are passed to :func:`blurlib.blur_map` (the line and the
    texture model on or off); ``own_psf`` measures each render with the estimator's model of
    the PSF that rendered it (``psf="disc"`` for disc renders) instead of the Gaussian;
    ``jpeg`` (a quality, 1-100) stores each render as a JPEG of that quality (OpenCV's
    encoder, 4:2:0 does not apply to grey) and measures what it decodes to, as a phone's
    frames would be; the structured mask is the uncompressed sharpest render's.
    ``measured_noise`` measures each render with ``noise=`` the camera's noise as
    :func:`blurlib.measure_noise` reads it from that render and :data:`NOISE_FRAMES` - 1 more
    of the same scene (other noise seeds, stored the same way): what a user does with a few
    still frames (docs/own-camera.md, "JPEG frames"). ``sharpen = (amount, radius)``
    sharpens each render first (:func:`unsharp_mask`, before any JPEG), as a phone's
    processing does.

    Returns
    -------
    pandas.DataFrame
        One row per 64 x 64 patch: ``texture``, ``psf``, ``sigma`` (the PSF's moment sigma,
        px), ``truth`` (the frame's ``sigma_total_px``), ``patch`` (index), ``est`` (px, NaN
        if no valid block), ``structured`` (the patch's grey-level std in the sharpest render
        without the sensor's noise is above 4 DN: there is something to measure).
    """
    rows = []
    for name in names:
        tex = load_texture(name, max_side=max_side)
        name = name if isinstance(name, str) else str(name)
        for psf in psfs:
            structured = None
            for k, s in enumerate(sorted(sigmas)):
                fr = render_texture(tex, s, psf, seed=seed + k)
                H, W = fr.image.shape
                if structured is None:
                    # the scene's structure: not the sensor's noise, nor the frame's outermost
                    # pixels (they see the wall around the print)
                    img = render_texture(tex, s, psf, seed=seed + k, noise=False).image.astype(float)
                    m = 2 + math.ceil(3.0 * s)  # the PSF's reach (a disc's radius is 2 sigma)
                    img = np.pad(img[m:-m, m:-m], m, mode="edge")
                    ny, nx = H // PATCH, W // PATCH
                    blocks = img[: ny * PATCH, : nx * PATCH].reshape(ny, PATCH, nx, PATCH)
                    structured = (blocks.std(axis=(1, 3)) > 4.0).ravel()
                est_kw = {"psf": psf} if own_psf else _estimate_kwargs(psf)
                def stored(im):
                    if sharpen is not None:
                        im = unsharp_mask(im, *sharpen)
                    return im if jpeg is None else jpeg_round_trip(im, jpeg)

                img = stored(fr.image)
                if measured_noise:  # still frames of the same scene: other noise draws
                    still = [img] + [stored(render_texture(tex, s, psf, seed=seed + k + 1000 * m).image)
                                     for m in range(1, NOISE_FRAMES)]
                    est_kw["noise"] = measure_noise(still)
                with warnings.catch_warnings():
                    # JPEG without noise= is the comparison's point, not news at every render
                    warnings.simplefilter("ignore", JPEGWarning)
                    bm = blur_map(img, lines=lines, texture=texture, **est_kw)
                est = _patch_estimates(bm, H, W)
                for i, e in enumerate(est):
                    rows.append({"texture": name, "psf": psf, "sigma": s,
                                 "truth": fr.sigma_total_px, "patch": i, "est": float(e),
                                 "structured": bool(structured[i])})
    return pd.DataFrame(rows)


def summarise_textures(df: pd.DataFrame, by=("psf", "sigma")) -> pd.DataFrame:
    """Per group: % finite patches (all, and structured ones), median relative error."""
    def agg(g):
        ok = np.isfinite(g["est"])
        rel = np.abs(g["est"][ok] / g["truth"][ok] - 1.0)
        st = g["structured"]
        return pd.Series({
            "finite": float(ok.mean()),
            "finite_structured": float(ok[st].mean()) if st.any() else math.nan,
            "err": float(np.median(rel)) if ok.any() else math.nan,
            "median_est": float(np.median(g["est"][ok])) if ok.any() else math.nan,
            "truth": float(g["truth"].iloc[0]) if g["truth"].nunique() == 1 else math.nan,
            "n": int(len(g)),
        })

    return df.groupby(list(by)).apply(agg, include_groups=False).reset_index()


def patch_rank_correlation(df: pd.DataFrame) -> pd.DataFrame:
    """Per texture and PSF: Spearman rho of each patch's estimate with the true blur over the
    sigma sweep (patches finite at 4 or more sigmas), its median and minimum over patches, and
    the fraction of finite patch estimates over the sweep: the stand-in, on rendered textures,
    for the per-patch rank correlation with defocus on a real focal sweep."""
    out = []
    for (tex, psf), g in df.groupby(["texture", "psf"]):
        rhos = []
        for _, p in g.groupby("patch"):
            ok = np.isfinite(p["est"])
            if ok.sum() >= 4:
                rhos.append(spearmanr(p["est"][ok], p["truth"][ok]).statistic)
        rhos = np.asarray(rhos, float)
        out.append({"texture": tex, "psf": psf, "finite": float(np.isfinite(g["est"]).mean()),
                    "rho_median": float(np.nanmedian(rhos)) if rhos.size else math.nan,
                    "rho_min": float(np.nanmin(rhos)) if rhos.size else math.nan,
                    "n_patches": int(rhos.size)})
    return pd.DataFrame(out)


def scene_floor(df: pd.DataFrame, *, min_others: int = 3) -> pd.DataFrame:
    """Each patch estimate with the patch's own blur floor taken out, the floor measured on
    the patch's *other* blurs (leave one out) with their true blur: an oracle floor, what a
    perfect floor estimate from a sweep would give (a real sequence has to fit it from what
    it knows, the range or the focus positions, as :func:`blurlib.analysis.calibrate.fit_blur_quadrature`
    fits the camera's floor).

    A single frame measures the optics' blur and the scene's own (a texture smoother than a
    power law at the finest scales, the photograph's own blur) together: on the rendered
    textures ``est^2 - truth^2`` is about constant per patch over the sweep
    (docs/lines_and_texture.md, "Small blur: the scene's own floor"). With the floor ``f`` of
    a patch, ``f^2 = max(median(est^2 - truth^2), 0)`` over its other rows, the corrected
    estimate is ``sqrt(max(est^2 - f^2, 0))``, the quadrature form the project already uses
    for the camera's floor.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`texture_rows` (``texture``, ``psf``, ``patch``, ``sigma``, ``truth``,
        ``est``; px).
    min_others : int
        A row gets a corrected estimate only when its patch has at least this many other
        finite rows (else NaN).

    Returns
    -------
    pandas.DataFrame
        ``df``'s finite rows with ``floor`` (px, the floor from the other rows) and
        ``est_corrected`` (px).
    """
    if int(min_others) != min_others or min_others < 1:
        raise ValueError(f"min_others must be an integer >= 1, got {min_others!r}")
    d = df[np.isfinite(df["est"])].copy()
    ex = (d["est"] ** 2 - d["truth"] ** 2).to_numpy()
    floor = np.full(len(d), np.nan)
    keys = d[["texture", "psf", "patch"]].astype(str).agg("|".join, axis=1).to_numpy()
    for key in np.unique(keys):
        idx = np.flatnonzero(keys == key)
        if idx.size - 1 < min_others:
            continue
        for i in idx:
            others = ex[idx[idx != i]]
            floor[i] = math.sqrt(max(float(np.median(others)), 0.0))
    d["floor"] = floor
    d["est_corrected"] = np.sqrt(np.maximum(d["est"].to_numpy() ** 2 - floor**2, 0.0))
    return d


def scene_summary(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """How the estimator read each scene of a :func:`texture_rows` sweep, against the targets
    for a real scene (:data:`SCENE_FINITE`, :data:`SCENE_RHO`).

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`texture_rows` (``texture``, ``psf``, ``sigma``, ``truth``, ``patch``,
        ``est`` in px, ``structured``).

    Returns
    -------
    by_sigma : pandas.DataFrame
        Per ``texture``, ``psf`` and ``sigma``: :func:`summarise_textures`' columns
        (``finite``, ``finite_structured``, ``err``, ``median_est`` and ``truth`` in px).
    by_scene : pandas.DataFrame
        Per ``texture`` and ``psf``: :func:`patch_rank_correlation`'s columns (``finite`` over
        the sweep, ``rho_median``, ``rho_min``, ``n_patches``), ``finite_structured`` (the
        patches with structure only), ``floor_px`` (the scene's own blur, px: the median over
        the patches of ``sqrt(max(est^2 - truth^2, 0))`` at the sweep's smallest blur, where
        it weighs most; NaN where no patch has an estimate there) and ``meets`` (both targets
        met).
    """
    by_sigma = summarise_textures(df, by=("texture", "psf", "sigma"))
    by_scene = patch_rank_correlation(df)
    st = df[df["structured"]]
    fin = st.groupby(["texture", "psf"])["est"].apply(lambda e: float(np.isfinite(e).mean()))
    low = df[df["sigma"] == df["sigma"].min()]
    own = np.sqrt(np.maximum(low["est"] ** 2 - low["truth"] ** 2, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        floor = own.groupby([low["texture"], low["psf"]]).median()
    keys = list(zip(by_scene["texture"], by_scene["psf"]))
    by_scene["finite_structured"] = [float(fin.get(k, math.nan)) for k in keys]
    by_scene["floor_px"] = [float(floor.get(k, math.nan)) for k in keys]
    by_scene["meets"] = (by_scene["finite"] >= SCENE_FINITE) & (by_scene["rho_median"] >= SCENE_RHO)
    return by_sigma, by_scene


#: Estimator settings :func:`texture_approach` compares by default: edge models only, the
#: texture model, and the texture model with the disc's tables.
APPROACH_SETTINGS = {"edges": {}, "texture": {"texture": True}, "texture, disc": {"texture": True, "psf": "disc"}}
#: The label of the tracked window reading (:class:`blurlib.estimate.texture.window.TextureTracker`,
#: Gaussian tables) in :func:`texture_approach`.
TRACKED = "texture, tracked"


def approach_frames(texture="grass", lens: str = "25mm", *, psf: str = "disc",
                    start_mm: float = 1000.0, stop_mm: float = 200.0, step_mm: float = 20.0, seed: int = 0):
    """The frames of the paper's approach with a natural texture as the target.

    The camera (:func:`blurlib.simulate.optics.paper_camera`, focused at ``start_mm``) approaches a
    flat print of ``texture`` in ``step_mm`` steps; the print fills the frame at the start
    (two texels per pixel, as :func:`render_texture`, the frame as large as the texture
    halved) and grows as the camera approaches.

    Parameters
    ----------
    texture : str, os.PathLike or numpy.ndarray
        What :func:`load_texture` takes (a bundled image's name, or an image file), or a grey
        texture (2-D, 0-255): an image resized up makes larger frames of the same scene.
    lens : str
        A preset of :data:`blurlib.simulate.optics.LENS_PRESETS`.
    psf : {"disc", "gaussian"}
        The rendering PSF (the paper's experiment: a disc).
    start_mm, stop_mm, step_mm : float
        The approach (mm).
    seed : int
        Seed of the sensor noise (frame ``i`` uses ``seed + i``).

    Returns
    -------
    iterator of (float, blurlib.simulate.camera.Frame)
        The range (mm) and the frame (``frame.image``, ``frame.sigma_total_px``), each
        rendered when it is reached (the arguments are checked at the call).
    """

    if not start_mm > stop_mm > 0 or not step_mm > 0:
        raise ValueError(f"need start_mm > stop_mm > 0 and step_mm > 0, got start_mm={start_mm!r}, "
                         f"stop_mm={stop_mm!r}, step_mm={step_mm!r}")
    tex = load_texture(texture) if isinstance(texture, (str, os.PathLike)) else np.asarray(texture)
    if tex.ndim != 2:
        raise ValueError(f"texture must be a name, an image file or a 2-D grey image, got an array of shape "
                         f"{tex.shape}")
    H = int(tex.shape[0] / TEXELS_PER_PX) // PATCH * PATCH
    W = int(tex.shape[1] / TEXELS_PER_PX) // PATCH * PATCH
    if H < PATCH or W < PATCH:
        raise ValueError(f"texture of shape {tex.shape} is too small for one {PATCH} px patch")
    cam = replace(paper_camera(lens, focus_mm=float(start_mm)), width_px=W, height_px=H)
    mm_per_px = cam.pixel_pitch_mm / float(magnification(cam.lens, float(start_mm)))
    crop = tex[: int(H * TEXELS_PER_PX), : int(W * TEXELS_PER_PX)]
    target = TextureTarget(crop, width_mm=crop.shape[1] / TEXELS_PER_PX * mm_per_px)
    n = int(math.floor((start_mm - stop_mm) / step_mm + 1e-9)) + 1
    ranges = start_mm - step_mm * np.arange(n)
    return ((float(s), render(cam, target, float(s), psf=psf, seed=seed + i)) for i, s in enumerate(ranges))


def texture_approach(texture="grass", lens: str = "25mm", *, psf: str = "disc",
                     start_mm: float = 1000.0, stop_mm: float = 200.0, step_mm: float = 20.0,
                     settings: dict | None = None, window: float = 0.5, tracked: bool = True,
                     tracked_psf: str = "gaussian", label: str | None = None, seed: int = 0) -> pd.DataFrame:
    """The paper's approach with a natural texture as the target, per frame and estimator.

    The frames of :func:`approach_frames` (the same arguments), each measured with each of
    ``settings`` over the central ``window``.

    Parameters
    ----------
    texture, lens, psf, start_mm, stop_mm, step_mm, seed
        As :func:`approach_frames`.
    settings : dict of str to dict, optional
        Label -> :func:`blurlib.blur_map` keyword arguments (default :data:`APPROACH_SETTINGS`).
    window : float
        Central window (fraction of each side).
    tracked : bool
        Also read each frame's window with the texture model tracked from the frame before
        (setting :data:`TRACKED`: :class:`blurlib.estimate.texture.window.TextureTracker`;
        ``blur_mean`` and ``blur_median`` its blur, ``n_valid_blocks`` the window's blocks
        where it has one, else 0).
    tracked_psf : str
        The tracker's PSF model (its texture tables; default the Gaussian).
    label : str, optional
        The ``texture`` column (default the texture's name; ``"custom"`` for an array).

    Returns
    -------
    pandas.DataFrame
        One row per (setting, frame): ``texture``, ``lens``, ``setting``, ``frame``, ``range_mm``,
        ``sigma_total_px`` (the truth, px), and the columns of
        :func:`blurlib.analysis.experiment.sequence_blur` (``blur_mean`` etc.).
    """

    settings = APPROACH_SETTINGS if settings is None else settings
    name = label if label is not None else (texture if isinstance(texture, str) else "custom")
    tracker = TextureTracker(window, psf=tracked_psf) if tracked else None
    rows = []
    frames = approach_frames(texture, lens, psf=psf, start_mm=start_mm, stop_mm=stop_mm, step_mm=step_mm, seed=seed)
    for i, (s, fr) in enumerate(frames):
        head = {"texture": name, "lens": lens, "frame": i, "range_mm": s, "sigma_total_px": fr.sigma_total_px}
        for label, kw in settings.items():
            rows.append({**head, "setting": label, **_blur_row(fr.image, window, kw)})
        if tracker is not None:
            r = tracker.update(fr.image)
            ok = math.isfinite(r.sigma)
            rows.append({**head, "setting": TRACKED, "blur_mean": r.sigma, "blur_std": math.nan,
                         "blur_median": r.sigma, "n_valid_blocks": r.n_blocks if ok else 0,
                         "n_window_blocks": r.n_blocks, "n_beyond_range": 0})
    return pd.DataFrame(rows)


def texture_approach_summary(df: pd.DataFrame, *, ma_window: int = 15) -> pd.DataFrame:
    """Per setting: frames with a blur, the blur's error and rank correlation with the truth,
    and the looming error of the paper's filters (:func:`blurlib.analysis.experiment.looming_table`,
    :func:`blurlib.analysis.experiment.summarise`) over the frames with a valid blur.

    Returns
    -------
    pandas.DataFrame
        ``texture``, ``lens``, ``setting``, ``valid_frames`` (share), ``blur_err`` (median |blur / truth - 1|),
        ``blur_rho`` (Spearman of blur with the truth over the valid frames),
        ``looming_mae_raw``, ``looming_mae_ma``, ``looming_mae_kalman`` (mean |error| against the
        true looming ``v / R``, 1/frame), and ``cue_mae_raw``, ``cue_mae_ma`` (mean |error| of the
        raw and moving-average looming against those of the true blur, ``sigma_total_px``: what
        a perfect blur estimator gives; near the focus distance blur looms faster than ``v /
        R``, docs/theory.md "The corrected form", so this is the estimator's own error).
    """

    out = []
    for label, g in df.groupby("setting", sort=False):
        g = g.sort_values("frame")
        lt = looming_table(g.reset_index(drop=True), ma_window=ma_window).assign(test=1)
        ok = lt["blur_valid"].to_numpy(bool) & np.isfinite(lt["blur_mean"].to_numpy(float))
        b, t = lt["blur_mean"].to_numpy(float)[ok], lt["sigma_total_px"].to_numpy(float)[ok]
        sm = summarise(lt).set_index("filter")["mean_abs_error"]
        # the cue's own truth: the looming of the true blur, through the same filter
        cue_true = looming(lt["sigma_total_px"].to_numpy(float))
        cue = {"raw": (lt["looming_raw"].to_numpy(float), cue_true),
               "ma": (lt["looming_ma"].to_numpy(float), moving_average(cue_true, ma_window, mode="centred"))}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            cue_mae = {f"cue_mae_{k}": float(np.nanmean(np.abs(a - c))) for k, (a, c) in cue.items()}
        out.append({"texture": g["texture"].iloc[0], "lens": g["lens"].iloc[0], "setting": label,
                    "valid_frames": float(ok.mean()),
                    "blur_err": float(np.median(np.abs(b / t - 1.0))) if ok.any() else math.nan,
                    "blur_rho": float(spearmanr(b, t).statistic) if ok.sum() >= 3 else math.nan,
                    **{f"looming_mae_{f}": float(sm[f]) for f in ("raw", "ma", "kalman")}, **cue_mae})
    return pd.DataFrame(out)


# --- real frames ------------------------------------------------------------------------------


# --- notebook 13: before / after -------------------------------------------------------------
def blur_map_pair(texture: str = "brick", sigma: float = 2.0, psf: str = "gaussian", *, seed: int = 0,
                  before=None, after=None):
    """A rendered natural texture and its blur maps before and after the line model.

    ``before`` and ``after`` are the :func:`blurlib.blur_map` keyword arguments of the two
    maps (default ``{"lines": False}`` and ``{"lines": True}``; the texture model's
    before and after: ``after={"lines": False, "texture": True}``).

    Returns
    -------
    frame : blurlib.simulate.camera.Frame
    table : pandas.DataFrame
        One row per block: ``row``, ``col``, ``sigma_before``, ``sigma_after`` (px, NaN where
        invalid), ``status_before``, ``status_after`` (names), ``model`` (name, after),
        ``truth`` (the frame's ``sigma_total_px``).
    """

    fr = render_texture(load_texture(texture), sigma, psf, seed=seed)
    before = blur_map(fr.image, **({"lines": False} if before is None else before), **_estimate_kwargs(psf))
    after = blur_map(fr.image, **({"lines": True} if after is None else after), **_estimate_kwargs(psf))
    rows, cols = np.indices(before.sigma.shape)
    table = pd.DataFrame({
        "row": rows.ravel(), "col": cols.ravel(),
        "sigma_before": before.sigma.ravel(), "sigma_after": after.sigma.ravel(),
        "status_before": [BlockStatus(int(c)).name for c in before.status.ravel()],
        "status_after": [BlockStatus(int(c)).name for c in after.status.ravel()],
        "model": [BlockModel(int(c)).name for c in after.model.ravel()],
        "truth": fr.sigma_total_px,
    })
    return fr, table


def coverage_table(textures=("brick", "camera"), sigmas=(0.5, 1.0, 2.0, 4.0), psfs=("gaussian", "disc"),
                   bar_sigmas=(0.5, 1.0, 2.0, 4.0), bar_widths=(2.0, 4.0, 8.0), *, repeats: int = 1,
                   seed: int = 0) -> pd.DataFrame:
    """Coverage and error by sigma and model, before and after the line model.

    Returns
    -------
    pandas.DataFrame
        ``input`` (bar, grating, texture/psf), ``lines`` (before/after), ``sigma`` (px),
        ``model`` (the block's model for bars and gratings; ``patch`` for texture patches),
        ``finite`` (fraction of scored blocks or patches with an estimate), ``err`` (median
        relative error of those), ``n`` (blocks or patches scored).
    """
    out = []
    for lines in (False, True):
        tag = "after" if lines else "before"
        bg = bar_grating_rows(bar_sigmas, bar_widths, repeats=repeats, seed=seed, lines=lines)
        for (kind, s), g in bg.groupby(["kind", "sigma"]):
            ok = np.isfinite(g["est"])
            out.append({"input": kind, "lines": tag, "sigma": s, "model": "all",
                        "finite": float(ok.mean()), "n": len(g),
                        "err": float(np.median(np.abs(g["est"][ok] / s - 1))) if ok.any() else math.nan})
            for mdl, gm in g[ok].groupby("model"):
                out.append({"input": kind, "lines": tag, "sigma": s, "model": mdl,
                            "finite": len(gm) / len(g), "n": len(g),
                            "err": float(np.median(np.abs(gm["est"] / s - 1)))})
        tx = texture_rows(textures, sigmas, psfs, seed=seed, lines=lines)
        for (psf, s), g in tx.groupby(["psf", "sigma"]):
            ok = np.isfinite(g["est"])
            rel = np.abs(g["est"][ok] / g["truth"][ok] - 1)
            out.append({"input": f"texture/{psf}", "lines": tag, "sigma": s, "model": "patch",
                        "finite": float(ok.mean()), "n": len(g),
                        "err": float(np.median(rel)) if ok.any() else math.nan})
    return pd.DataFrame(out)


