"""The estimator's run: :func:`blur_map`, :func:`mean_blur` and :func:`psf_fit` take a frame
through the stages in order (docs/CONTRIBUTING.md draws them): the luminance and its noise,
the pyramid planes, per level the edge pixels and their block sums, the inversions, the blend
of the levels and the blocks' classification; the opt-in line and texture models join where
their flags say. The method itself is described in the subpackage's docstring
(:mod:`blurlib.estimate`) and in docs/theory.md.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..io.images import estimator_input
from . import _window
from .blurmap import BlockModel, BlockStatus, BlurMap, WindowStats, _block_models, _classify_blocks, _resolve_window, central_window
from .sensor.defects import DEFECT_THRESHOLD, DefectMap, find_defects, repair_defects
from .sensor.noise import JPEGWarning, jpeg_steps, measure_noise, noise_in_luminance
from .derivatives import ALONG_EDGE, PYRAMID_MIN_SIGMA_A, PYRDOWN_VAR, _Pyramid, _pyramid_depth, using_workers
from .edges import _measure_plane
from .luminance import _check_block, _prepare, as_luminance, noise_sigma
from .models import DISC, GAUSSIAN, PSF_MODELS, PSF_NAMES, SIGMA_MIN, PSFModel, _check_psf, invert_ratio, reblur_ratio
from .psf_tables import model_tables
from .lines import model as line_model
from .texture import model as texture_model
from .texture.window import TextureTracker, WindowTexture, track_texture, window_texture
from .scales import (
    BLEND_OCTAVES,
    BLEND_STEPS,
    DEFAULT_LEVELS,
    TABULATED_LEVELS,
    LEVEL_CENTRE,
    LEVEL_UPPER,
    _blend_levels,
    _invert_level,
    _measure_levels,
    _pool_radius,
    _resolve_levels,
)


@dataclass(frozen=True)
class EstimatorSettings:
    """Settings of :func:`blur_map` (all lengths in pixels).

    Parameters
    ----------
    levels : tuple of (sigma_a, sigma_b)
        Re-blur pairs, finest first.
    presmooth : float or None
        Pre-smoothing sigma (px); None means sigma_a / 2 of each level.
    block : int
        Block size (px) of the map's grid.
    snr : float
        Edge pixels need a middle-scale gradient of at least ``snr`` times its noise std.
    min_edge_pixels : int
        Edge pixels a block needs at a level.
    inversion : {"exact", "approx"}
    psf : str
        PSF model (see :func:`blur_map`).
    lines : bool
        Measure bars and gratings with the line model (see :func:`blur_map`).
    texture : bool
        Measure texture no edge model fits with the texture model (see :func:`blur_map`).
    """

    levels: tuple = DEFAULT_LEVELS
    presmooth: float | None = None
    block: int = 16
    snr: float = 8.0
    min_edge_pixels: int = 4
    inversion: str = "exact"
    lines: bool = False
    texture: bool = False

    psf: str = "gaussian"


def blur_map(
    image,
    sigma_a: float | None = None,
    sigma_b: float | None = None,
    block: int = 16,
    inversion: str = "exact",
    *,
    presmooth: float | None = None,
    snr: float = 8.0,
    min_edge_pixels: int = 4,
    precision: float = 0.05,
    pyramid: bool = True,
    psf: str = "gaussian",
    lines: bool = False,
    texture: bool = False,
    defects=None,
    noise: float | None = None,
    workers: int | None = None,
) -> BlurMap:
    """Per-block blur sigma (px) of an image by the re-blur method of Hu & de Haan.

    Parameters
    ----------
    image : numpy.ndarray
        Grey ``(H, W)``, RGB ``(H, W, 3)`` or RGBA ``(H, W, 4)`` (alpha ignored), of any
        integer or float dtype (see "Input dtypes" in the Notes). RGB is converted to
        luminance (Rec. 601 weights).
    sigma_a, sigma_b : float, optional
        Re-blur scales (px), ``0 < sigma_a < sigma_b``. ``None`` (default) blends the levels
        of :data:`DEFAULT_LEVELS` per block (:data:`TABULATED_LEVELS` for a tabulated ``psf``),
        measuring blur from below 0.5 px to about 3 x 32 px (Gaussian) or 45 px (disc).
    block : int
        Block size (px) of the output grid. Default 16.
    inversion : {"exact", "approx"}
        Exact inversion of the edge model (default) or Hu & de Haan's closed form.
    presmooth : float, optional
        Gaussian pre-smoothing (px) of the image before the ratio; default ``sigma_a / 2``
        per level with the exact inversion, 0 (the original image, differentiated by
        central differences, as published) with the approximate one.
    snr : float
        Edge pixels need a gradient (at ``sigma_a``) of at least ``snr`` times the noise std
        of that gradient; the noise is estimated from the image. Default 8.
    min_edge_pixels : int
        Edge pixels a block needs to be measured. Default 4.
    precision : float
        Scale selection: each block takes the finest level whose predicted relative std
        (from the image's noise and the block's edge strength) is at most ``precision``,
        else the most precise level if within four times that. Default 0.05.

    pyramid : bool
        Run each level whose sigma_a is 4 px or more on a Gaussian pyramid plane (halved
        until sigma_a is 2 plane px), where the same small kernels serve: the estimator is
        scale invariant and the pyramid's own blur is removed in the inversion. Default
        True; False filters the full image at every scale (slower; the same model).
    psf : {"gaussian", "disc"} or PSFModel
        The point-spread function the edges are inverted for: ``"gaussian"`` (default, the
        edge model of Hu & de Haan, inverted in closed form), ``"disc"`` (the uniform
        circle of confusion of a defocused lens, seen through square pixels) or a
        :class:`PSFModel` (e.g. a measured lens, :meth:`PSFModel.from_kernel`). Non-Gaussian
        models are inverted by tables measured with this estimator (docs/psf-models.md):
        shipped for the disc and the default settings, built once per session otherwise
        (seconds to minutes). Whatever the model, ``sigma`` is its moment-matched sigma.
    lines : bool
        Also measure edges that have an opposite edge within reach (bars, thin lines,
        gratings) with the line model of :mod:`blurlib.estimate.lines.model`, instead of marking
        them ``AMBIGUOUS``; :attr:`BlurMap.model` says which model each block used. The
        line tables are those of ``psf`` (the disc's ship with the package). Default False:
        on a real lens (the fpd-xp005 frames) thin lines far from focus read as wide sharp
        bars, too little blur, and the window's mean stops following defocus
        (docs/lines_and_texture.md).
    texture : bool
        Measure the blocks no edge model fits (``AMBIGUOUS``, ``TOO_FINE``: dense texture,
        junctions) with the texture model of :mod:`blurlib.estimate.texture.model`: the ratio of
        the log gradient energies at the level's three scales, pooled over about 80 px,
        which depends on the blur alone for a texture of power-law spectrum, whatever its
        slope (docs/lines_and_texture.md, "The texture model"). Such blocks say
        ``BlockModel.TEXTURE``; every block an edge model reads keeps its value. Its tables
        are those of ``psf``, measured on random textures at first use (about 4 s).
        Default False: it also reads some checkerboard corners (checkerboards of 8-12 px
        blur move from 0.2-0.7 % to 0.6-0.7 % median error), it reads textures with a size
        of their own (bricks) and small blur (below about 1.5 px) high (the scene's own
        apparent blur adds in quadrature: docs/lines_and_texture.md, "Small blur"), and it
        costs extra time (measured by ``make bench``: docs/realtime.md). Under a disc-like lens (``psf="disc"``, or disc-blurred
        frames read with the Gaussian) it holds only to about 4 px: beyond, the disc's
        energy ratio folds and texture blocks read 3-5 px whatever the blur
        (docs/lines_and_texture.md, "Where it fails"). With ``lines=True`` too, the map is
        ``lines=True``'s, and a block it leaves without a value takes the texture model's
        reading of the step-model-only map (one more pass of the edge estimator;
        docs/lines_and_texture.md, "With the line model on").
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective (hot, dead, stuck) pixels, from :func:`find_defects` or a
        bool ``(H, W)`` mask: the image is measured as :func:`repair_defects` repairs it
        (each such pixel the median of its good neighbours). Default None: as it is.
    noise : float, optional
        The image's noise std in its own grey levels (0-255 for uint8, the values of a
        float image), used instead of the estimate from the image itself (its finest
        frequencies: :func:`noise_sigma`). Give it for a JPEG frame, whose compression
        removes those frequencies' noise but not its own errors: the estimate then reads
        4-5 x too low and large blurs from texture read 0.5-0.9 x (docs/own-camera.md,
        "JPEG frames"). :func:`measure_noise` measures it from a few still frames of the
        camera. Default None: the image's own; a JPEG frame (:func:`jpeg_steps`) then
        gives a :class:`JPEGWarning`.
    workers : int, optional
        Threads measuring this one frame (the rows of each pyramid plane in bands, one per
        thread; docs/realtime.md). The map is the same bit for bit for any number. Default
        None: one, or the number a calling :func:`mean_blur` was given.

    Returns
    -------
    BlurMap
        ``sigma`` per block (px), NaN where ``status`` says why.

    Notes
    -----
    See the module docstring for the method; the estimate is valid at edges only, so blocks
    without an edge pixel are NaN with status ``NO_EDGE``.

    Input dtypes (``docs/inputs.md``). uint8 and uint16 keep their full-scale meaning, and a
    pixel at 0 or at the dtype's maximum (in any colour channel) counts as clipped. Every
    other integer dtype (int8-int64, uint32, uint64) is read by value: its pixels must lie
    in 0..65535 and are read as the smallest of uint8 (all <= 255) or uint16 that holds
    them, so they give the same map as those pixels in uint8, bit for bit; a negative value
    or one above 65535 is a ValueError naming the dtype and the range. Floats (float16-64)
    are used as they are, on any scale, with no clipped pixels and no quantisation floor;
    NaN, inf or a magnitude above float32's maximum is a ValueError. Byte order, strides
    and ``numpy.memmap`` do not change the result; bool, complex, object and masked
    arrays are a TypeError.

    References
    ----------
    .. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", ICIP 2006,
           doi:10.1109/ICIP.2006.312411.

    Examples
    --------
    A step edge blurred by a Gaussian of 3 px (8-bit, noise std 1 grey level):

    >>> import numpy as np
    >>> from blurlib.simulate.patterns import step_edge
    >>> img = step_edge(3.0, (128, 128), theta=0.3, seed=0)
    >>> round(float(np.nanmedian(blur_map(img).sigma)), 1)
    3.0
    """
    if defects is not None:
        image = repair_defects(image, defects)
    with using_workers(workers):
        return _blur_map_impl(image, sigma_a, sigma_b, block, inversion, presmooth=presmooth, snr=snr,
                              min_edge_pixels=min_edge_pixels, precision=precision, pyramid=pyramid,
                              measure=_measure_plane, psf=psf, lines=lines, texture=texture,
                              noise=_given_noise(image, noise))


def _given_noise(image, noise):
    """A user's ``noise=`` (grey levels of ``image``) in the estimator's luminance units, or
    None (the image's own estimate)."""
    if noise is None:
        return None
    return noise_in_luminance(image, estimator_input(image), noise)


def _blur_map_impl(image, sigma_a, sigma_b, block, inversion, *, presmooth, snr, min_edge_pixels,
                   precision, pyramid, measure, psf="gaussian", noise=None, contrast=None,
                   lines=False, grid=None, inner=None, texture=False, wanted=None) -> BlurMap:
    """The body of :func:`blur_map`, stage by stage; ``measure`` is the per-plane edge
    measurement (the fast :func:`.edges._measure_plane`, or the loop-by-loop reference in
    :mod:`blurlib.estimate._reference`).

    ``grid = (r0, r1, c0, c1)`` measures only those rows and columns of the block grid (the
    fast measurement only): the map returned covers them, and each block in it whose pooling
    neighbours all lie inside is exactly the whole map's block. ``inner = (r0, r1, c0, c1)``
    (inside ``grid``): only those blocks are wanted; each level measures them and the
    neighbours it pools them with, no more. ``wanted`` (the same, inside ``inner``): the
    blocks the texture model reads (those of a window; ``inner`` adds the neighbours whose
    edge-model statuses it pools).
    """
    # the switches first: a bad one fails before a user PSF's tables are built (minutes)
    if not isinstance(lines, (bool, np.bool_)):
        raise TypeError(f"lines must be True or False, got {lines!r}")
    if not isinstance(texture, (bool, np.bool_)):
        raise TypeError(f"texture must be True or False, got {texture!r}")
    model = _check_psf(psf)
    prep = _prepare(image, sigma_a, sigma_b, block, inversion, presmooth, snr, min_edge_pixels,
                    noise=noise, contrast=contrast, tabulated=not model.analytic)
    if grid is not None:
        r0, r1, c0, c1 = grid
        prep = dataclasses.replace(prep, nby=r1 - r0, nbx=c1 - c0)
        measure = functools.partial(measure, grid0=(r0, c0))
    tables = model_tables(model, prep.pairs, presmooth=presmooth, inversion=inversion, pyramid=pyramid)
    active = None if grid is None or inner is None else (
        inner[0] - grid[0], inner[1] - grid[0], inner[2] - grid[2], inner[3] - grid[2])

    # the line model's pass: with the Gaussian's default levels, a finer level too (lines/model.py),
    # measured on its own: it adds only its precise line and grating readings
    prep_f = None
    ps = 0.0 if presmooth is None and inversion == "approx" else presmooth  # as _prepare resolves it
    if lines and model.analytic and sigma_a is None and sigma_b is None and (
            ps is None or ps < line_model.FINE_LEVEL[0]):
        pairs_f, scales_f = _resolve_levels(*line_model.FINE_LEVEL, ps)
        prep_f = dataclasses.replace(prep, pairs=tuple(pairs_f), scales=list(scales_f))
    levels_l = prep.pairs if prep_f is None else prep_f.pairs + tuple(prep.pairs)

    def edge_models(with_lines: bool):
        readings, flags = _measure_levels(prep, block, snr, min_edge_pixels, pyramid, measure, tables,
                                          lines=(model if with_lines else False), active=active)
        first = None
        below = np.stack([rd.below for rd in readings])
        if with_lines and prep_f is not None:
            fine, _ = _measure_levels(prep_f, block, snr, min_edge_pixels, pyramid, measure, None,
                                      lines=model, active=active)  # its flags are not the map's
            fine = _fine_line_reading(fine[0])
            readings = [fine] + list(readings)
            # the finer level is a block's finest where it reads; elsewhere the first default
            # level is, as without it (its weight below its centre, BELOW_RANGE)
            first = np.where(np.isfinite(fine.est), 0, 1)
            below = np.where(first == 0, fine.below, below[0])[None, :]
        w, blended, misfit = _blend_levels(readings, levels_l if with_lines else prep.pairs, min_edge_pixels,
                                           precision, first=first)
        cnt = np.stack([rd.cnt for rd in readings])
        over = np.stack([rd.over if rd.beyond is None else rd.beyond for rd in readings])
        sigma, status, level, n_edge = _classify_blocks(
            w, blended, cnt, below, over, flags["had_sat"], flags["had_unstable"], flags["had_ambiguous"],
            min_edge_pixels,
        )
        return sigma, status, level, n_edge, _block_models(readings, w, status), misfit

    sigma, status, level, n_edge, bmodel, misfit = edge_models(bool(lines and not texture))
    if texture:  # structure no edge model fits: the texture model (texture/model.py)
        texture_model.fill_blocks(prep, block, pyramid, model, grid, sigma, status, level, bmodel, misfit,
                                  wanted=None if wanted is None else (
                                      wanted[0] - grid[0], wanted[1] - grid[0], wanted[2] - grid[2],
                                      wanted[3] - grid[2]))
    if lines and texture:
        # the line model's map; with the texture model too, the texture model reads where the
        # step model alone leaves a block to it (the pass above) and the line model leaves it
        # without a value (docs/lines_and_texture.md, "With the line model on")
        tex = (bmodel == BlockModel.TEXTURE) & (status == BlockStatus.VALID)
        t_sigma, t_level, t_misfit = sigma, level, misfit
        sigma, status, level, n_edge, bmodel, misfit = edge_models(True)
        take = tex & (status != BlockStatus.VALID)
        sigma[take], misfit[take] = t_sigma[take], t_misfit[take]
        level[take] = t_level[take] + (len(levels_l) - len(prep.pairs))  # index into levels_l
        status[take], bmodel[take] = BlockStatus.VALID, BlockModel.TEXTURE
    shape = (prep.nby, prep.nbx)
    return BlurMap(
        sigma=sigma.reshape(shape),
        status=status.reshape(shape),
        level=level.reshape(shape),
        n_edge=n_edge.reshape(shape),
        block=int(block),
        image_shape=prep.shape if grid is None else (prep.nby * int(block), prep.nbx * int(block)),
        levels=tuple(levels_l if lines else prep.pairs),
        inversion=inversion,
        noise_sigma=prep.noise,
        psf=model.name,
        misfit=np.where(status == BlockStatus.VALID, misfit, np.nan).reshape(shape),
        model=bmodel.reshape(shape),
    )


def _fine_line_reading(rd):
    """The line model's finer level (:data:`.lines.model.FINE_LEVEL`) with only its line and
    grating readings precise to :data:`.lines.model.FINE_MAX_EPS`: its step readings and the less
    precise ones are left out, as if the level had not measured the block."""
    if rd.model is None:
        drop = np.ones(rd.est.shape, bool)
    else:
        with np.errstate(invalid="ignore"):
            drop = (rd.model == BlockModel.STEP) | ~(rd.eps <= line_model.FINE_MAX_EPS)
    none = np.zeros(rd.est.shape, bool)
    return dataclasses.replace(rd, est=np.where(drop, np.nan, rd.est), eps=np.where(drop, np.inf, rd.eps),
                               cnt=np.where(drop, 0, rd.cnt), below=rd.below & ~drop, over=rd.over & ~drop,
                               too_fine=none if rd.too_fine is None else rd.too_fine & ~drop,
                               nofit=none if rd.nofit is None else rd.nofit & ~drop)


def _reblur_filters(image, levels=DEFAULT_LEVELS, pyramid: bool = True) -> None:
    """Only the whole-plane filtering :func:`blur_map` does: luminance, pyramid, and per level
    the along-edge smoothing, the isotropic gradient and the middle-scale derivative.

    For benchmarks: the floor under the estimator's cost (the fine and coarse derivatives are
    read at the edge pixels only, in the measurement). Returns nothing.
    """
    lum, _ = as_luminance(image)
    planes = _Pyramid(lum, None, 0.0)
    for a, b in levels:
        sc = (a / 2.0, a, b)
        d = _pyramid_depth(sc) if pyramid else 0
        pl = planes.get(d)
        pl.derivatives(ALONG_EDGE, sc[1] / 2.0**d, pl.full)


def mean_blur(image, window=None, **kwargs) -> float:
    """Average blur sigma (px) over the valid blocks in a window: the paper's blur measure.

    Parameters
    ----------
    image : numpy.ndarray or BlurMap
        An image (see :func:`blur_map`) or a map already computed.
    window : None, float or (x0, y0, x1, y1)
        ``None``: the central half of the width and height (:func:`central_window`); a float:
        that fraction of each side, centred; a tuple: a rectangle in pixels. Blocks whose
        centre lies inside count.
    **kwargs
        Passed to :func:`blur_map`.

    Returns
    -------
    float
        The mean over valid blocks (px); NaN, with a ``RuntimeWarning`` naming the blocks'
        reasons, when the window has no valid block.

    Notes
    -----
    Only what the window's blocks need is computed: on each pyramid plane the filters and the
    edge measurement run over those blocks (and the neighbours a coarse level pools with) plus
    the reach of that plane's filters; the luminance, its pyramid, the noise and the
    grey-level span are the whole image's. The result equals
    ``blur_map(image).stats(window).mean`` exactly.
    """
    if isinstance(image, BlurMap):
        bm, win = image, window
    else:
        bm, win = _window_map(image, window, kwargs)
    # the mean of BlurMap.stats (its std and median are not needed here)
    m = bm.block_mask(win)
    vals = bm.sigma[m & bm.valid]
    if vals.size == 0:
        codes, counts = np.unique(bm.status[m], return_counts=True)
        why = ", ".join(f"{BlockStatus(int(c)).name}: {int(n)}" for c, n in zip(codes, counts))
        warnings.warn(
            f"mean_blur: no valid block in the window ({int(m.sum())} blocks; {why}); returning NaN",
            RuntimeWarning,
            stacklevel=2,
        )
        return math.nan
    return float(vals.mean())


_BLUR_MAP_KEYS = ("sigma_a", "sigma_b", "block", "inversion", "presmooth", "snr", "min_edge_pixels",
                  "precision", "pyramid", "psf", "lines", "texture", "defects", "noise")


def _window_map(image, window, kwargs):
    """The map of only the blocks a window holds, and the window in its coordinates.

    The window's blocks (those whose centre lies inside) and the neighbours the coarse levels
    pool them with form a sub-grid, measured with the whole image's luminance, pyramid, noise
    and grey-level span (:func:`_blur_map_impl` with ``grid``); the map returned is the
    window's blocks, each exactly as in the whole map. Frames of a shape, window and settings
    seen before take the planned path of :mod:`._window` (the same map, bit for bit).
    """
    if "workers" in kwargs:  # threads for the frame (blur_map's workers): the same map
        kwargs = dict(kwargs)
        with using_workers(kwargs.pop("workers")):
            return _window_map(image, window, kwargs)
    if "defects" in kwargs:  # the repaired frame is what every path measures (None: as it is)
        kwargs = dict(kwargs)
        defects = kwargs.pop("defects")
        if defects is not None:
            image = repair_defects(image, defects)
    planned = _window.window_map(image, window, kwargs)
    if planned is not None:
        return planned
    unknown = set(kwargs) - set(_BLUR_MAP_KEYS)
    if unknown:
        raise TypeError(f"mean_blur got unexpected keyword arguments {sorted(unknown)}")
    given_noise = _given_noise(image, kwargs.get("noise"))  # in the units of the image as given
    as_given = image  # blur_map below takes it so: noise= is in its units, not the rescaled ones
    image = estimator_input(image)  # the dtype rule, as blur_map applies it
    H, W = image.shape[:2]
    x0, y0, x1, y1 = _resolve_window(window, (H, W))
    block = kwargs.get("block", 16)
    _check_block(block, (H, W))
    block = int(block)
    presmooth = kwargs.get("presmooth")
    if presmooth is None and kwargs.get("inversion", "exact") == "approx":
        presmooth = 0.0
    tabulated = not _check_psf(kwargs.get("psf", "gaussian")).analytic
    pairs, _ = _resolve_levels(kwargs.get("sigma_a"), kwargs.get("sigma_b"), presmooth, tabulated)
    pyramid = kwargs.get("pyramid", True)
    k = max(_pool_radius(block, 2 ** (_pyramid_depth((a / 2.0, a, b)) if pyramid else 0)) for a, b in pairs)
    kt = 0
    if isinstance(kwargs.get("texture", False), (bool, np.bool_)) and kwargs.get("texture", False):
        # the texture model pools neighbours whose statuses need the edge model's neighbours
        kt = texture_model.pool_radius(block)
        k = k + kt

    def span(lo, hi, n):
        centres = (np.arange(n // block) + 0.5) * block
        inside = np.nonzero((centres >= lo) & (centres < hi))[0]
        return (int(inside[0]), int(inside[-1]) + 1) if inside.size else None

    rows, cols = span(y0, y1, H), span(x0, x1, W)
    if rows is None or cols is None or kwargs.get("lines", False) is not False:
        # no block in the window (the whole map says why not), or the line model, which
        # measures whole planes (its spacings reach past any block)
        return blur_map(as_given, **kwargs), window
    nby, nbx = H // block, W // block
    grid = (max(0, rows[0] - k), min(nby, rows[1] + k), max(0, cols[0] - k), min(nbx, cols[1] + k))
    sub = _blur_map_impl(
        image, kwargs.get("sigma_a"), kwargs.get("sigma_b"), block, kwargs.get("inversion", "exact"),
        presmooth=kwargs.get("presmooth"), snr=kwargs.get("snr", 8.0),
        min_edge_pixels=kwargs.get("min_edge_pixels", 4), precision=kwargs.get("precision", 0.05),
        pyramid=pyramid, measure=_measure_plane, psf=kwargs.get("psf", "gaussian"), grid=grid,
        inner=(max(grid[0], rows[0] - kt), min(grid[1], rows[1] + kt),
               max(grid[2], cols[0] - kt), min(grid[3], cols[1] + kt)),
        texture=kwargs.get("texture", False), wanted=(rows[0], rows[1], cols[0], cols[1]),
        noise=given_noise,
    )
    i = slice(rows[0] - grid[0], rows[1] - grid[0])
    j = slice(cols[0] - grid[2], cols[1] - grid[2])
    bm = dataclasses.replace(
        sub, sigma=sub.sigma[i, j], status=sub.status[i, j], level=sub.level[i, j],
        n_edge=sub.n_edge[i, j], misfit=sub.misfit[i, j], model=sub.model[i, j],
        image_shape=((rows[1] - rows[0]) * block, (cols[1] - cols[0]) * block),
    )
    _window.learn(image, window, kwargs, grid, (rows[0], rows[1], cols[0], cols[1]))
    return bm, (0, 0, bm.image_shape[1], bm.image_shape[0])


# --- which PSF model fits ---------------------------------------------------------------------
@dataclass(frozen=True)
class PSFFit:
    """How well each PSF model explains a set of frames (:func:`psf_fit`).

    Attributes
    ----------
    models : tuple of str
        Model names, in the order given.
    misfit : tuple of float
        Median over all blocks measured by at least two levels of the per-block misfit
        (``BlurMap.misfit``, a std of log sigma: 0.02 ~ the levels agree to 2 %); NaN when no
        block had two levels.
    n_blocks : tuple of int
        Blocks behind each median.
    sigma : tuple of float
        Median block sigma (px) under each model.
    best : str or None
        The model with the smallest misfit (None if every misfit is NaN).
    """

    models: tuple
    misfit: tuple
    n_blocks: tuple
    sigma: tuple
    best: str | None

    def table(self) -> str:
        """The fit as a small text table, one row per model."""
        rows = [f"{'model':<12} {'misfit':>8} {'blocks':>7} {'median sigma px':>16}"]
        for m, f, n, sg in zip(self.models, self.misfit, self.n_blocks, self.sigma):
            mark = "  <- best" if m == self.best else ""
            rows.append(f"{m:<12} {f:8.4f} {n:7d} {sg:16.3f}{mark}")
        return "\n".join(rows)

    def __str__(self) -> str:
        return self.table()


def psf_fit(images, models=("gaussian", "disc"), **kwargs) -> PSFFit:
    """Which PSF model fits a set of frames: the one whose levels agree best.

    With the right model every level that sees a block measures the same sigma; with a
    wrong one they disagree, by an amount that grows with the blur (a disc read as a
    Gaussian: 10-40 %). For each model the frames are measured with :func:`blur_map` and
    the per-block misfits (``BlurMap.misfit``) of all frames are pooled.

    Parameters
    ----------
    images : numpy.ndarray or sequence of numpy.ndarray
        One image or several (see :func:`blur_map`); blurred frames (a few px) tell models
        apart best, in-focus ones hardly at all.
    models : sequence of str or PSFModel
        The candidates. Default ``("gaussian", "disc")``.
    **kwargs
        Passed to :func:`blur_map` (not ``psf``).

    Returns
    -------
    PSFFit
        Misfit, block count and median sigma per model, and the best model.
    """
    if "psf" in kwargs:
        raise TypeError("psf_fit takes the candidate models in models=, not psf=")
    if isinstance(images, np.ndarray) and images.ndim == 2:
        images = [images]
    elif isinstance(images, np.ndarray) and images.ndim == 3 and images.shape[2] not in (3, 4):
        images = list(images)  # a stack of grey frames
    elif isinstance(images, np.ndarray):
        images = [images]
    images = list(images)
    if not images:
        raise ValueError("images must hold at least one image, got an empty sequence")
    if isinstance(models, (str, PSFModel)):
        models = (models,)
    resolved = [_check_psf(m) for m in models]
    if not resolved:
        raise ValueError("models must name at least one PSF model, got an empty sequence")
    names, fits, counts, sigmas = [], [], [], []
    for model in resolved:
        mis, sig = [], []
        for img in images:
            bm = blur_map(img, psf=model, **kwargs)
            # the texture model's spread between its levels is not the edge levels' misfit
            own = bm.model != BlockModel.TEXTURE if bm.model is not None else True
            v = bm.misfit[np.isfinite(bm.misfit) & own]
            mis.append(v)
            sig.append(bm.sigma[bm.valid])
        mis, sig = np.concatenate(mis), np.concatenate(sig)
        names.append(model.name)
        fits.append(float(np.median(mis)) if mis.size else math.nan)
        counts.append(int(mis.size))
        sigmas.append(float(np.median(sig)) if sig.size else math.nan)
    finite = [i for i, f in enumerate(fits) if math.isfinite(f)]
    best = names[min(finite, key=lambda i: fits[i])] if finite else None
    return PSFFit(tuple(names), tuple(fits), tuple(counts), tuple(sigmas), best)
