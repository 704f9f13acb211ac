"""Inversion tables of PSF models, measured with the estimator's own measurement.

Part of :mod:`blurlib.estimate` (docs/psf-models.md). For a level ``(sigma_a, sigma_b)`` the
estimator measures per block the ratio ``r = sum(g0 - g1) / sum(g1 - g2)`` of derivative
peaks. A Gaussian edge has a closed form ``r(sigma)`` (:func:`.models.reblur_ratio`); for any
other PSF a :class:`LevelTable` records ``r`` as a function of the model's moment-matched
sigma and of the edge's orientation, measured by running the level's measurement (the same
luminance path, pyramid decimation, derivative filters, pre-smoothing, edge-pixel selection
and sub-pixel peak reading) on noiseless straight edges the model draws
(:meth:`.PSFModel.edge_image`), over its sizes, :data:`THETAS` orientations and
:data:`N_OFFSETS` sub-pixel offsets, the median over offsets being the entry. A block's
ratio is inverted on its orientation's curve.

The tables are deterministic (no noise, fixed grids). The disc's tables for the
levels of :data:`.scales.TABULATED_LEVELS` ship with the package in ``tables/disc.npz``, made by::

    blurlib dev tables --build

(a few minutes); any other model, level set or setting is built at first use and kept in
memory (:func:`save_tables` / :func:`load_tables` keep them on disk). The machinery only
needs a model's ``profile(size, theta)``, so other edge-like structures can reuse it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .derivatives import _kn, _pyramid_depth
from .edges import _measure_plane
from .frame import _prepare, prepare_frame
from .models import DISC, PSFModel
from .scales import LEVEL_UPPER, TABULATED_LEVELS, _measure_levels
from .settings import EstimatorSettings

__all__ = ["LevelTable", "level_table", "model_tables", "save_tables", "load_tables",
           "THETAS", "N_OFFSETS", "TABLE_DIR", "rebuild_shipped", "describe_tables"]

#: Edge-normal orientations (radians) of the table-building edges: 0 to 45 degrees (the
#: others follow by the pixel grid's symmetries).
THETAS = tuple(float(t) for t in np.linspace(0.0, math.pi / 4.0, 6))
#: Sub-pixel offsets per edge, spread over one pixel of the level's pyramid plane.
N_OFFSETS = 3
#: Where the shipped tables live.
TABLE_DIR = Path(__file__).parent / "tables"
#: Version of the table format and of the measurement it records (bump when either changes).
TABLE_VERSION = 2

_CACHE: dict = {}


@dataclass(frozen=True, eq=False)
class LevelTable:
    """One level's measured curves: model sigma (px) -> ratio of the level, per orientation.

    Attributes
    ----------
    pair : (sigma_a, sigma_b)
        The level (px).
    sigma : numpy.ndarray
        ``(n,)`` moment-matched sigma (px) of the tabulated sizes, increasing.
    thetas : numpy.ndarray
        ``(m,)`` edge-normal angles (radians) to the profile's axis, 0 to 45 degrees.
    ratio : numpy.ndarray
        ``(m, n)`` median ratio ``sum(g0 - g1) / sum(g1 - g2)`` of the level over sub-pixel
        offsets, strictly decreasing in sigma; NaN outside each orientation's monotone run.
    spread : numpy.ndarray
        ``(m, n)`` half the range of the ratio over the offsets, relative to the ratio.

    Notes
    -----
    The orientation is a table axis because the estimator reads a profile along the
    pixel axis nearest the edge normal, stretched by ``1 / cos(theta)``: for a Gaussian the
    closed form undoes that exactly, for another PSF it is measured. A block's mean
    ``cos^2 theta`` (weighted like its ratio) picks the curve, interpolated between nodes.
    """

    pair: tuple
    sigma: np.ndarray
    thetas: np.ndarray
    ratio: np.ndarray
    spread: np.ndarray

    @cached_property
    def _compiled(self) -> tuple:
        """The table as :func:`._kernels.invert_table` reads it: ``(thetas, their indices as
        floats, -ratio, log(sigma))``, made once (NumPy's logarithm, as the reading's)."""
        th = np.ascontiguousarray(self.thetas, dtype=float)
        return (th, np.arange(th.size, dtype=float), np.ascontiguousarray(-self.ratio, dtype=float),
                np.log(np.asarray(self.sigma, dtype=float)))

    def invert(self, r, cos2=None):
        """Model sigma (px) of ratios ``r``, and masks: ratio above the table (blur below its
        range), below it (blur beyond its range).

        ``cos2``: cos^2 of the angle between edge normal and profile axis per value (0.5-1;
        default 1). Log sigma is interpolated linearly in the ratio along the curve between
        the two nearest orientations. Each value is read on its own (NaN ratios read NaN and
        neither mask), in one compiled pass (:func:`._kernels.invert_table`) between NumPy's
        ``arccos`` of the angle and ``exp`` of the reading (so the result is the NumPy
        reading's on every CPU).
        """
        x = np.ascontiguousarray(-np.asarray(r, dtype=float).ravel())  # increasing with sigma
        c2 = np.ones(x.size) if cos2 is None else np.broadcast_to(np.asarray(cos2, float).ravel(), (x.size,))
        log_sigma, lo, hi = _kn().invert_table(x, _angle(c2), *self._compiled)
        return np.exp(log_sigma), lo, hi

    def invert_level(self, r, dr, cos2, ok, strong, limit: float):
        """A level's blocks read on the table (:func:`blurlib.estimate.scales._invert_level`):
        ``est, eps, below, over, past`` from the ratios ``r``, their noise ``dr``, the blocks'
        ``cos2``, ``ok`` (a ratio) and ``strong`` (well out of the noise), and the large-blur
        limit of the ratio (:func:`.scales.ratio_limit`); ``eps = 0.5 (s(r - dr) - s(r + dr)) /
        s(r)``, inf where not finite. One compiled pass (:func:`._kernels.invert_table_level`)
        between NumPy's ``arccos`` and ``exp``, as :meth:`invert`."""
        nb = r.size
        c2 = np.broadcast_to(np.asarray(cos2, float).ravel(), (nb,))
        le, lh, ll, below, over, past = _kn().invert_table_level(
            np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(dr, dtype=float), _angle(c2), ok, strong,
            float(limit), *self._compiled)
        est = np.exp(le)
        with np.errstate(invalid="ignore", divide="ignore"):
            eps = 0.5 * (np.exp(lh) - np.exp(ll)) / est
        eps[~np.isfinite(eps)] = np.inf
        return est, eps, below, over, past


def _angle(cos2: np.ndarray) -> np.ndarray:
    """The profile angle (rad) of each ``cos^2``, clipped to 0.5-1: NumPy's float64 ``arccos``,
    whose last bits on an AVX-512 CPU are not the C library's (:func:`._kernels._table_read`)."""
    return np.ascontiguousarray(np.arccos(np.sqrt(np.clip(cos2, 0.5, 1.0))))


def _edge_side(pair, sigma: float, f: float) -> int:
    """Square image side (px) holding a level's kernels, the profile and the plane margin."""
    a, b = pair
    margin = (math.ceil(2.0 * b / f) + 1) * f
    half = max(4.0 * b, 3.0 * sigma) + margin + 4.0 * f
    step = 2 * int(f)
    return max(64, int(math.ceil(2.0 * half / step)) * step)


def _reading(img: np.ndarray, pair, presmooth, inversion: str, pyramid: bool) -> float:
    """The level's ratio of a noiseless image: all its (straight) edge pixels as one block."""
    side = min(img.shape)
    prep = _prepare(prepare_frame(img), EstimatorSettings(sigma_a=pair[0], sigma_b=pair[1], block=side,
                                                      inversion=inversion, presmooth=presmooth, min_edge_pixels=1))
    readings, _ = _measure_levels(prep, side, 8.0, 1, pyramid, _measure_plane, straight=True)
    return float(readings[0].ratio[0])


def _build_level(model: PSFModel, pair, presmooth, inversion: str, pyramid: bool,
                 thetas=THETAS, n_offsets: int = N_OFFSETS, sizes=None) -> LevelTable:
    """Measure one level's curves on the model's noiseless edges (see the module docstring).

    ``sizes`` (a subset of the model's) only for tests that rebuild part of a table.
    """
    d = _pyramid_depth((0.0, pair[0], pair[1])) if pyramid else 0
    f = 2.0**d
    a = pair[0]
    all_sizes = np.asarray(model.sizes)
    sig = model.sigmas()
    keep = (sig >= a / 10.0) & (sig <= 2.0 * LEVEL_UPPER * a)
    if sizes is not None:
        keep &= np.isin(all_sizes, np.asarray(sizes, float))
    thetas = np.asarray(thetas, float)
    med = np.full((thetas.size, int(keep.sum())), np.nan)
    spread = np.full_like(med, np.nan)
    misses = 0
    for i, (size, s) in enumerate(zip(all_sizes[keep], sig[keep])):
        side = _edge_side(pair, s, f)
        for j, th in enumerate(thetas):
            vals = []
            for k in range(n_offsets):
                off = f * (k + 0.31) / n_offsets  # over one plane pixel, off the pixel grid
                img = model.edge_image(size, (side, side), theta=th, offset=off)
                vals.append(_reading(img, pair, presmooth, inversion, pyramid))
            v = np.asarray(vals)
            if np.isfinite(v).sum() * 2 > v.size:
                ok = v[np.isfinite(v)]
                med[j, i] = float(np.median(ok))
                spread[j, i] = 0.5 * float(ok.max() - ok.min()) / abs(med[j, i])
        # past the level's reach the ratio stops falling: stop after two such sizes
        falling = i > 0 and np.any(np.isfinite(med[:, i]) & (med[:, i] < med[:, i - 1]))
        misses = 0 if (falling or i < 3) else misses + 1
        if misses >= 2:
            break
    return _monotone(tuple(float(v) for v in pair), sig[keep], thetas, med, spread)


def _run(reading: np.ndarray) -> tuple[int, int]:
    """Longest run of finite, strictly increasing values: (lo, hi)."""
    ok = np.isfinite(reading)
    best, start = (0, 0), None
    for i in range(reading.size + 1):
        good = i < reading.size and ok[i] and (start is None or reading[i] > reading[i - 1])
        if good and start is None:
            start = i
        elif not good and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = i if (i < reading.size and ok[i]) else None
    return best


def _monotone(pair, sigma, thetas, ratio, spread) -> LevelTable:
    """Keep each orientation's longest run of strictly decreasing ratios."""
    out = np.full_like(ratio, np.nan)
    for j in range(ratio.shape[0]):
        lo, hi = _run(-ratio[j])
        out[j, lo:hi] = ratio[j, lo:hi]
    cols = np.isfinite(out).any(axis=0)
    if cols.sum() < 2 or not np.all(np.isfinite(out).sum(axis=1) >= 2):
        raise RuntimeError(f"level {pair}: fewer than two increasing readings; cannot tabulate")
    lo, hi = np.argmax(cols), cols.size - np.argmax(cols[::-1])
    return LevelTable(pair, np.asarray(sigma[lo:hi], float), thetas.copy(), out[:, lo:hi], spread[:, lo:hi])


def _key(model, pair, presmooth, inversion, pyramid):
    return (model, (float(pair[0]), float(pair[1])), presmooth, inversion, bool(pyramid))


def level_table(model: PSFModel, pair, *, presmooth=None, inversion: str = "exact",
                pyramid: bool = True) -> LevelTable:
    """The table of ``model`` at level ``pair`` (px): cached, shipped, or measured now."""
    key = _key(model, pair, presmooth, inversion, pyramid)
    if key not in _CACHE and model is DISC:
        _load_shipped()
    if key not in _CACHE:
        _CACHE[key] = _build_level(model, pair, presmooth, inversion, pyramid)
    return _CACHE[key]


def model_tables(model: PSFModel, pairs, *, presmooth=None, inversion: str = "exact",
                 pyramid: bool = True):
    """One :class:`LevelTable` per level, or None for the analytic Gaussian."""
    if model.analytic:
        return None
    return [level_table(model, p, presmooth=presmooth, inversion=inversion, pyramid=pyramid)
            for p in pairs]


# --- on disk ------------------------------------------------------------------------------------
def _meta(model_name, presmooth, inversion, pyramid) -> dict:
    return {"version": TABLE_VERSION, "model": model_name, "presmooth": presmooth,
            "inversion": inversion, "pyramid": bool(pyramid), "thetas": list(THETAS),
            "n_offsets": N_OFFSETS}


def save_tables(model: PSFModel, path, pairs=TABULATED_LEVELS, *, presmooth=None,
                inversion: str = "exact", pyramid: bool = True) -> Path:
    """Write ``model``'s tables for ``pairs`` to an ``.npz`` file (built first if needed)."""
    path = Path(path)
    arrays = {"meta": np.array(json.dumps(_meta(model.name, presmooth, inversion, pyramid)))}
    for j, p in enumerate(pairs):
        t = level_table(model, p, presmooth=presmooth, inversion=inversion, pyramid=pyramid)
        arrays[f"pair_{j}"] = np.array(t.pair, float)
        arrays[f"sigma_{j}"] = t.sigma
        arrays[f"ratio_{j}"] = t.ratio
        arrays[f"spread_{j}"] = t.spread
        arrays[f"thetas_{j}"] = t.thetas
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)
    return path


