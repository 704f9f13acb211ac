"""Stages 1 and 3 of the estimator: derivative kernels, pyramid planes, sub-pixel peaks.

Part of :mod:`blurlib.estimate` (see its docstring for the method). A level's three
derivative images are sampled Gaussian derivatives across the edge's dominant axis and a
fixed ALONG_EDGE Gaussian along it; coarse levels run on planes of a Gaussian pyramid with
the same small kernels; the derivative peaks are read at the sub-pixel edge position by a
log-quadratic interpolation.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from functools import lru_cache

import cv2
import numpy as np

__all__ = ["ALONG_EDGE", "PYRDOWN_VAR", "PYRAMID_MIN_SIGMA_A"]

#: Smoothing (px) along the edge, the same at every scale, so that a modulation along the
#: edge (a corner, a junction) multiplies all three measurements alike and cancels.
ALONG_EDGE = 1.0


@lru_cache(maxsize=64)
def _kernels(t: float) -> tuple[np.ndarray, np.ndarray]:
    """Sampled Gaussian and Gaussian-derivative kernels of std ``t`` (px), unit gain."""
    if t <= 0:
        return np.array([0.0, 1.0, 0.0], np.float32), np.array([0.5, 0.0, -0.5], np.float32)
    rad = max(1, int(math.ceil(4.0 * t)))
    x = np.arange(-rad, rad + 1, dtype=np.float64)
    g = np.exp(-(x * x) / (2.0 * t * t))
    g /= g.sum()
    dg = -x * g / (t * t)
    dg /= -(x * dg).sum()  # a unit ramp has unit derivative
    # cv2 correlates: flip the odd kernel so the response is +d/dx
    return g.astype(np.float32), dg[::-1].copy().astype(np.float32)


@lru_cache(maxsize=256)
def _gradient_noise_aniso(t: float) -> float:
    """Std of the across-edge derivative at scale t (ALONG_EDGE along) for unit noise."""
    g, dg = _kernels(float(t))
    ge, _ = _kernels(ALONG_EDGE)
    return float(np.sqrt((dg.astype(float) ** 2).sum() * (ge.astype(float) ** 2).sum()))


@lru_cache(maxsize=256)
def _diff_noise(ta: float, tb: float) -> float:
    """Variance of the difference of 1-D derivative filters at scales ta, tb (unit noise)."""
    ga, da = _kernels(float(ta))
    gb, db = _kernels(float(tb))
    n = max(ga.size, gb.size)

    def pad(k):
        k = k.astype(float)
        p = (n - k.size) // 2
        return np.pad(k, (p, p))

    da, db = pad(da), pad(db)
    return float((da - db) @ (da - db))


@lru_cache(maxsize=1)
def _ge_norm2() -> float:
    """Sum of the squared taps of the ALONG_EDGE Gaussian (the noise gain of the along-edge
    smoothing)."""
    return float((_kernels(ALONG_EDGE)[0].astype(float) ** 2).sum())


_KN = None
#: Threads measuring one frame (``blur_map(..., workers=)``): set for the duration of a call
#: by :func:`using_workers`, read where a plane is measured (1: one thread, the default).
_WORKERS: contextvars.ContextVar = contextvars.ContextVar("blurlib_workers", default=1)


def current_workers() -> int:
    """The threads the current call may use for one frame (``workers=`` of :func:`blur_map`)."""
    return _WORKERS.get()


@contextlib.contextmanager
def using_workers(workers):
    """Measure with ``workers`` threads (an int >= 1) inside the ``with``; ``None`` keeps the
    current setting. The maps are the same bit for bit whatever the number."""
    if workers is None:
        yield
        return
    token = _WORKERS.set(_kn().check_workers(workers))
    try:
        yield
    finally:
        _WORKERS.reset(token)


def _kn():
    """The compiled kernels (:mod:`._kernels`), imported on first use (numba loads then, not
    at ``import blurlib``) and kept: an import statement per call costs a microsecond."""
    global _KN
    if _KN is None:
        from . import _kernels

        _KN = _kernels
    return _KN


def _log3(mag: np.ndarray, ys, xs, horiz):
    """Log magnitudes at an edge pixel and its two neighbours along the dominant axis."""
    dy = np.where(horiz, 0, 1)
    dx = np.where(horiz, 1, 0)
    tiny = 1e-12  # float64 from here on: only edge pixels, and the ratio takes differences
    lm = np.log(np.maximum(np.abs(mag[ys - dy, xs - dx].astype(np.float64)), tiny))
    l0 = np.log(np.maximum(np.abs(mag[ys, xs].astype(np.float64)), tiny))
    lp = np.log(np.maximum(np.abs(mag[ys + dy, xs + dx].astype(np.float64)), tiny))
    return lm, l0, lp


def _edge_offset(mag: np.ndarray, ys, xs, horiz) -> np.ndarray:
    """Sub-pixel position of the derivative's peak along the axis (px, in [-0.5, 0.5])."""
    lm, l0, lp = _log3(mag, ys, xs, horiz)
    curv = lm - 2.0 * l0 + lp
    ok = curv < -1e-9
    d = np.where(ok, (lm - lp) / (2.0 * np.where(ok, curv, -1.0)), 0.0)
    return np.clip(d, -0.5, 0.5)


