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
   them), the noise's energy subtracted, and the ratio ``q`` read through that level's table
   (:func:`.texture.texture_tables`, precisions measured over :data:`WINDOW_SUPPORT` px), one
   plane deeper than per block (:data:`WINDOW_MAX_DEPTH`): a level reading a blur with a
   predicted relative std of at most :data:`.texture.TEXTURE_MAX_EPS`, and an energy fall
   that a power law gives (:data:`.texture.GAMMA_RANGE`), is usable.
2. **Scale-matched weights.** The usable levels are blended in log-blur with triangular
   weights in ``log2(reference / centre)``, ``centre`` a level's middle scale at full
   resolution (2, 4, 8, 16 px), zero :data:`WINDOW_BLEND_OCTAVES` away: a level counts
   where its scales match the blur, so a fine level's fold at a large blur weighs nothing.
   The weights are then taken at the blend itself (:data:`WINDOW_BLEND_STEPS` fixed-point
   steps), so the reading moves smoothly from level to level.
3. **The reference.** ``prior``, the blur a frame ago when tracked (:class:`TextureTracker`);
   without one, the finest usable level's reading that no coarser level's reading puts
   beyond that level's table (the ranges nest, as per block). A single frame is as far
   from the fold as the block model; a tracked sequence follows the blur past it, as long as
   it changes by well under an octave per frame. Where no usable level lies within the
   band, the one whose centre is nearest the reference is read.

