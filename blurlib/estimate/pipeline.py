"""The estimator's run: :func:`blur_map`, :func:`mean_blur` and :func:`psf_fit` take a frame
through the stages in order (docs/CONTRIBUTING.md draws them). Each makes one
:class:`.settings.EstimatorSettings` of its settings and one :class:`.frame.Frame` of its image
at the door, and passes those on: the luminance and its noise,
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

from . import _window
from .blurmap import BlockModel, BlockStatus, BlurMap, _block_models, _classify_blocks, _resolve_window
from .derivatives import ALONG_EDGE, _Pyramid, _pyramid_depth, using_workers
from .edges import _measure_plane
from .frame import Frame, _prepare, prepare_frame
from .luminance import _check_block, as_luminance
from .models import PSFModel, _check_psf
from .psf_tables import model_tables
from .lines import model as line_model
from .texture import model as texture_model
from .scales import DEFAULT_LEVELS, _blend_levels, _measure_levels, _pool_radius, _resolve_levels
from .settings import EstimatorSettings, settings_of


def blur_map(image, settings: EstimatorSettings | None = None, *, defects=None, noise: float | None = None,
             workers: int | None = None, **kwargs) -> BlurMap:
    """Per-block blur sigma (px) of an image by the re-blur method of Hu & de Haan.

    Parameters
    ----------
    image : numpy.ndarray
        Grey ``(H, W)``, RGB ``(H, W, 3)`` or RGBA ``(H, W, 4)`` (alpha ignored), of any
        integer or float dtype (see "Input dtypes" in the Notes). RGB is converted to
        luminance (Rec. 601 weights).
    settings : EstimatorSettings, optional
        The estimator's settings as one object; or give them as keyword arguments (below).
    **kwargs
        The estimator's settings by name: ``sigma_a``, ``sigma_b``, ``block`` (default 16
        px), ``inversion``, ``presmooth``, ``snr``, ``min_edge_pixels``, ``precision``,
        ``pyramid``, ``psf`` (``"gaussian"``, ``"disc"`` or a :class:`PSFModel`), ``lines``,
        ``texture``. Each is described, with its default and where it fails, once, in
        :class:`EstimatorSettings`; an unknown name is a TypeError.
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective (hot, dead, stuck) pixels, from :func:`find_defects` or a
        bool ``(H, W)`` mask: the image is measured as :func:`repair_defects` repairs it
        (each such pixel the median of its good neighbours). Default None: as it is.
    noise : float, optional
        The image's noise std in its own grey levels (0-255 for uint8, the values of a
        float image), used instead of the estimate from the image itself (its finest
        frequencies: :func:`noise_sigma`). Give it for a JPEG frame, whose compression
        removes those frequencies' noise but not its own errors: the estimate then reads
        too low and large blurs from texture read low (docs/own-camera.md, "JPEG frames").
        :func:`measure_noise` measures it from a few still frames of the camera. Default
        None: the image's own; a JPEG frame (:func:`jpeg_steps`) then gives a
        :class:`JPEGWarning`.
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
    settings = settings_of(kwargs, "blur_map", settings)
    frame = prepare_frame(image, defects=defects, noise=noise)  # the door: checked and converted once
    with using_workers(workers):
        return _blur_map_impl(frame, settings, _measure_plane)


def _blur_map_impl(frame: Frame, settings: EstimatorSettings, measure, *, noise=None, contrast=None,
                   grid=None, inner=None, wanted=None) -> BlurMap:
    """The body of :func:`blur_map`, stage by stage, on a prepared frame; ``measure`` is the
    per-plane edge measurement (the fast :func:`.edges._measure_plane`, or the loop-by-loop
    reference in :mod:`blurlib.estimate._reference`). ``noise`` and ``contrast`` override the
    frame's own (luminance units).

    ``grid = (r0, r1, c0, c1)`` measures only those rows and columns of the block grid (the
    fast measurement only): the map returned covers them, and each block in it whose pooling
    neighbours all lie inside is exactly the whole map's block. ``inner = (r0, r1, c0, c1)``
    (inside ``grid``): only those blocks are wanted; each level measures them and the
    neighbours it pools them with, no more. ``wanted`` (the same, inside ``inner``): the
    blocks the texture model reads (those of a window; ``inner`` adds the neighbours whose
    edge-model statuses it pools).
    """
    s = settings
    model, block, snr, min_edge_pixels, pyramid = s.model, s.block, s.snr, s.min_edge_pixels, s.pyramid
    lines, texture = s.lines, s.texture
    prep = _prepare(frame, s, noise=noise, contrast=contrast)
    if grid is not None:
        r0, r1, c0, c1 = grid
        prep = dataclasses.replace(prep, nby=r1 - r0, nbx=c1 - c0)
        measure = functools.partial(measure, grid0=(r0, c0))
    tables = model_tables(model, prep.pairs, presmooth=s.presmooth, inversion=s.inversion, pyramid=pyramid)
    active = None if grid is None or inner is None else (
        inner[0] - grid[0], inner[1] - grid[0], inner[2] - grid[2], inner[3] - grid[2])

    # the line model's pass: with the Gaussian's default levels, a finer level too (lines/model.py),
    # measured on its own: it adds only its precise line and grating readings
    prep_f = None
    ps = s.presmooth_used
    if lines and model.analytic and s.sigma_a is None and s.sigma_b is None and (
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
                                           s.precision, first=first)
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
        inversion=s.inversion,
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