def load_tables(model: PSFModel, path) -> int:
    """Read tables written by :func:`save_tables` into the cache for ``model``; how many.

    Raises ValueError if the file was written for another model name or table version.
    """
    with np.load(Path(path), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if meta.get("version") != TABLE_VERSION or meta.get("model") != model.name:
            raise ValueError(
                f"tables in {path} are for model {meta.get('model')!r} version "
                f"{meta.get('version')!r}, expected {model.name!r} version {TABLE_VERSION}"
            )
        n = 0
        while f"pair_{n}" in z:
            t = LevelTable(tuple(float(v) for v in z[f"pair_{n}"]), z[f"sigma_{n}"], z[f"thetas_{n}"],
                           z[f"ratio_{n}"], z[f"spread_{n}"])
            _CACHE[_key(model, t.pair, meta["presmooth"], meta["inversion"], meta["pyramid"])] = t
            n += 1
    return n


def _load_shipped() -> None:
    p = TABLE_DIR / "disc.npz"
    if p.exists() and not getattr(_load_shipped, "done", False):
        _load_shipped.done = True
        load_tables(DISC, p)


def rebuild_shipped(out=TABLE_DIR) -> Path:
    """Measure the disc's tables afresh (never from the shipped file) and write ``out/disc.npz``.

    ``blurlib dev tables --build`` runs this (a few minutes); returns the file written.
    """
    _load_shipped.done = True  # measure afresh, never reuse the shipped file
    return save_tables(DISC, Path(out) / "disc.npz")


def describe_tables() -> list[str]:
    """One line per tabulated level of the disc: its sigma range (px), reach and spread."""
    _load_shipped()
    lines = []
    for pair in TABULATED_LEVELS:
        t = level_table(DISC, pair)
        top = [float(t.sigma[np.isfinite(row)][-1]) for row in t.ratio]
        lines.append(f"disc ({pair[0]:.3g}, {pair[1]:.3g}): sigma {t.sigma[0]:.3f}-{t.sigma[-1]:.2f} px (reach per "
                     f"orientation {min(top):.1f}-{max(top):.1f} px), max relative spread over "
                     f"offsets {np.nanmax(t.spread):.4f}")
    return lines