def _peak(mag: np.ndarray, ys, xs, horiz, delta) -> np.ndarray:
    """Gradient magnitude at sub-pixel offset ``delta`` across the edge.

    A log-quadratic interpolation through three samples: exact for a Gaussian profile, which
    is what the gradient of a Gaussian-blurred step is. The offset comes from the middle scale
    (:func:`_edge_offset`), where it is best determined, so noisy or flat profiles at other
    scales are interpolated, never extrapolated to a vertex of their own.
    """
    lm, l0, lp = _log3(mag, ys, xs, horiz)
    return np.exp(l0 + 0.5 * delta * (lp - lm) + 0.5 * delta * delta * (lp - 2.0 * l0 + lm))


# --- pyramid planes and the per-plane measurement ----------------------------------------------
#: Variance (px^2, of the plane it is applied to) of OpenCV's pyrDown 5-tap binomial filter.
PYRDOWN_VAR = 1.0
#: A level runs on the pyramid plane where its sigma_a is at least this (plane px).
PYRAMID_MIN_SIGMA_A = 2.0


def _pyramid_depth(scales) -> int:
    """Pyramid plane for a level: halve while sigma_a stays >= PYRAMID_MIN_SIGMA_A."""
    a = scales[1]
    d = 0
    while a / 2.0 ** (d + 1) >= PYRAMID_MIN_SIGMA_A - 1e-9:
        d += 1
    return d


def _half(k: np.ndarray) -> np.ndarray:
    """The centre and the +x side of a symmetric or antisymmetric cv2 kernel (the form
    :mod:`._kernels` takes): ``c[j]`` is the tap at offset +j."""
    r = k.size // 2
    return np.ascontiguousarray(k[r:], dtype=np.float32)


