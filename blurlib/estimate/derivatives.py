"""Stages 1 and 3 of the estimator: derivative kernels, pyramid planes, sub-pixel peaks.

Part of :mod:`blurlib.estimate` (see its docstring for the method). A level's three
derivative images are sampled Gaussian derivatives across the edge's dominant axis and a
fixed ALONG_EDGE Gaussian along it; coarse levels run on planes of a Gaussian pyramid with
the same small kernels; the derivative peaks are read at the sub-pixel edge position by a
log-quadratic interpolation.
"""

from __future__ import annotations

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


def _gradient(lum: np.ndarray, t: float):
    g, dg = _kernels(float(t))
    gx = cv2.sepFilter2D(lum, cv2.CV_32F, dg, g, borderType=cv2.BORDER_REFLECT)
    gy = cv2.sepFilter2D(lum, cv2.CV_32F, g, dg, borderType=cv2.BORDER_REFLECT)
    return gx, gy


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


class _Plane:
    """One pyramid plane: the image at 1/2^d resolution and what the measurement needs."""

    def __init__(self, lum, depth, prefilter_var, sat, noise):
        self.lum = lum
        self.depth = depth
        self.prefilter_var = prefilter_var  # blur the pyramid added, in full-resolution px^2
        self.sat = sat
        self.noise = noise
        self._gxi, self._gyi = _gradient(lum, ALONG_EDGE)
        self.horiz = np.abs(self._gxi) >= np.abs(self._gyi)
        self.ge_norm2 = float((_kernels(ALONG_EDGE)[0].astype(float) ** 2).sum())
        self._abs: dict = {}
        # the isotropic gradient at ALONG_EDGE is also the across-edge derivative at that scale
        self._signed: dict = {float(ALONG_EDGE): (self._gxi, self._gyi)}

    def cos2(self, ys, xs) -> np.ndarray:
        """cos^2 of the edge normal's angle to the x axis at the given pixels."""
        gx, gy = self._gxi[ys, xs].astype(float), self._gyi[ys, xs].astype(float)
        return gx * gx / np.maximum(gx * gx + gy * gy, 1e-30)

    def signed(self, t):
        """d/dx and d/dy at scale t (plane px) across, ALONG_EDGE along the axis."""
        t = float(t)
        if t not in self._signed:
            g, dg = _kernels(t)
            ge, _ = _kernels(ALONG_EDGE)
            gx = cv2.sepFilter2D(self.lum, cv2.CV_32F, dg, ge, borderType=cv2.BORDER_REFLECT)
            gy = cv2.sepFilter2D(self.lum, cv2.CV_32F, ge, dg, borderType=cv2.BORDER_REFLECT)
            self._signed[t] = (gx, gy)
        return self._signed[t]

    def grad(self, t):
        """|d/dx| and |d/dy| (whole arrays: only the middle scale needs them, for NMS)."""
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
