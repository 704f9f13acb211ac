"""The lens's own PSF, measured from the edges of its frames: :func:`measure_psf`.

Part of :mod:`blurlib.estimate` (docs/psf-models.md, "A measured PSF"). A real lens is
neither the Gaussian of Hu & de Haan nor the geometric disc: near focus its point image has a
sharp core and a wide skirt (aberrations, diffraction, the sensor's cross-talk, JPEG), well
out of focus it flattens towards the disc. :func:`measure_psf` measures how the shape goes
from one to the other as the blur grows, from the step edges of a set of frames, and returns
a :class:`MeasuredPSF`, a :class:`~.models.PSFModel` whose inversion tables are then measured
by the estimator itself on edges the model draws (:mod:`.psf_tables`), exactly as the
disc's are.

The method: edge-spread functions (ESF) fitted with a parametric PSF, pooled over edges and
frames. The PSF family is the radially symmetric *generalized Gaussian*
``p(r) ~ exp(-(r / alpha)^beta)``: ``beta = 2`` is the Gaussian, ``beta = 1`` a sharp core
with exponential skirts, ``beta -> inf`` the uniform disc. Claxton & Staunton [1]_ measured
a camera's PSF from an ensemble of ESFs and compared models: the generalized Gaussian fitted
8 times better than the Gaussian and 14 times better than the pillbox. It is also the one
family here that holds both models blurlib already has as its two ends, with one shape
number. Chosen over a non-parametric PSF (the inverse Abel transform of the line-spread
function, as the slanted-edge method [2]_ gives an MTF): differentiating a JPEG frame's ESF
twice amplifies its noise and its block artefacts, and the estimator only needs a family it
can draw, not the PSF's fine structure. Chosen over fitting the shape to make the levels
agree (the misfit itself): that would tune the model on the statistic :func:`psf_fit` judges
it by.

Per frame:

1. the frame is measured with the default (Gaussian) estimator, whose VALID blocks are the
   ones whose edges are straight, isolated step edges (the estimator's own edge selection);
2. around each such block a square patch ``3.5 sigma + 5`` px on each side of its centre is
   taken, its edge direction found from the structure tensor (coherence >= 0.9: one
   straight edge) and each pixel's signed distance to the edge line computed;
3. the pixels within 0.6 of the patch's half-side along the edge are fitted (robust least
   squares, soft L1) with ``b + a ESF(d - d0; sigma, beta)``: the generalized Gaussian's ESF
   (its projection on the edge normal, integrated over the square pixel as the disc's is)
   of moment-matched sigma ``sigma`` and shape ``beta`` in [1, 12];
4. fits whose median residual exceeds 5 % of their contrast, or whose contrast is below
   0.1 (of the luminance's 0-1), are dropped; the frame's ``(sigma, beta)`` is the median
   over its remaining edges (at least ``min_edges``).

Over the frames, ``beta`` as a function of ``log sigma`` is a logistic step from a
near-focus shape to a defocused one (four constants, a robust fit to the frames' readings):
smooth and monotone, because a kink in the shape bends every level's table at the same blur
and puts a step in the blur series there (binned medians of the frames did). It is sampled
at nodes a quarter of an octave apart over the frames' blur and held constant beyond. The model's sizes are its
moment-matched sigmas (pixel area included, as for the disc), 0.3 px to twice the largest
blur measured (at most 48 px).

The scene it needs: straight, isolated step edges of good contrast (a printed target's
bars or fiducials, a checkerboard's squares larger than about 8 sigma, a door frame), at a
blur that covers the range the model will be used on: an approach or a focal sweep. Thin
lines, texture and corners are refused at step 1 or step 4. The lens's shape is taken to
depend on the blur alone, not on the side of focus (with spherical aberration the two sides
differ: measure on the side you will use, :func:`measure_psf` takes any frames).

A measured model is saved as a small versioned JSON file (:func:`save_psf`,
:func:`load_psf`): the nodes and how they were measured. Its tables are built at first use
(a few minutes for the nine levels); :func:`blurlib.estimate.psf_tables.save_tables` keeps
them beside it.

References
----------
.. [1] C. D. Claxton and R. C. Staunton, "Measurement of the point-spread function of a
       noisy imaging system", J. Opt. Soc. Am. A 25(1), 159-170, 2008,
       doi:10.1364/JOSAA.25.000159.
.. [2] ISO 12233, "Photography - Electronic still picture imaging - Resolution and spatial
       frequency responses" (the slanted-edge ESF method).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.optimize import least_squares
from scipy.special import gamma

from .luminance import as_luminance
from .models import PIXEL_BOX_VARIANCE, PSFModel, _box_average
from .pipeline import blur_map

__all__ = ["MeasuredPSF", "EdgeFit", "measure_psf", "fit_edges", "generalized_gaussian_esf",
           "save_psf", "load_psf", "psf_from_dict", "PSF_FILE_VERSION", "BETA_RANGE"]

#: Version of the measured-PSF file (bump when its fields or the family change).
PSF_FILE_VERSION = 1
#: The shape's bounds: 1 (exponential skirts) to 12 (nearly a disc); 2 is the Gaussian.
BETA_RANGE = (1.0, 12.0)
#: Log-spacing of the cached unit ESFs in beta (interpolated between).
_LOG_BETA_STEP = 0.02
#: Smallest moment-matched sigma of the family (px): the pixel's own is sqrt(1/12) = 0.289.
SIGMA_LOW = 0.30
#: Largest size the model tabulates (px): the shipped disc's end.
SIGMA_HIGH = 48.0
#: Sizes per octave (the disc's tables: 64 over 7.3 octaves).
SIZES_PER_OCTAVE = 9


# --- the generalized Gaussian family ---------------------------------------------------------------
@lru_cache(maxsize=512)
def _unit_esf(beta: float) -> tuple[np.ndarray, np.ndarray]:
    """ESF of the radial generalized Gaussian of per-axis std 1 (no pixel), on a fine grid."""
    alpha = math.sqrt(2.0 * gamma(2.0 / beta) / gamma(4.0 / beta))
    reach = alpha * 30.0 ** (1.0 / beta) + 1.0  # exp(-30): nothing left beyond
    h = 1.0 / 64.0
    x = np.arange(-reach, reach + h / 2, h)
    y = np.arange(0.0, reach + h / 2, h)
    f = np.exp(-(np.hypot(x[:, None], y[None, :]) / alpha) ** beta)
    f[:, 0] *= 0.5  # the y = 0 line counted once over the whole line
    lsf = f.sum(axis=1)
    esf = np.cumsum(lsf) - 0.5 * lsf
    return x, esf / (esf[-1] + 0.5 * lsf[-1])


def _beta_esf(beta: float):
    """Unit ESF at any beta: linear between the cached ones (log-spaced in beta)."""
    lb = math.log(min(max(beta, BETA_RANGE[0]), BETA_RANGE[1])) / _LOG_BETA_STEP
    k = math.floor(lb)
    w = lb - k
    xa, ea = _unit_esf(round(math.exp(k * _LOG_BETA_STEP), 9))
    xb, eb = _unit_esf(round(math.exp((k + 1) * _LOG_BETA_STEP), 9))
    x = xa if xa.size >= xb.size else xb
    return x, (1 - w) * np.interp(x, xa, ea, 0.0, 1.0) + w * np.interp(x, xb, eb, 0.0, 1.0)


def generalized_gaussian_esf(d, sigma: float, beta: float, theta: float = 0.0) -> np.ndarray:
    """The value (0 to 1) of a pixel at signed distance ``d`` (px) from a generalized Gaussian edge.

    Parameters
    ----------
    d : array_like
        Signed distance (px) of the pixel centre from the edge line.
    sigma : float
        Moment-matched sigma (px) of the PSF seen through the square pixel (> 0.289 px).
    beta : float
        Shape, in :data:`BETA_RANGE` (2: the Gaussian).
    theta : float
        Edge-normal angle (radians): the pixel's square projected on the normal is a box of
        width ``|cos theta|`` convolved with one of ``|sin theta|``, as for the disc.
    """
    sp = math.sqrt(max(sigma * sigma - PIXEL_BOX_VARIANCE, 1e-8))
    x, e = _beta_esf(beta)
    xg = x * sp
    v = _box_average(xg, e, abs(math.cos(theta)), 0.0, 1.0)
    v = _box_average(xg, v, abs(math.sin(theta)), 0.0, 1.0)
    return np.interp(np.asarray(d, float), xg, v, left=0.0, right=1.0)


def _sizes(top: float) -> tuple:
    top = min(max(top, 4.0 * SIGMA_LOW), SIGMA_HIGH)
    n = int(math.ceil(SIZES_PER_OCTAVE * math.log2(top / SIGMA_LOW))) + 1
    return tuple(float(v) for v in np.geomspace(SIGMA_LOW, top, n))


@dataclass(frozen=True, eq=False)
class MeasuredPSF(PSFModel):
    """A generalized-Gaussian PSF family whose shape ``beta`` follows the blur, as measured.

    Build one with :func:`measure_psf` (from frames) or :func:`psf_from_dict` (from its
    file); use it as ``psf=`` anywhere a model is taken. Sizes are moment-matched sigmas (px).

    Attributes
    ----------
    sigma_nodes : tuple of float
        Blur (px, moment-matched, pixel included) of the shape's nodes, increasing.
    beta_nodes : tuple of float
        Shape at each node; linear in ``log sigma`` between nodes, constant beyond.
    info : dict
        How it was measured (frames, edges, per-frame readings), as written to its file.
    """

    sigma_nodes: tuple = field(default=(), repr=False)
    beta_nodes: tuple = field(default=(), repr=False)
    info: dict = field(default_factory=dict, repr=False)

    def beta(self, sigma) -> np.ndarray:
        """The shape at blur ``sigma`` (px)."""
        return np.interp(np.log(np.asarray(sigma, float)), np.log(self.sigma_nodes), self.beta_nodes)

    def to_dict(self) -> dict:
        """The model as the JSON-ready dict :func:`save_psf` writes."""
        return {"format": "blurlib-measured-psf", "version": PSF_FILE_VERSION, "name": self.name,
                "family": "radial generalized Gaussian exp(-(r/alpha)^beta); sigma is the per-axis "
                          "moment-matched std (px), pixel area included",
                "sigma_nodes_px": list(self.sigma_nodes), "beta_nodes": list(self.beta_nodes),
                "sizes_px": [self.sizes[0], self.sizes[-1], len(self.sizes)], "measured": self.info}


def _model(name: str, sigma_nodes, beta_nodes, top: float, info: dict) -> MeasuredPSF:
    s = tuple(float(v) for v in sigma_nodes)
    b = tuple(float(min(max(v, BETA_RANGE[0]), BETA_RANGE[1])) for v in beta_nodes)
    if len(s) < 1 or len(s) != len(b) or not all(np.diff(s) > 0) or s[0] <= 0:
        raise ValueError(f"sigma_nodes must be positive and increasing, one beta each; got {s!r}, {b!r}")
    ls = np.log(s)

    def shape(size):
        return float(np.interp(math.log(size), ls, b))

    def profile(size, theta):
        size = float(size)
        return lambda d: generalized_gaussian_esf(d, size, shape(size), theta)

    return MeasuredPSF(name, profile=profile, sigma=float, sizes=_sizes(top),
                       sigma_nodes=s, beta_nodes=b, info=dict(info))


# --- edges of a frame ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EdgeFit:
    """One step edge's ESF fit (:func:`fit_edges`).

    Attributes
    ----------
    row, col : int
        Block centre (px) the patch was taken around.
    sigma : float
        Moment-matched sigma (px) of the fitted PSF, pixel included.
    beta : float
        Its shape.
    contrast : float
        Step amplitude (luminance, 0-1).
    residual : float
        Median absolute residual over the contrast.
    theta : float
        Edge-normal angle (radians).
    """

    row: int
    col: int
    sigma: float
    beta: float
    contrast: float
    residual: float
    theta: float


def _fit_patch(lum: np.ndarray, cy: int, cx: int, sig0: float):
    h = int(max(10, math.ceil(3.5 * sig0 + 5)))
    if cy - h < 0 or cx - h < 0 or cy + h + 1 > lum.shape[0] or cx + h + 1 > lum.shape[1]:
        return None
    p = lum[cy - h:cy + h + 1, cx - h:cx + h + 1].astype(float)
    s = max(1.0, sig0 / 2.0)
    gy = ndimage.gaussian_filter(p, s, order=(1, 0))
    gx = ndimage.gaussian_filter(p, s, order=(0, 1))
    jxx, jyy, jxy = float((gx * gx).sum()), float((gy * gy).sum()), float((gx * gy).sum())
    root = math.sqrt(max((jxx - jyy) ** 2 / 4.0 + jxy * jxy, 0.0))
    if jxx + jyy <= 0 or 2.0 * root / (jxx + jyy) < 0.9:  # coherence: one straight edge
        return None
    th = 0.5 * math.atan2(2.0 * jxy, jxx - jyy)
    yy, xx = np.mgrid[-h:h + 1, -h:h + 1].astype(float)
    d = xx * math.cos(th) + yy * math.sin(th)
    t = -xx * math.sin(th) + yy * math.cos(th)
    g2 = gx * gx + gy * gy
    keep = np.abs(t) <= 0.6 * h
    dd, vv = d[keep] - float((d * g2).sum() / g2.sum()), p[keep]
    if not (np.any(dd > 0) and np.any(dd < 0)):
        return None
    lo, hi = np.percentile(vv[dd < 0], 10), np.percentile(vv[dd > 0], 90)
    if not abs(hi - lo) > 0.05:
        return None

    def res(q):
        return q[1] + q[0] * generalized_gaussian_esf(dd - q[2], q[3], q[4], th) - vv

    sol = least_squares(res, [hi - lo, lo, 0.0, max(sig0, 0.4), 2.0],
                        bounds=([-2.0, -1.0, -3.0, SIGMA_LOW, BETA_RANGE[0]], [2.0, 2.0, 3.0, 80.0, BETA_RANGE[1]]),
                        loss="soft_l1", f_scale=0.01, diff_step=1e-3)
    a, _, _, sg, be = sol.x
    return EdgeFit(cy, cx, float(sg), float(be), float(abs(a)), float(np.median(np.abs(sol.fun)) / abs(a)), th)


def fit_edges(frame, *, max_edges: int = 40, **settings) -> list:
    """ESF fits of the straight step edges of one frame (steps 1-3 of the module docstring).

    Parameters
    ----------
    frame : numpy.ndarray
        An image (:func:`blurlib.estimate.blur_map`'s inputs).
    max_edges : int
        At most this many VALID blocks, evenly spread over them, are fitted.
    **settings
        Passed to :func:`blurlib.estimate.blur_map` for step 1 (``noise``, ``defects``, ...;
        not ``psf``).

    Returns
    -------
    list of EdgeFit
        Every fit, the ones step 4 drops included (judge ``residual`` and ``contrast``).
    """
    if "psf" in settings:
        raise TypeError("fit_edges selects edges with the Gaussian estimator; psf= is not taken")
    lum, _ = as_luminance(frame)
    bm = blur_map(frame, **settings)
    iy, ix = np.nonzero(bm.valid)
    if iy.size > max_edges:
        pick = np.unique(np.linspace(0, iy.size - 1, max_edges).round().astype(int))
        iy, ix = iy[pick], ix[pick]
    out = []
    for r, c in zip(iy, ix):
        f = _fit_patch(lum, int((r + 0.5) * bm.block), int((c + 0.5) * bm.block), float(bm.sigma[r, c]))
        if f is not None:
            out.append(f)
    return out


# --- frames -> model ---------------------------------------------------------------------------------
def _frame_reading(fits, min_edges: int):
    good = [f for f in fits if f.residual <= 0.05 and f.contrast >= 0.1]
    if len(good) < min_edges:
        return None
    return (float(np.median([f.sigma for f in good])), float(np.median([f.beta for f in good])), len(good))


def _logistic(p, x):
    lo, hi, mid, width = p
    return lo + (hi - lo) / (1.0 + np.exp(-(x - mid) / width))


def _nodes(sig: np.ndarray, beta: np.ndarray):
    """beta against log2 sigma: a logistic step from a near-focus shape to a defocused one,
    fitted robustly to the frames, sampled a quarter of an octave apart over their blur."""
    x = np.log2(sig)
    lo, hi = float(x.min()), float(x.max())
    centres = np.arange(lo, hi + 1e-9, 0.25) if hi > lo + 0.25 else np.array([lo, lo + 0.25])
    if sig.size < 4 or np.ptp(beta) < 1e-6:
        return [float(v) for v in 2.0 ** centres], [float(np.median(beta))] * centres.size
    p0 = [float(np.percentile(beta, 10)), float(np.percentile(beta, 90)), 0.5 * (lo + hi), 0.5]
    sol = least_squares(lambda p: _logistic(p, x) - beta, p0, loss="soft_l1", f_scale=0.3,
                        bounds=([BETA_RANGE[0], BETA_RANGE[0], lo - 2.0, 0.1], [BETA_RANGE[1], BETA_RANGE[1], hi + 2.0, 4.0]))
    return [float(v) for v in 2.0 ** centres], [float(v) for v in _logistic(sol.x, centres)]


def measure_psf(frames, *, name: str = "measured", min_edges: int = 3, max_edges: int = 40,
                **settings) -> MeasuredPSF:
    """Measure a lens's PSF shape from the step edges of a set of frames.

    Parameters
    ----------
    frames : sequence of numpy.ndarray, or an ImageSequence
        Frames of one camera and lens setting at a spread of blurs: an approach or a focal
        sweep of a scene with straight, isolated step edges (module docstring).
    name : str
        The model's name; a short hash of its nodes is appended (``measured-1a2b3c4d``), so
        two different measurements never share tables.
    min_edges : int
        Edges a frame needs to count (>= 1).
    max_edges : int
        Edges fitted per frame at most (>= 1).
    **settings
        Passed to :func:`blurlib.estimate.blur_map` when selecting edges (``noise``,
        ``defects``, ``block``, ...).

    Returns
    -------
    MeasuredPSF
        Its ``info`` holds the per-frame readings (``sigma_px``, ``beta``, ``n_edges``; NaN
        for a frame with too few edges).

    Raises
    ------
    TypeError, ValueError
        Bad arguments; fewer than two frames with ``min_edges`` good edges.
    """
    frames = list(getattr(frames, "frames", frames))
    if not frames:
        raise ValueError("frames must hold at least two frames, got none")
    if not isinstance(name, str) or not name:
        raise TypeError(f"name must be a non-empty string, got {name!r}")
    for nm, v in (("min_edges", min_edges), ("max_edges", max_edges)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{nm} must be an int >= 1, got {v!r}")
    per = []
    for f in frames:
        per.append(_frame_reading(fit_edges(f, max_edges=max_edges, **settings), min_edges))
    ok = [p for p in per if p is not None]
    if len(ok) < 2:
        raise ValueError(f"frames must show straight step edges: {len(ok)} of {len(frames)} frames had "
                         f"{min_edges} or more edges whose ESF fits (at least two frames are needed)")
    sig = np.array([p[0] for p in ok])
    beta = np.array([p[1] for p in ok])
    sn, bn = _nodes(sig, beta)
    info = {"n_frames": len(frames), "n_frames_used": len(ok), "n_edges": int(sum(p[2] for p in ok)),
            "min_edges": int(min_edges), "max_edges": int(max_edges),
            "per_frame": [{"sigma_px": p[0] if p else math.nan, "beta": p[1] if p else math.nan,
                           "n_edges": p[2] if p else 0} for p in per]}
    digest = hashlib.sha256(json.dumps([sn, bn]).encode()).hexdigest()[:8]
    return _model(f"{name}-{digest}", sn, bn, 2.0 * float(sig.max()), info)


# --- on disk ------------------------------------------------------------------------------------------
def psf_from_dict(d: dict) -> MeasuredPSF:
    """The model a :meth:`MeasuredPSF.to_dict` dict (a :func:`save_psf` file) describes."""
    if not isinstance(d, dict) or d.get("format") != "blurlib-measured-psf":
        raise ValueError(f"not a measured PSF (format 'blurlib-measured-psf'), got {str(d)[:80]!r}")
    if d.get("version") != PSF_FILE_VERSION:
        raise ValueError(f"measured PSF version {d.get('version')!r}, this blurlib reads version {PSF_FILE_VERSION}")
    try:
        top = float(d["sizes_px"][1])
        return _model(str(d["name"]), d["sigma_nodes_px"], d["beta_nodes"], top, d.get("measured", {}))
    except (KeyError, IndexError, TypeError) as exc:
        raise ValueError(f"measured PSF is missing a field or has a wrong one: {exc!r}") from None


def save_psf(model: MeasuredPSF, path) -> Path:
    """Write ``model`` to a JSON file (:meth:`MeasuredPSF.to_dict`); returns the path."""
    if not isinstance(model, MeasuredPSF):
        raise TypeError(f"model must be a MeasuredPSF (from measure_psf), got {type(model).__name__}")
    path = Path(path)
    path.write_text(json.dumps(model.to_dict(), indent=1, allow_nan=True) + "\n")
    return path


def load_psf(path) -> MeasuredPSF:
    """Read a model written by :func:`save_psf`."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"measured PSF file not found: {str(path)!r}")
    try:
        d = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"measured PSF file {str(path)!r} is not JSON: {exc}") from None
    return psf_from_dict(d)