@lru_cache(maxsize=64)
def _half_kernels(t: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_kernels` of std ``t`` (px) in the half form of :mod:`._kernels`."""
    g, dg = _kernels(float(t))
    return _half(g), _half(dg)


def _expand(rect, m: int, shape) -> tuple[int, int, int, int]:
    """A rectangle ``(y0, y1, x0, x1)`` widened by ``m`` px on each side, inside the plane."""
    y0, y1, x0, x1 = (int(v) for v in rect)
    H, W = shape
    return max(0, y0 - m), min(H, y1 + m), max(0, x0 - m), min(W, x1 + m)


def _union(a, b):
    if a is None or _empty(a):
        return b
    if _empty(b):
        return a
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


def _empty(rect) -> bool:
    return rect[1] <= rect[0] or rect[3] <= rect[2]


def _contains(a, b) -> bool:
    if _empty(b):
        return True
    return a is not None and a[0] <= b[0] and b[1] <= a[1] and a[2] <= b[2] and b[3] <= a[3]


class _Plane:
    """One pyramid plane: the image at 1/2^d resolution and its filtered planes, made on demand.

    The derivatives are separable (module docstring): ``smoothed`` gives the plane smoothed by
    ALONG_EDGE along y (``S_y``, for the derivatives in x) and along x (``S_x``), and
    ``derivative(t, rect)`` the 1-D derivative at scale t across, each computed only on the
    rectangle asked for (:mod:`._kernels`; a window of :func:`blurlib.mean_blur` needs a part
    of each plane). ``signed(t)`` is the whole plane, for the reference implementation and the
    line model; its values are the same, bit for bit.
    """

    def __init__(self, lum, depth, prefilter_var, sat, noise):
        self.lum = lum
        self.depth = depth
        self.prefilter_var = prefilter_var  # blur the pyramid added, in full-resolution px^2
        self.sat = sat
        self.noise = noise
        self.shape = lum.shape
        self.full = (0, lum.shape[0], 0, lum.shape[1])
        self.ge_norm2 = _ge_norm2()
        self._s = None  # (S_x, S_y, rect where valid)
        self._d: dict = {}  # t -> (d/dx, d/dy, rect where valid)
        self._abs: dict = {}
        self._horiz = None

    def smoothed(self, rect) -> tuple[np.ndarray, np.ndarray]:
        """(S_x, S_y): the plane smoothed by ALONG_EDGE along x / along y, valid on ``rect``."""
        kn = _kn()
        rect = tuple(int(v) for v in rect)  # one kernel signature (int64) whatever the caller's ints
        if self._s is None:
            self._s = (np.empty(self.shape, np.float32), np.empty(self.shape, np.float32), None)
        sx, sy, old = self._s
        if not _contains(old, rect):
            rect = _union(old, rect)
            g, _ = _half_kernels(ALONG_EDGE)
            kn.smooth_x(self.lum, g, sx, *rect)
            kn.smooth_y(self.lum, g, sy, *rect)
            self._s = (sx, sy, rect)
        return self._s[0], self._s[1]

    def derivative(self, t, rect) -> tuple[np.ndarray, np.ndarray]:
        """d/dx and d/dy at scale t (plane px) across, ALONG_EDGE along, valid on ``rect``."""
        return self.derivatives(t, t, rect)[0]

    def derivatives(self, ta, tb, rect):
        """:meth:`derivative` at two scales, filtered in one pass: ``((gx_a, gy_a), (gx_b, gy_b))``."""
        kn = _kn()
        ta, tb = float(ta), float(tb)
        rect = tuple(int(v) for v in rect)
        todo = [t for t in dict.fromkeys((ta, tb)) if t not in self._d or not _contains(self._d[t][2], rect)]
        if todo:
            for t in todo:
                if t not in self._d:
                    self._d[t] = (np.empty(self.shape, np.float32), np.empty(self.shape, np.float32), None)
                rect = _union(self._d[t][2], rect)
            ka = _half_kernels(todo[0])[1]
            kb = _half_kernels(todo[-1])[1]
            r = max(ka.size, kb.size) - 1
            y0, y1, x0, x1 = rect
            H, W = self.shape
            sx, sy = self.smoothed((max(0, y0 - r), min(H, y1 + r), max(0, x0 - r), min(W, x1 + r)))
            da, db = self._d[todo[0]], self._d[todo[-1]]
            if len(todo) == 1:
                kn.deriv_x(sy, ka, da[0], *rect)
                kn.deriv_y(sx, ka, da[1], *rect)
            else:
                kn.deriv_x2(sy, ka, kb, da[0], db[0], *rect)
                kn.deriv_y2(sx, ka, kb, da[1], db[1], *rect)
            for t in todo:
                self._d[t] = (self._d[t][0], self._d[t][1], rect)
        return self._d[ta][:2], self._d[tb][:2]

    def signed(self, t):
        """d/dx and d/dy at scale t (plane px) across, ALONG_EDGE along the axis (whole plane)."""
        return self.derivative(t, self.full)

    @property
    def _gxi(self) -> np.ndarray:
        """The isotropic gradient's d/dx (ALONG_EDGE both ways): the derivative at ALONG_EDGE."""
        return self.signed(ALONG_EDGE)[0]

    @property
    def _gyi(self) -> np.ndarray:
        return self.signed(ALONG_EDGE)[1]

    @property
    def horiz(self) -> np.ndarray:
        """Where the edge's dominant axis is x (|d/dx| >= |d/dy| of the isotropic gradient)."""
        if self._horiz is None:
            self._horiz = np.abs(self._gxi) >= np.abs(self._gyi)
        return self._horiz

    def cos2(self, ys, xs) -> np.ndarray:
        """cos^2 of the edge normal's angle to the x axis at the given pixels."""
        gx, gy = self._gxi[ys, xs].astype(float), self._gyi[ys, xs].astype(float)
        return gx * gx / np.maximum(gx * gx + gy * gy, 1e-30)

    def grad(self, t):
        """|d/dx| and |d/dy| at scale t (whole planes: the line model's peak reading)."""
        t = float(t)
        if t not in self._abs:
            gx, gy = self.signed(t)
            self._abs[t] = (np.abs(gx), np.abs(gy))
        return self._abs[t]


class _Pyramid:
    """Planes made on demand: plane d+1 is cv2.pyrDown of plane d."""

    def __init__(self, lum, sat, noise0):
        self._planes = {0: _Plane(lum, 0, 0.0, sat, noise0)}
        self._noise0 = noise0

    def get(self, d: int) -> _Plane:
        if d not in self._planes:
            prev = self.get(d - 1)
            lum = cv2.pyrDown(prev.lum, borderType=cv2.BORDER_REFLECT)
            sat = None
            if prev.sat is not None:
                sat = cv2.dilate(prev.sat, np.ones((3, 3), np.uint8))[::2, ::2]
                sat = np.ascontiguousarray(sat[: lum.shape[0], : lum.shape[1]])
            # the binomial filter's variance is 1 px^2 of the finer plane = 4^(d-1) full px^2
            var = prev.prefilter_var + PYRDOWN_VAR * 4.0 ** (d - 1)
            # The plane's noise is the full-resolution noise, low-passed and decimated: no
            # longer white, so a Laplacian estimate on the plane would under-read it (~3x at
            # d = 2). For the smooth derivative filters used on it, it acts like white noise
            # of std noise0 / 2^d (a derivative at plane scale t is one at full scale 2^d t,
            # per plane px): the precision prediction uses that.
            noise = self._noise0 / 2.0**d
            self._planes[d] = _Plane(lum, d, var, sat, noise)
        return self._planes[d]