The measurements are in docs/lines_and_texture.md, "Tracking a texture's blur"
(``scripts/texture_approach.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .blurmap import _resolve_window
from .derivatives import _Pyramid
from .luminance import _prepare
from .models import PSFModel
from . import texture as _tx

__all__ = ["WINDOW_MAX_DEPTH", "WINDOW_SUPPORT", "WINDOW_BLEND_OCTAVES", "WINDOW_LEVEL_CENTRE",
           "WINDOW_TABLE_SIZE", "WINDOW_TABLE_SIGMAS", "WINDOW_BLEND_STEPS", "NOISE_ENERGY_ERROR", "window_tables",
           "WindowTexture", "window_texture", "TextureTracker", "track_texture"]

#: Deepest pyramid plane of the window's levels (levels 0-3: scales to 64 px).
WINDOW_MAX_DEPTH = 3
#: Side (px) of the square the window tables' precisions are measured over (a reading over
#: other windows scales them by the square root of the pixel counts).
WINDOW_SUPPORT = 128.0
#: Half-width (octaves) of a level's triangular weight about its centre.
WINDOW_BLEND_OCTAVES = 1.0
#: A level's centre, in its middle scale (at full resolution): its weight is zero from
#: twice that, :data:`.texture.FOLD_ONSET` times its largest scale, where a disc's side lobes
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
#: (:func:`blurlib.estimate.noise_sigma`) is 0.86-0.99 of the true std (quantisation
#: included), so its square 0.74-0.98. A level's precision includes how far its reading moves
#: when that much more or less of the noise's energy is subtracted: under a large blur its
#: finest scales hold little more than the noise's energy.
NOISE_ENERGY_ERROR = 0.25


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
        The ``prior`` given (px; NaN for none).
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
        (NaN for a frame read alone).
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


def _tri(reference: float, centres: np.ndarray, usable: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Weights of the usable levels about ``reference`` (px): triangular in
    ``log2(reference / centre)``, zero :data:`WINDOW_BLEND_OCTAVES` away, times the level's
    inverse variance; where no usable level is within the band, the one whose centre is
    nearest."""
    x = np.abs(np.log2(reference / centres))
    w = np.where(usable, np.clip(1.0 - x / WINDOW_BLEND_OCTAVES, 0.0, None) / np.where(usable, eps, 1.0) ** 2, 0.0)
    if w.sum() <= 0 and usable.any():
        w = np.zeros_like(w)
        w[np.flatnonzero(usable)[np.argmin(x[usable])]] = 1.0
    return w


def window_tables(model: PSFModel, levels) -> tuple:
    """The window reading's texture tables of ``model`` for ``levels``
    (:func:`.texture.texture_tables` with :data:`WINDOW_SUPPORT`, :data:`WINDOW_TABLE_SIZE`
    and :data:`WINDOW_TABLE_SIGMAS`; built at first use, about 10 s, and cached)."""
    return _tx.texture_tables(model, levels, WINDOW_SUPPORT, WINDOW_TABLE_SIZE, WINDOW_TABLE_SIGMAS)


def window_texture(image, window=None, *, prior=None, psf="gaussian", block: int = 16) -> WindowTexture:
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

    Returns
    -------
    WindowTexture
        NaN with a reason where the window's texture cannot be read (at the noise floor,
        beyond or below every level's table, no level precise enough).

    Raises
    ------
    TypeError, ValueError
        A bad ``prior``, ``window``, ``psf``, ``block`` or image, naming it.

    Notes
    -----
    The method, and why a sequence is read further than a frame, are in the module
    docstring (:mod:`blurlib.estimate.texture_window`) and docs/lines_and_texture.md,
    "Tracking a texture's blur".
    """
    from . import _check_psf

    p = _check_prior(prior)
    model: PSFModel = _check_psf(psf)
    prep = _prepare(image, None, None, block, "exact", None, 8.0, 4, tabulated=not model.analytic)
    grid = _window_blocks(window, prep.shape, block)
    n_blocks = (grid[1] - grid[0]) * (grid[3] - grid[2])
    levels = _tx._levels_key(prep.pairs, prep.scales, True, WINDOW_MAX_DEPTH)
    tables = window_tables(model, tuple((scl, d) for _, scl, d in levels))
    centres = np.array([WINDOW_LEVEL_CENTRE * float(scl[1]) * 2.0**d for _, scl, d in levels])
    nl = len(levels)
    est = np.full(nl, np.nan)
    eps = np.full(nl, np.inf)
    loud = np.zeros(nl, bool)
    below = np.zeros(nl, bool)
    beyond = np.zeros(nl, bool)

    def result(sigma, e, ref, w, reason):
        return WindowTexture(float(sigma), float(e), float(ref), p, tuple(float(v) for v in est),
                             tuple(float(v) for v in eps), tuple(float(v) for v in w),
                             tuple(float(c) for c in centres), int(n_blocks), reason)

    if n_blocks == 0:
        return result(math.nan, math.inf, math.nan, np.zeros(nl), "the window holds no block")
    planes = _Pyramid(prep.lum, None, 0.0)
    for il, ((_, scl, d), tab) in enumerate(zip(levels, tables)):
        f = 2**d
        sums, npix = _tx._block_energies(planes.get(d).lum, scl, f, block, grid)
        n = float(npix.sum())
        noise = np.array([_tx._noise_gain(t, d) for t in scl]) * float(prep.noise) ** 2
        sig = sums.sum(axis=1) - n * noise
        loud[il] = n > 0 and bool(np.all(sig >= _tx.NOISE_FLOOR * n * noise))
        if not loud[il]:
            continue
        e, lo, hi = tab.invert(_tx._q(sig[:, None]))
        below[il], beyond[il] = bool(lo[0]), bool(hi[0])
        e = float(e[0])
        if not math.isfinite(e):
            continue
        # (no GAMMA_RANGE test, as per block: it guards a reading of a level far beyond its
        # range, which weighs nothing here; a photograph's spectrum steepening at coarse
        # scales fails it where the reading is sound)
        est[il] = e
        # the noise's energy is known only as well as its std: the readings with
        # NOISE_ENERGY_ERROR more and less of it subtracted bound the reading
        span = []
        for k in (1.0 - NOISE_ENERGY_ERROR, 1.0 + NOISE_ENERGY_ERROR):
            v = sums.sum(axis=1) - k * n * noise
            span.append(float(tab.invert(_tx._q(v[:, None]))[0][0]) if np.all(v > 0) else math.nan)
        e_noise = abs(math.log(span[1] / span[0])) / 2.0 if all(math.isfinite(v) for v in span) else math.inf
        eps[il] = math.hypot(float(tab.precision(np.array([e]), np.array([n]))[0]), e_noise)
    usable = np.isfinite(est) & (eps <= _tx.TEXTURE_MAX_EPS)
    if not usable.any():
        if not loud.any():
            why = "the window's texture is at the noise floor at every level"
        elif np.isfinite(est).any():
            why = f"no level reads the window precisely enough (relative std above {_tx.TEXTURE_MAX_EPS:g})"
        elif below[loud].all() or (loud[0] and below[0]):
            why = "the blur is below the finest level's table"
        elif beyond[loud].all():
            why = "the blur is beyond every level's table"
        else:
            why = "no level's energies fall as a blurred texture's do"
        return result(math.nan, math.inf, math.nan, np.zeros(nl), why)
    if math.isfinite(p):
        ref = p
    else:
        # the finest usable level that no coarser usable one reads beyond its table (the
        # ranges nest: a disc's ratio past a level's range reads as a smaller blur)
        ok = usable.copy()
        for il in range(nl - 2, -1, -1):
            tab = tables[il]
            top = tab.sigma[tab.spread <= _tx.TEXTURE_MAX_EPS].max(initial=0.0)
            if np.any(usable[il + 1:] & (est[il + 1:] > top)):
                ok[il] = False
        ref = float(est[np.flatnonzero(ok)[0]] if ok.any() else est[np.flatnonzero(usable)[-1]])
    logs = np.log(np.where(usable, est, 1.0))
    sigma = ref
    for _ in range(1 + WINDOW_BLEND_STEPS):
        ref = sigma
        w = _tri(ref, centres, usable, eps)
        w = w / w.sum()
        sigma = float(np.exp((w * logs).sum()))
    e = float(math.sqrt(float(np.sum((w * np.where(usable, eps, 0.0)) ** 2))))
    return result(sigma, e, ref, w, "")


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

    Notes
    -----
    The first frame (and the first after :meth:`reset`) is read alone, by
    :func:`window_texture`. Every later frame's blur is the last one's times
    ``exp(change)``, ``change`` the weighted mean of the change of log blur each level reads
    from the last frame to this one, over the levels usable in both, with the weights of
    :func:`window_texture` about the last blur (triangular in scale, times the inverse of
    the two readings' variances). A level reads a photograph with a bias of its own (its
    scales see more or less of the scene's coarse structure), but the same bias frame after
    frame: its change is the blur's, so passing from level to level makes no step, and a
    fine level that folds under a large disc weighs nothing once the blur has left its band.
    Where no level reads both frames the blur is NaN (with the reason) and the next frame is
    compared with this one. Feed the blur to :meth:`blurlib.LoomingMonitor.update_cue` for
    looming, its filters and the warning (docs/lines_and_texture.md, "Tracking a texture's
    blur"). The tracker assumes the blur changes by well under an octave
    (:data:`WINDOW_BLEND_OCTAVES`) per frame and starts where the blur is within the block
    model's reach (about 4 px under a disc); after a cut, :meth:`reset` it.

    Examples
    --------
    >>> import numpy as np
    >>> from blurlib.estimate.texture import power_law_texture
    >>> def frame(s):  # a noiseless texture of slope 2 blurred by s px
    ...     return np.clip(128 + 30 * power_law_texture(2.0, s, (256, 256)), 0, 255).astype(np.uint8)
    >>> tr = TextureTracker(window=0.5)
    >>> [round(tr.update(frame(s)).sigma, 2) for s in (2.0, 2.2, 2.4)]
    [2.05, 2.22, 2.41]
    >>> round(tr.last.change, 3)  # log(2.4 / 2.2) = 0.087
    0.083
    """

    def __init__(self, window=None, *, psf="gaussian", prior=None, block: int = 16):
        from . import _check_psf

        _check_psf(psf)
        self.window = window
        self.psf = psf
        self.block = block
        self._start = _check_prior(prior)
        self.reset()

    def reset(self) -> None:
        """Forget the frames seen: the next one is read alone (about ``prior``, if given)."""
        self.prior = self._start
        self._anchor = self._start  # the last frame's own reading (window_texture), its levels' band
        self.last: WindowTexture | None = None
        self.n_frames = 0
        self._levels = None  # the last frame's (level_sigma, level_eps) with a usable level

    def update(self, frame) -> WindowTexture:
        """Read one frame (an image array): see the class Notes.

        Returns
        -------
        WindowTexture
            ``sigma`` the tracked blur (px), ``change`` its change of log blur from the last
            frame (NaN for a frame read alone), ``weights`` the levels' weights in it.
        """
        r = window_texture(frame, self.window, prior=None if math.isnan(self._anchor) else self._anchor,
                           psf=self.psf, block=self.block)
        if math.isfinite(r.sigma):
            self._anchor = r.sigma
        e1, p1 = np.array(r.level_sigma), np.array(r.level_eps)
        usable1 = np.isfinite(e1) & (p1 <= _tx.TEXTURE_MAX_EPS)
        if self._levels is not None and math.isfinite(self.prior) and usable1.any():
            e0, p0 = self._levels
            both = usable1 & np.isfinite(e0) & (p0 <= _tx.TEXTURE_MAX_EPS)
            if both.any():
                var = np.where(both, p0, 1.0) ** 2 + np.where(both, p1, 1.0) ** 2
                w = _tri(r.reference if math.isfinite(r.reference) else self._anchor, np.array(r.centres), both,
                         np.sqrt(var))
                w = w / w.sum()
                change = float(np.sum(w * np.log(np.where(both, e1, 1.0) / np.where(both, e0, 1.0))))
                r = replace(r, sigma=self.prior * math.exp(change), weights=tuple(w), change=change, reason="")
            else:
                r = replace(r, sigma=math.nan, weights=tuple(0.0 for _ in e1),
                            reason="no level reads both this frame and the last")
        elif self._levels is not None and not usable1.any() and not r.reason:
            r = replace(r, sigma=math.nan, reason="no level reads this frame")
        if usable1.any():
            self._levels = (e1, p1)
        if math.isfinite(r.sigma):
            self.prior = r.sigma
        self.last = r
        self.n_frames += 1
        return r

    def __repr__(self) -> str:
        return (f"TextureTracker(window={self.window!r}, psf={self.psf!r}, prior={self.prior:g} px, "
                f"n_frames={self.n_frames})")


def track_texture(frames, window=None, *, psf="gaussian", prior=None, block: int = 16):
    """Track the texture blur of ``frames`` (an iterable of image arrays).

    Returns
    -------
    pandas.DataFrame
        One row per frame: ``frame``, ``blur`` (px, NaN where none), ``change`` (of log
        blur from the last frame), ``eps``, ``reference`` (px), ``reason``
        (:class:`TextureTracker`).
    """
    import pandas as pd

    tr = TextureTracker(window, psf=psf, prior=prior, block=block)
    rows = []
    for i, f in enumerate(frames):
        r = tr.update(f)
        rows.append({"frame": i, "blur": r.sigma, "change": r.change, "eps": r.eps, "reference": r.reference,
                     "reason": r.reason})
    return pd.DataFrame(rows, columns=["frame", "blur", "change", "eps", "reference", "reason"])
