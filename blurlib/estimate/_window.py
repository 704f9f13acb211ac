"""The window of :func:`blurlib.mean_blur` (and the monitor) at the default settings, planned once
per frame shape.

Part of :mod:`blurlib.estimate`. A monitor, a video or a folder of frames measures the same
window on frames of one shape with the same settings, frame after frame. What depends only on
that (the window's block grid, each level's plane, rectangles, kernels, inversion table and
constants: :func:`.scales._level_plan`) is worked out once, after a first call made the normal
way (:func:`blurlib.estimate.pipeline.window_blur_map`, which also checks the window);
later frames run only the per-frame work: the luminance, its noise and grey-level span, the
pyramid, one compiled call per level, the blending and the classification, the same functions
on the same values as the normal path, so the map is the same bit for bit
(``tests/test_kernels.py``, ``scripts/compare_maps.py``). Only the analytic (Gaussian) model
at the default levels without the line model takes this path; everything else (and a first
frame) goes the normal way. docs/realtime.md, "How the fast path works".
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .blurmap import BlockStatus, BlurMap, _block_models, _classify_blocks, _resolve_window
from .derivatives import ALONG_EDGE, PYRDOWN_VAR, _Plane, _Pyramid, _pyramid_depth
from .frame import Frame
from .luminance import _contrast
from .scales import DEFAULT_LEVELS, _blend_levels, _level_plan, _pool_radius, _run_level_plan
from .settings import EstimatorSettings

_PLANS: dict = {}
#: Frames each plan has measured (for the JPEG check of frames whose noise is not given).
_SEEN: dict = {}
#: A planned frame whose noise is not given is checked for JPEG (:func:`.jpeg.jpeg_steps`)
#: every this many frames; the plan's first frame, on the normal path, always is.
JPEG_CHECK_EVERY = 16

# the fields of .scales._LevelReading the blending, the classification and the block models read
_Reading = namedtuple("_Reading", "est eps cnt below over beyond model too_fine nofit")

_Plan = namedtuple("_Plan", "grid inner shape levels pairs depths block snr min_edge_pixels precision")


def _plannable(settings: EstimatorSettings) -> bool:
    """Whether these settings take the planned path: the Gaussian at the default levels, exact
    inversion, default pre-smoothing, the pyramid, no line or texture model (the block, the
    SNR, the edge pixels a block needs and the precision are free)."""
    s = settings
    return (s.sigma_a is None and s.sigma_b is None and s.inversion == "exact" and s.presmooth is None
            and s.pyramid and isinstance(s.psf, str) and s.psf == "gaussian" and not s.lines and not s.texture)


def _key(frame: Frame, window, settings: EstimatorSettings):
    # whether the noise is given is in the key (a plan learned from a frame whose noise was
    # estimated has checked that the camera's frames are not JPEG); its value is not
    return (frame.shape, type(window), window, settings, frame.given_noise is not None)


def window_map(frame: Frame, window, settings: EstimatorSettings):
    """``(map, window in its coordinates)`` as :func:`blurlib.estimate.pipeline.window_blur_map`
    gives them, by a plan made earlier; None when there is none for this frame shape, window
    and settings (the caller goes the normal way, then :func:`learn`)."""
    if len(_PLANS) == 0 or not _plannable(settings):
        return None
    try:
        key = _key(frame, window, settings)
        plan = _PLANS.get(key)
    except TypeError:  # an unhashable window: the normal way
        return None
    if not plan:
        return None
    # _prepare's per-frame part: the noise (the frame's luminance and clipped pixels are the door's)
    lum = frame.lum
    if frame.given_noise is not None:
        noise = frame.given_noise
    else:
        # the first frame (the normal path) was checked for JPEG; then every JPEG_CHECK_EVERY-th
        # (about 1 ms a grey VGA frame: not every frame's cost, but a stream that turns JPEG is told)
        n_seen = _SEEN.get(key, 0) + 1
        _SEEN[key] = n_seen
        noise = frame.noise(check_jpeg=n_seen % JPEG_CHECK_EVERY == 0)
    contrast = _contrast(lum)
    sat = None if frame.clipped is None else frame.clipped.astype(np.uint8)
    planes = _Pyramid(lum, sat, noise)
    g = plan.grid
    nb = (g[1] - g[0]) * (g[3] - g[2])
    had_sat = np.zeros(nb, bool)
    had_unstable = np.zeros(nb, bool)
    had_ambiguous = np.zeros(nb, bool)
    readings = []
    # scales._measure_levels and scales._gaussian_level, level by level
    for d, lplan in zip(plan.depths, plan.levels):
        pl = planes.get(d)
        hs, hu, ha, cnt, mc2, ok, r, est, eps, below, over = _run_level_plan(lplan, pl, contrast, plan.snr)
        had_sat |= hs
        had_unstable |= hu
        had_ambiguous |= ha
        model = np.where(ok & np.isfinite(est), 1, 0).astype(np.int8)  # BlockModel.STEP / NONE
        readings.append(_Reading(est, eps, cnt, below, over, None, model, None, None))
    # _blur_map_impl from here on
    w, blended, misfit = _blend_levels(readings, plan.pairs, plan.min_edge_pixels, plan.precision)
    cnt = np.stack([rd.cnt for rd in readings])
    below = np.stack([rd.below for rd in readings])
    over = np.stack([rd.over for rd in readings])
    sigma, status, level, n_edge = _classify_blocks(w, blended, cnt, below, over, had_sat, had_unstable,
                                                    had_ambiguous, plan.min_edge_pixels)
    bmodel = _block_models(readings, w, status)
    shape = (g[1] - g[0], g[3] - g[2])
    # _window_map's slice: the window's blocks
    r0, r1, c0, c1 = plan.inner
    i = slice(r0 - g[0], r1 - g[0])
    j = slice(c0 - g[2], c1 - g[2])
    block = plan.block
    bm = BlurMap(
        sigma=sigma.reshape(shape)[i, j],
        status=status.reshape(shape)[i, j],
        level=level.reshape(shape)[i, j],
        n_edge=n_edge.reshape(shape)[i, j],
        block=block,
        image_shape=((r1 - r0) * block, (c1 - c0) * block),
        levels=plan.pairs,
        inversion="exact",
        noise_sigma=noise,
        psf="gaussian",
        misfit=np.where(status == BlockStatus.VALID, misfit, np.nan).reshape(shape)[i, j],
        model=bmodel.reshape(shape)[i, j],
    )
    return bm, (0, 0, bm.image_shape[1], bm.image_shape[0])


def learn(frame: Frame, window, settings: EstimatorSettings, grid, inner) -> None:
    """After a normal :func:`blurlib.estimate.pipeline.window_blur_map` call that measured
    ``grid`` (with the window's blocks ``inner``): the plan for the next frames of this
    shape, window and settings (or a note that they take the normal way)."""
    if not _plannable(settings):
        return
    try:
        key = _key(frame, window, settings)
        if key in _PLANS:
            return
    except TypeError:
        return
    if len(_PLANS) > 64:  # many shapes or windows: start over rather than grow
        _PLANS.clear()
        _SEEN.clear()
    block, snr, min_edge_pixels = settings.block, settings.snr, settings.min_edge_pixels
    H, W = frame.shape
    _resolve_window(window, (H, W))
    # the geometry of scales._measure_levels for this grid: a stand-in for each pyramid plane
    # (_Pyramid's shapes, cv2.pyrDown's (n + 1) // 2, and blur; no pixels: a zero-stride view,
    # since allocating and freeing whole planes here, once, was seen to change how the memory
    # allocator served the per-call planes ever after, with a page fault per 4 KiB each call)
    plane_of = {0: _Plane(np.broadcast_to(np.float32(0.0), (H, W)), 0, 0.0, None, 1.0)}
    prep = namedtuple("_Geometry", "nby nbx inversion")(grid[1] - grid[0], grid[3] - grid[2], "exact")
    active = (inner[0] - grid[0], inner[1] - grid[0], inner[2] - grid[2], inner[3] - grid[2])
    levels, depths = [], []
    for a, b in DEFAULT_LEVELS:
        sc = (a / 2.0, a, b)
        d = _pyramid_depth(sc)
        f = 2.0**d
        scl = tuple(t / f for t in sc)
        if d in depths or float(scl[1]) == float(ALONG_EDGE):  # not one call per level
            _PLANS[key] = False
            return
        k_pool = _pool_radius(block, f)
        r0, r1, c0, c1 = active
        act = (max(0, r0 - k_pool), min(prep.nby, r1 + k_pool), max(0, c0 - k_pool), min(prep.nbx, c1 + k_pool))
        for dd in range(1, d + 1):
            if dd not in plane_of:
                prev = plane_of[dd - 1]
                shape = ((prev.shape[0] + 1) // 2, (prev.shape[1] + 1) // 2)
                plane_of[dd] = _Plane(np.broadcast_to(np.float32(0.0), shape), dd,
                                      prev.prefilter_var + PYRDOWN_VAR * 4.0 ** (dd - 1), None, 1.0 / 2.0**dd)
        pl = plane_of[d]
        levels.append(_level_plan(pl, scl, d, (a, b), f, block, prep, snr, min_edge_pixels, (grid[0], grid[2]),
                                  act, k_pool))
        depths.append(d)
    _PLANS[key] = _Plan(tuple(grid), tuple(inner), (H, W), tuple(levels), tuple(DEFAULT_LEVELS), tuple(depths),
                        block, snr, min_edge_pixels, settings.precision)
