"""The texture model over a whole window, and tracked from frame to frame.

Part of :mod:`blurlib.estimate` (:func:`window_texture`, :class:`TextureTracker`,
:func:`track_texture`). Per block, the texture model (:mod:`.texture`) pools about 80 px and
reads through three planes; under a defocus disc its finer levels fold past 4-5 px (their
scales see the disc's side lobes, docs/lines_and_texture.md "Where it fails"), and one frame
alone cannot always tell that fold from a photograph's coarse structure. Looming needs only
the blur of one window per frame (the paper's central rectangle), and in an approach the
blur of the last frame is known. This module uses both:

1. **The window's levels.** Each texture level's three gradient energies are summed over
   the window's blocks (those whose centre lies inside, as :func:`blurlib.mean_blur` counts
   them; blocks holding clipped pixels are left out), the noise's energy subtracted (each
   scale must keep at least as much, and :data:`MIN_ENERGY`), and the ratio ``q`` read
   through that level's table (:func:`window_tables`), one plane deeper than per block
   (:data:`WINDOW_MAX_DEPTH`). A level whose predicted relative std is at most
   :data:`.model.TEXTURE_MAX_EPS` is usable; the precision includes how far the reading
   moves with the noise's energy known to :data:`NOISE_ENERGY_ERROR`. (The per-block
   :data:`.model.GAMMA_RANGE` test is not applied: it guards readings of levels far beyond
   their range, which weigh nothing here, and a photograph's spectrum steepening at coarse
   scales fails it where the reading is sound.) Where the finest level that reads says the
   blur is below its table, the window is sharper than any level reads: NaN.
2. **Scale-matched weights.** The usable levels are blended in log-blur with triangular
   weights in ``log2(reference / centre)`` (:data:`WINDOW_LEVEL_CENTRE`: centres 1.5, 3, 6,
   12 px), zero :data:`WINDOW_BLEND_OCTAVES` away (the finest level weighs fully below its
   centre: no finer one takes over), times the inverse variance: a level counts where its
   scales match the blur, so a fine level's fold at a large blur weighs nothing. The weights
   are then taken at the blend itself (:data:`WINDOW_BLEND_STEPS` fixed-point steps), so the
   reading moves smoothly from level to level. Where no usable level matches the blur, NaN
   with the reason (beyond the coarsest level's band, or no matching level precise enough).
3. **The reference.** ``prior``, given; without one, the finest usable level's reading that
   no coarser level's reading puts beyond that level's table (the ranges nest, as per
   block). A single frame is as far from the fold as the block model.
4. **Tracked** (:class:`TextureTracker`), each frame is read about the last frame's own
   reading, and its blur is the last tracked blur times the change its levels read: a
   level's photograph bias is the same from frame to frame, so its change is the blur's and
   passing from level to level makes no step. A tracked sequence follows the blur past the
   single frame's fold, as long as it starts below the fold and changes by well under an
   octave per frame.

The measurements are in docs/lines_and_texture.md, "Tracking a texture's blur"
(``scripts/texture_approach.py``, ``tests/test_texture_window.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..blurmap import _resolve_window
from ..derivatives import _Pyramid
from ..frame import _prepare, check_camera_options, prepare_frame
from ..luminance import _check_block
from ..models import PSFModel, _check_psf
from ..settings import EstimatorSettings
from . import model as _tx

__all__ = ["WINDOW_MAX_DEPTH", "WINDOW_SUPPORT", "WINDOW_BLEND_OCTAVES", "WINDOW_LEVEL_CENTRE",
           "WINDOW_TABLE_SIZE", "WINDOW_TABLE_SIGMAS", "WINDOW_BLEND_STEPS", "NOISE_ENERGY_ERROR", "MIN_ENERGY", "window_tables",
           "WindowTexture", "window_texture", "TextureTracker", "track_texture"]

#: Deepest pyramid plane of the window's levels (levels 0-3: scales to 32 px).
WINDOW_MAX_DEPTH = 3
#: Side (px) of the square the window tables' precisions are measured over (16 px blocks
#: pooled 9 x 9, 144 px: at least this; a reading over other windows scales them by the
#: square root of the pixel counts).
WINDOW_SUPPORT = 128.0
#: Half-width (octaves) of a level's triangular weight about its centre.
WINDOW_BLEND_OCTAVES = 1.0
#: A level's centre, in its middle scale (at full resolution): its weight is zero from
#: twice that, :data:`.model.FOLD_ONSET` times its largest scale, where a disc's side lobes
#: begin to fold its reading (docs/lines_and_texture.md, "Where it fails").
WINDOW_LEVEL_CENTRE = 0.75
#: Side (px) of the window tables' textures: the plane-3 level's scales see frequencies a
#: 512 px texture holds only a few modes of.
WINDOW_TABLE_SIZE = 1024
#: Blurs (px) the window tables are measured at: the per-block tables' spacing, to 48 px
#: (the plane-3 level's range).
WINDOW_TABLE_SIGMAS = tuple(float(v) for v in np.geomspace(0.25, 48.0, 25))
#: Fixed-point steps of the weights, taken at the blend.
WINDOW_BLEND_STEPS = 3
#: Relative error of the noise's energy (the square of the estimated noise std): on 8-bit
#: power-law textures blurred 2-12 px with noise std 0.5-4 the estimate
#: (:func:`blurlib.estimate.noise_sigma`) is 0.85-0.99 of the true std (quantisation
#: included), so its square 0.72-0.98 (``tests/test_texture_window.py``). A level's
#: precision includes how far its reading moves when that much more or less of the noise's
#: energy is subtracted: under a large blur its finest scales hold little more than the
#: noise's energy.
NOISE_ENERGY_ERROR = 0.3
#: Least gradient energy per pixel (luminance units squared, the image's grey levels in
#: [0, 1]) a scale must hold, whatever the noise: a noiseless flat image's round-off is not
#: a texture (1e-8: a gradient of 0.026 grey levels of 8 bits).
MIN_ENERGY = 1e-8


@dataclass(frozen=True)
class WindowTexture:
    """The texture model's reading of one window.

    Attributes
    ----------
    sigma : float
        The blur (moment-matched sigma, px); NaN where there is none (``reason`` says why).
    eps : float
        Its predicted relative std (the weighted levels' precisions; inf where none).
    reference : float
        The blur (px) the final weights are centred on (NaN where none).
    prior : float
        The blur (px) the levels were matched to at the start: the ``prior`` given (in a
        :class:`TextureTracker`, the last frame's own reading); NaN for none.
    level_sigma : tuple of float
        Each level's own reading (px, NaN where none), finest first.
    level_eps : tuple of float
        Their predicted relative stds (inf where none).
    weights : tuple of float
        The levels' weights in the blend (sum 1 where ``sigma`` is finite).
    centres : tuple of float
        The levels' centre scales (px, full resolution).
    n_blocks : int
        Blocks in the window.
    reason : str
        Empty where ``sigma`` is finite, else why it is NaN.
    change : float
        :class:`TextureTracker`: the change of log blur from the last frame the levels read
        (NaN for a frame read alone; then ``sigma`` is the frame's own reading).
    """

    sigma: float
    eps: float
    reference: float
    prior: float
    level_sigma: tuple
    level_eps: tuple
    weights: tuple
    centres: tuple
    n_blocks: int
    reason: str = ""
    change: float = math.nan


def _check_prior(prior) -> float:
    if prior is None:
        return math.nan
    if isinstance(prior, (bool, np.bool_)) or not isinstance(prior, (int, float, np.integer, np.floating)):
        raise TypeError(f"prior must be None or a blur sigma > 0 (px), got {prior!r}")
    p = float(prior)
    if not (math.isfinite(p) and p > 0):
        raise ValueError(f"prior must be None or a finite blur sigma > 0 (px), got {prior!r}")
    return p


def _window_blocks(window, shape, block: int) -> tuple[int, int, int, int]:
    """Block rows and columns ``(r0, r1, c0, c1)`` whose centre lies in ``window``."""
    x0, y0, x1, y1 = _resolve_window(window, shape)
    nby, nbx = shape[0] // block, shape[1] // block

    def span(a, b, n):
        lo = max(0, int(math.ceil(a / block - 0.5)))
        hi = min(n, int(math.ceil(b / block - 0.5)))
        return lo, max(lo, hi)

    r0, r1 = span(y0, y1, nby)
    c0, c1 = span(x0, x1, nbx)
    return r0, r1, c0, c1


def _weights(reference: float, centres: np.ndarray, usable: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Weights of the usable levels about ``reference`` (px): triangular in
    ``log2(reference / centre)``, zero :data:`WINDOW_BLEND_OCTAVES` away (the finest level
    in full below its centre), times the level's inverse variance (``eps`` its relative
    std); all zero where no usable level matches."""
    x = np.log2(reference / centres)
    x[0] = max(float(x[0]), 0.0)
    taper = np.clip(1.0 - np.abs(x) / WINDOW_BLEND_OCTAVES, 0.0, None)
    return np.where(usable, taper / np.where(usable, eps, 1.0) ** 2, 0.0)


def _no_match(reference: float, centres: np.ndarray) -> str:
    """The reason no usable level weighs at ``reference`` (px)."""
    top = float(centres[-1]) * 2.0**WINDOW_BLEND_OCTAVES
    if reference >= top:
        return (f"the blur ({reference:.3g} px) is beyond the coarsest level's band ({top:.3g} px; "
                f"the window is too small for a coarser one)")
    return (f"no level whose scales match the blur ({reference:.3g} px) reads the window precisely "
            f"enough (relative std above {_tx.TEXTURE_MAX_EPS:g})")


def window_tables(model: PSFModel, levels) -> tuple:
    """The window reading's texture tables of ``model`` for ``levels``
    (:func:`.model.texture_tables` with :data:`WINDOW_SUPPORT`, :data:`WINDOW_TABLE_SIZE`
    and :data:`WINDOW_TABLE_SIGMAS`; built at first use, about 10 s, and cached)."""
    return _tx.texture_tables(model, levels, WINDOW_SUPPORT, WINDOW_TABLE_SIZE, WINDOW_TABLE_SIGMAS)


def window_texture(image, window=None, *, prior=None, psf="gaussian", block: int = 16,
                   defects=None, noise=None) -> WindowTexture:
    """The texture model's blur of one window, its levels matched to a reference blur.

    Parameters
    ----------
    image : numpy.ndarray
        An image, as :func:`blurlib.blur_map` takes it.
    window : None, float or (x0, y0, x1, y1)
        As :func:`blurlib.mean_blur`: None the central half of each side, a fraction of each
        side, or a rectangle (px).
    prior : float, optional
        A blur (px) the reading starts from: the previous frame's in a sequence
        (:class:`TextureTracker` passes it). Without one the finest usable level's reading.
    psf : str or PSFModel
        The PSF model whose texture tables read the energies (default the Gaussian).
    block : int
        Block size (px) the window is counted in.
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective pixels (:func:`blurlib.find_defects`): the image is read as
        :func:`blurlib.repair_defects` repairs it. A hot pixel's fine-scale energy reads as
        sharpness (docs/own-camera.md, "Hot, dead and stuck pixels").
    noise : float, optional
        The image's noise std in its grey levels, instead of its own estimate: give it for
        JPEG frames (:func:`blurlib.blur_map`'s ``noise``; docs/own-camera.md, "JPEG frames").

    Returns
    -------
    WindowTexture
        NaN with a reason where the window's texture cannot be read (at the noise floor,
        beyond or below every level's table, no level precise enough).

    Raises
    ------
    TypeError, ValueError
        A bad ``prior``, ``window``, ``psf``, ``block``, ``noise`` or image, naming it.

    Notes
    -----
    The method, and why a sequence is read further than a frame, are in the module
    docstring (:mod:`blurlib.estimate.texture.window`) and docs/lines_and_texture.md,
    "Tracking a texture's blur". The stages: :func:`_prepare_frame` (the frame at the door),
    :func:`_unclipped_blocks`, :func:`_read_window_level` per level, :func:`_unread_reason`,
    :func:`_own_reference` (without a ``prior``) and :func:`_blend_levels`.
    """
    p = _check_prior(prior)
    model: PSFModel = _check_psf(psf)
    prep = _prepare_frame(image, model, block, defects, noise)
    r0, r1, c0, c1 = grid = _window_blocks(window, prep.shape, block)
    n_blocks = (r1 - r0) * (c1 - c0)
    levels = _tx._levels_key(prep.pairs, prep.scales, True, WINDOW_MAX_DEPTH)
    tables = window_tables(model, tuple((scl, d) for _, scl, d in levels))
    centres = np.array([WINDOW_LEVEL_CENTRE * float(scl[1]) * 2.0**d for _, scl, d in levels])
    nl = len(levels)
    est = np.full(nl, np.nan)  # each level's reading (px) and its relative std
    eps = np.full(nl, np.inf)

    def result(sigma, e, ref, w, reason):
        return WindowTexture(float(sigma), float(e), float(ref), p, tuple(float(v) for v in est),
                             tuple(float(v) for v in eps), tuple(float(v) for v in w),
                             tuple(float(c) for c in centres), int(n_blocks), reason)

    def none(reason, ref=math.nan):
        return result(math.nan, math.inf, ref, np.zeros(nl), reason)

    if n_blocks == 0:
        return none("the window holds no block")
    keep = _unclipped_blocks(prep, grid, block)
    if not keep.any():
        return none(f"every block of the window ({n_blocks}) holds clipped pixels")
    planes = _Pyramid(prep.lum, None, 0.0)
    readings = [_read_window_level(planes.get(d).lum, scl, d, tab, block, grid, keep, prep.noise)
                for (_, scl, d), tab in zip(levels, tables)]
    loud, sharp, beyond = (np.array([r[i] for r in readings], bool) for i in range(3))
    est, eps = np.array([r[3] for r in readings], float), np.array([r[4] for r in readings], float)
    if not loud.any():
        return none("the window's texture is at the noise floor at every level")
    usable = np.isfinite(est) & (eps <= _tx.TEXTURE_MAX_EPS)
    reason = _unread_reason(tables, est, usable, loud, sharp, beyond)
    if reason:
        return none(reason)
    ref = p if math.isfinite(p) else _own_reference(tables, est, usable)
    sigma, e, ref, w = _blend_levels(ref, centres, usable, est, eps)
    if w is None:
        return none(_no_match(ref, centres), ref)
    return result(sigma, e, ref, w, "")


def _prepare_frame(image, model: PSFModel, block: int, defects, noise):
    """The frame at the door: its defective pixels repaired (``defects``), the given noise
    std (grey levels) put in luminance units, and the luminance, levels and noise std the
    estimator reads (``frame._prepare``, exact inversion, the default SNR 8 and 4 edge
    pixels)."""
    frame = prepare_frame(image, defects=defects, noise=noise)
    return _prepare(frame, EstimatorSettings(block=block, psf=model))


def _unclipped_blocks(prep, grid, block: int) -> np.ndarray:
    """Flat over the window's blocks (``grid = (r0, r1, c0, c1)``, block rows and columns):
    True where a block holds no clipped pixel (a clipped block's texture is cut off at the
    grey-level limit, so it is left out of the sums)."""
    r0, r1, c0, c1 = grid
    if prep.sat is None:
        return np.ones((r1 - r0) * (c1 - c0), bool)
    clipped = prep.sat[r0 * block:r1 * block, c0 * block:c1 * block]
    return ~clipped.reshape(r1 - r0, block, c1 - c0, block).any(axis=(1, 3)).ravel()


def _read_window_level(lum: np.ndarray, scl, d: int, tab, block: int, grid, keep: np.ndarray,
                       noise_std: float) -> tuple:
    """One level's reading of the window: its three gradient energies summed over the kept
    blocks, the noise's energy subtracted, and the ratio read through its table ``tab``.

    Parameters
    ----------
    lum : numpy.ndarray
        The level's pyramid plane (luminance, plane ``d``: ``2**d`` full px per plane px).
    scl : tuple of float
        The level's three scales (plane px).
    d : int
        The pyramid plane.
    tab : TextureTable
        The level's window table.
    block, grid, keep
        Block size (full px), the window's block rows and columns, the blocks summed.
    noise_std : float
        The image's noise std (luminance units).

    Returns
    -------
    (loud, sharp, beyond, sigma, eps)
        ``loud``: every scale holds more than the noise floor (else the rest are False, NaN,
        inf); ``sharp``: the reading is below the table's precise range even with the
        noise's energy overestimated by :data:`NOISE_ENERGY_ERROR`; ``beyond``: the ratio is
        beyond the table; ``sigma`` the reading (px, NaN where none) and ``eps`` its relative
        std (the table's precision and the spread the noise's energy error makes; inf).
    """
    sums, npix = _tx._block_energies(lum, scl, 2**d, block, grid)
    total, n = sums[:, keep].sum(axis=1), float(npix[keep].sum())
    noise = np.array([_tx._noise_gain(t, d) for t in scl]) * float(noise_std) ** 2
    sig = total - n * noise
    loud = n > 0 and bool(np.all(sig >= np.maximum(_tx.NOISE_FLOOR * n * noise, MIN_ENERGY * n)))
    if not loud:
        return False, False, False, math.nan, math.inf
    lowest = tab.precise_range()[0]
    e, lo, hi = tab.invert(_tx._q(sig[:, None]))
    below, beyond = bool(lo[0]), bool(hi[0])
    e = float(e[0])
    # the noise's energy is known only as well as its std: the readings with
    # NOISE_ENERGY_ERROR more and less of it subtracted bound the reading (more of it
    # subtracted takes more from the fine scales: a larger blur)
    span, span_below = [], []
    for k in (1.0 - NOISE_ENERGY_ERROR, 1.0 + NOISE_ENERGY_ERROR):
        v = total - k * n * noise
        ev, lv, _ = tab.invert(_tx._q(v[:, None])) if np.all(v > 0) else (np.array([np.nan]), [False], None)
        span.append(float(ev[0]))
        span_below.append(bool(lv[0]) or float(ev[0]) < lowest)
    sharp = (below or e < lowest) and span_below[1]
    if not math.isfinite(e):
        return True, sharp, beyond, math.nan, math.inf
    e_noise = abs(math.log(span[1] / span[0])) / 2.0 if all(math.isfinite(v) for v in span) else math.inf
    return True, sharp, beyond, e, math.hypot(float(tab.precision(np.array([e]), np.array([n]))[0]), e_noise)


def _unread_reason(tables, est: np.ndarray, usable: np.ndarray, loud: np.ndarray, sharp: np.ndarray,
                   beyond: np.ndarray) -> str:
    """Why the window has no reading, or ``""`` where the usable levels can be blended.

    The finest level that reads decides first: where it reads the blur below its table, or
    below where it reads precisely, even with the noise's energy overestimated, no coarser
    level can read it (their readings there are their floors), unless a coarser level reads
    precisely a blur (px) beyond that level's table (the ranges nest: under a large disc a
    fine level's fold can read anything). Then: no usable level at all (none precise enough,
    beyond every table, or energies no blurred texture has).
    """
    j = int(np.flatnonzero(loud)[0])
    lowest, top = tables[j].precise_range()
    if sharp[j] and not np.any(usable[j + 1:] & (est[j + 1:] > top)):
        return (f"the blur is below level {j}'s range (it reads precisely from {lowest:.2g} px): "
                f"the window is sharper than the levels read")
    if usable.any():
        return ""
    if np.isfinite(est).any():
        return f"no level reads the window precisely enough (relative std above {_tx.TEXTURE_MAX_EPS:g})"
    if beyond[loud].all():
        return "the blur is beyond every level's table"
    return "no level's energies fall as a blurred texture's do"


def _own_reference(tables, est: np.ndarray, usable: np.ndarray) -> float:
    """The reference blur (px) of a frame read alone: the finest usable level's reading that
    no coarser usable level reads beyond that level's table (the ranges nest: a disc's ratio
    past a level's range reads as a smaller blur). The coarsest usable level is never
    vetoed, so there is always one."""
    ok = usable.copy()
    for il in range(len(tables) - 2, -1, -1):
        top = tables[il].precise_range()[1]
        if np.any(usable[il + 1:] & (est[il + 1:] > top)):
            ok[il] = False
    return float(est[np.flatnonzero(ok)[0]])


def _blend_levels(ref: float, centres: np.ndarray, usable: np.ndarray, est: np.ndarray,
                  eps: np.ndarray) -> tuple:
    """The usable levels' readings ``est`` (px) blended in log blur with :func:`_weights`
    about ``ref`` (px), the weights then taken again at the blend itself
    (:data:`WINDOW_BLEND_STEPS` fixed-point steps).

    Returns
    -------
    (sigma, eps, reference, weights)
        The blend (px), its relative std, the blur (px) the final weights are centred on and
        the weights (sum 1); ``weights`` None (``sigma`` NaN) where no usable level matches
        ``reference``.
    """
    logs = np.log(np.where(usable, est, 1.0))
    sigma = ref
    for _ in range(1 + WINDOW_BLEND_STEPS):
        ref = sigma
        w = _weights(ref, centres, usable, eps)
        if w.sum() <= 0:
            return math.nan, math.inf, ref, None
        w = w / w.sum()
        sigma = float(np.exp((w * logs).sum()))
    e = float(math.sqrt(float(np.sum((w * np.where(usable, eps, 0.0)) ** 2))))
    return sigma, e, ref, w


class TextureTracker:
    """The texture blur of a window frame after frame, carried by its levels' changes.

    Parameters
    ----------
    window : None, float or (x0, y0, x1, y1)
        The window (as :func:`blurlib.mean_blur`).
    psf : str or PSFModel
        The texture tables' PSF model (default the Gaussian).
    prior : float, optional
        The blur (px) of the frame before the first: the first frame's levels are then
        matched to it (default: none, the first frame reads alone).
    block : int
        Block size (px).
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective pixels, repaired in every frame (:func:`window_texture`).
    noise : float, optional
        The camera's noise std in grey levels, for every frame (:func:`window_texture`; give
        it for JPEG frames: :func:`blurlib.measure_noise`).

    Notes
    -----
    The first frame (and the first after :meth:`reset`) is read alone, by
    :func:`window_texture`. Each later frame is read about the last frame's own reading (its
    ``prior``), and its blur is the last tracked blur times ``exp(change)``: ``change`` is
    the weighted mean, over the levels usable in both frames, of the change of log blur each
    reads from the last frame to this one, with the weights of :func:`window_texture` at
    this frame's own reading (triangular in scale, times the inverse of the two readings'
    variances). A level reads a photograph with a bias of its own (its scales see more or
    less of the scene's coarse structure), but the same bias frame after frame: its change
    is the blur's, so passing from level to level makes no step, and a fine level that folds
    under a large disc weighs nothing once the blur has left its band.

    A frame without a reading of its own is NaN (with its reason), and the next frame is
    compared with the last one that had one; a frame whose matching levels read none of the
    last frame's is read alone (its own reading, ``change`` NaN). The tracked blur drifts
    with the levels' small errors (``eps`` is the frame's own reading's, not the drift's).
    Feed the blur to :meth:`blurlib.LoomingMonitor.update_cue` for looming, its filters and
    the warning (docs/lines_and_texture.md, "Tracking a texture's blur"). The tracker
    assumes the blur changes by well under an octave (:data:`WINDOW_BLEND_OCTAVES`) per
    frame and starts where the blur is within the block model's reach (about 4 px under a
    disc); after a cut, :meth:`reset` it.

    Examples
    --------
    >>> import numpy as np
    >>> from blurlib.estimate.texture.model import power_law_texture
    >>> def frame(s):  # a noiseless texture of slope 2 blurred by s px
    ...     return np.clip(128 + 30 * power_law_texture(2.0, s, (256, 256)), 0, 255).astype(np.uint8)
    >>> tr = TextureTracker(window=0.5)
    >>> [round(tr.update(frame(s)).sigma, 2) for s in (2.0, 2.2, 2.4)]
    [2.05, 2.22, 2.41]
    >>> round(tr.last.change, 3)  # log(2.4 / 2.2) = 0.087
    0.083
    """

    def __init__(self, window=None, *, psf="gaussian", prior=None, block: int = 16, defects=None,
                 noise=None):
        model = _check_psf(psf)
        check_camera_options(defects, noise)  # now, not at frame 0
        self.defects, self.noise = defects, noise
        # the window and the block are checked now (whether a rectangle fits is the frame's)
        if window is not None:
            _resolve_window(window, (1 << 30, 1 << 30))
        _check_block(block, (1 << 30, 1 << 30))
        self.window = window
        self.psf = psf
        self.block = block
        self._start = _check_prior(prior)
        # the window tables are built at first use (about 10 s): now, not at the first frame
        window_tables(model, _tx.default_levels(model, True, max_depth=WINDOW_MAX_DEPTH))
        self.reset()

    def reset(self) -> None:
        """Forget the frames seen: the next one is read alone (about ``prior``, if given)."""
        self.prior = self._start  # the tracked blur of the last frame with one
        self._anchor = self._start  # the last frame's own reading: the next frame's levels' band
        self._levels = None  # that frame's (level_sigma, level_eps)
        self.last: WindowTexture | None = None
        self.n_frames = 0

    def update(self, frame) -> WindowTexture:
        """Read one frame (an image array): see the class Notes.

        Returns
        -------
        WindowTexture
            ``sigma`` the tracked blur (px), ``change`` its change of log blur from the last
            frame (NaN for a frame read alone), ``weights`` the levels' weights in it;
            NaN with the frame's own reason where it has no reading (the tracker then keeps
            its blur, and the next frame is compared with the last frame that had one).
        """
        r = window_texture(frame, self.window, prior=None if math.isnan(self._anchor) else self._anchor,
                           psf=self.psf, block=self.block, defects=self.defects, noise=self.noise)
        if math.isfinite(r.sigma):
            e1, p1 = np.array(r.level_sigma), np.array(r.level_eps)
            usable1 = np.isfinite(e1) & (p1 <= _tx.TEXTURE_MAX_EPS)
            if self._levels is not None:
                e0, p0 = self._levels
                both = usable1 & np.isfinite(e0) & (p0 <= _tx.TEXTURE_MAX_EPS)
                var = np.where(both, p0, 1.0) ** 2 + np.where(both, p1, 1.0) ** 2
                w = _weights(r.reference, np.array(r.centres), both, np.sqrt(var))
                if w.sum() > 0:  # else: no level matching the blur reads both frames, read alone
                    w = w / w.sum()
                    change = float(np.sum(w * np.log(np.where(both, e1, 1.0) / np.where(both, e0, 1.0))))
                    r = replace(r, sigma=self.prior * math.exp(change), weights=tuple(w), change=change)
            self._anchor = float(r.reference)
            self._levels = (e1, p1)
            self.prior = r.sigma
        self.last = r
        self.n_frames += 1
        return r

    def __repr__(self) -> str:
        return (f"TextureTracker(window={self.window!r}, psf={self.psf!r}, prior={self.prior:g} px, "
                f"n_frames={self.n_frames})")


def track_texture(frames, window=None, *, psf="gaussian", prior=None, block: int = 16, defects=None,
                  noise=None):
    """Track the texture blur of ``frames`` (an iterable of image arrays) with a
    :class:`TextureTracker` (the same arguments).

    Returns
    -------
    pandas.DataFrame
        One row per frame: ``frame``, ``blur`` (px, NaN where none), ``change`` (of log
        blur from the last frame; NaN for a frame read alone), ``eps`` (the frame's own
        reading's predicted relative std, not the tracked blur's drift), ``reference`` (px),
        ``reason``.
    """
    import pandas as pd

    tr = TextureTracker(window, psf=psf, prior=prior, block=block, defects=defects, noise=noise)
    rows = []
    for i, f in enumerate(frames):
        r = tr.update(f)
        rows.append({"frame": i, "blur": r.sigma, "change": r.change, "eps": r.eps, "reference": r.reference,
                     "reason": r.reason})
    return pd.DataFrame(rows, columns=["frame", "blur", "change", "eps", "reference", "reason"])