def mean_blur(image, window=None, settings: EstimatorSettings | None = None, *, defects=None,
              noise: float | None = None, workers: int | None = None, **kwargs) -> float:
    """Average blur sigma (px) over the valid blocks in a window: the paper's blur measure.

    Parameters
    ----------
    image : numpy.ndarray or BlurMap
        An image (see :func:`blur_map`) or a map already computed (then no settings,
        ``defects``, ``noise`` or ``workers``: the map has been measured).
    window : None, float or (x0, y0, x1, y1)
        ``None``: the central half of the width and height (:func:`central_window`); a float:
        that fraction of each side, centred; a tuple: a rectangle in pixels. Blocks whose
        centre lies inside count.
    settings, **kwargs, defects, noise, workers
        As :func:`blur_map` takes them.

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
        given = sorted(kwargs) + [k for k, v in (("settings", settings), ("defects", defects), ("noise", noise),
                                                 ("workers", workers)) if v is not None]
        if given:
            raise TypeError(f"mean_blur: image is a BlurMap, measured already; it takes no estimator "
                            f"arguments, got {given}")
        bm, win = image, window
    else:
        settings = settings_of(kwargs, "mean_blur", settings)
        frame = prepare_frame(image, defects=defects, noise=noise)
        with using_workers(workers):
            bm, win = window_blur_map(frame, window, settings)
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


def window_blur_map(frame: Frame, window, settings: EstimatorSettings):
    """The map of only the blocks a window holds, and the window in its coordinates.

    ``frame`` is the image at the door (:func:`.frame.prepare_frame`), ``settings`` the
    estimator's. The window's blocks (those whose centre lies inside) and the neighbours the
    coarse levels pool them with form a sub-grid, measured with the whole image's luminance,
    pyramid, noise and grey-level span (:func:`_blur_map_impl` with ``grid``); the map
    returned is the window's blocks, each exactly as in the whole map. Frames of a shape,
    window and settings seen before take the planned path of :mod:`._window` (the same map,
    bit for bit). With the line model (which measures whole planes), or a window that holds
    no block, it is the whole map and the window as given.
    """
    planned = _window.window_map(frame, window, settings)
    if planned is not None:
        return planned
    H, W = frame.shape
    x0, y0, x1, y1 = _resolve_window(window, (H, W))
    block = settings.block
    _check_block(block, (H, W))
    k = max(_pool_radius(block, 2 ** (_pyramid_depth((a / 2.0, a, b)) if settings.pyramid else 0))
            for a, b in settings.pairs)
    kt = 0
    if settings.texture:
        # the texture model pools neighbours whose statuses need the edge model's neighbours
        kt = texture_model.pool_radius(block)
        k = k + kt

    def span(lo, hi, n):
        centres = (np.arange(n // block) + 0.5) * block
        inside = np.nonzero((centres >= lo) & (centres < hi))[0]
        return (int(inside[0]), int(inside[-1]) + 1) if inside.size else None

    rows, cols = span(y0, y1, H), span(x0, x1, W)
    if rows is None or cols is None or settings.lines:
        # no block in the window (the whole map says why not), or the line model, which
        # measures whole planes (its spacings reach past any block)
        return _blur_map_impl(frame, settings, _measure_plane), window
    nby, nbx = H // block, W // block
    grid = (max(0, rows[0] - k), min(nby, rows[1] + k), max(0, cols[0] - k), min(nbx, cols[1] + k))
    sub = _blur_map_impl(
        frame, settings, _measure_plane, grid=grid,
        inner=(max(grid[0], rows[0] - kt), min(grid[1], rows[1] + kt),
               max(grid[2], cols[0] - kt), min(grid[3], cols[1] + kt)),
        wanted=(rows[0], rows[1], cols[0], cols[1]),
    )
    i = slice(rows[0] - grid[0], rows[1] - grid[0])
    j = slice(cols[0] - grid[2], cols[1] - grid[2])
    bm = dataclasses.replace(
        sub, sigma=sub.sigma[i, j], status=sub.status[i, j], level=sub.level[i, j],
        n_edge=sub.n_edge[i, j], misfit=sub.misfit[i, j], model=sub.model[i, j],
        image_shape=((rows[1] - rows[0]) * block, (cols[1] - cols[0]) * block),
    )
    _window.learn(frame, window, settings, grid, (rows[0], rows[1], cols[0], cols[1]))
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


def psf_fit(images, models=("gaussian", "disc"), *, settings: EstimatorSettings | None = None, defects=None,
            noise: float | None = None, **kwargs) -> PSFFit:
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
    settings, defects, noise, **kwargs
        As :func:`blur_map` takes them (each candidate replaces the settings' ``psf``; not
        ``psf=`` by name).

    Returns
    -------
    PSFFit
        Misfit, block count and median sigma per model, and the best model.
    """
    if "psf" in kwargs:
        raise TypeError("psf_fit takes the candidate models in models=, not psf=")
    settings = settings_of(kwargs, "psf_fit", settings)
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
    frames = [prepare_frame(img, defects=defects, noise=noise) for img in images]  # each once, for every model
    names, fits, counts, sigmas = [], [], [], []
    for model in resolved:
        mis, sig = [], []
        by_model = settings.replace(psf=model)
        for frame in frames:
            bm = _blur_map_impl(frame, by_model, _measure_plane)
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
