"""The edge measurement's row derivatives (issue 29): where a row holds many edge pixels the
fine and coarse derivatives are filtered over their span in one vectorised pass
(``_kernels._xrow``, ``_kernels._ycols``) instead of three sums per pixel; both must be the
plane's values bit for bit (``deriv_x_at`` / ``deriv_y_at``, themselves the whole-plane
filters' values: tests/test_kernels.py), at the border (reflected) and inside, for the radii
passed as literals and another.
"""

import numpy as np
import pytest

from blurlib.estimate import _kernels as kn
from blurlib.estimate.derivatives import ALONG_EDGE, _half_kernels
from blurlib.simulate.patterns import checkerboard

RNG = np.random.default_rng(29)


@pytest.mark.parametrize("t", [1.0, 1.41421356, 2.0, 2.82842712, 4.0, 5.65685425, 3.1])
def test_a_rows_x_derivatives_are_the_pixels_bit_for_bit(t):
    c = _half_kernels(t)[1]
    S = (RNG.random((40, 90), dtype=np.float32) * 3 - 1).astype(np.float32)
    r = c.size - 1
    buf = np.empty(90 + 2 * r + 4, np.float32)
    for x0, x1 in ((0, 90), (1, 30), (50, 89), (17, 18)):
        dst = np.empty(x1 - x0, np.float32)
        kn._xrow(S, c, 7, x0, x1, buf, dst)
        ref = np.array([kn.deriv_x_at(S, c, 7, x) for x in range(x0, x1)], np.float32)
        assert np.array_equal(dst.view(np.uint32), ref.view(np.uint32))


@pytest.mark.parametrize("t", [1.0, 1.41421356, 2.0, 2.82842712, 4.0, 5.65685425, 3.1])
def test_a_rows_y_derivatives_are_the_pixels_bit_for_bit(t):
    c = _half_kernels(t)[1]
    r = c.size - 1
    H = 2 * r + 9
    S = (RNG.random((H, 70), dtype=np.float32) * 3 - 1).astype(np.float32)
    work = np.full((9, 80), np.nan, np.float32)
    for y in range(r + 1, H - r - 1):
        kn._ycols(S, c, y, 3, 66, work, 3)
        for k in range(3):
            ref = np.array([kn.deriv_y_at(S, c, y - 1 + k, x) for x in range(3, 66)], np.float32)
            assert np.array_equal(work[3 + k, :63].view(np.uint32), ref.view(np.uint32))


@pytest.mark.parametrize("lines", [False, True])
def test_measuring_a_plane_in_bands_is_measuring_it_whole(lines):
    """run_measure_plane with 1 and 3 workers on random planes: sums, flags, edge pixels and the
    ambiguous pixels' list (in the same order) identical."""
    lum = (checkerboard(2.0, 40.0, (200, 150), seed=4) / np.float32(255)).astype(np.float32)
    lum[120:, :] = np.rot90(checkerboard(1.2, 30.0, (150, 80), seed=5), 1)[:, :150] / np.float32(255)
    H, W = lum.shape
    gs, ka = _half_kernels(ALONG_EDGE)
    kb, c0, c2 = _half_kernels(2.0)[1], _half_kernels(1.0)[1], _half_kernels(4.0)[1]
    planes = tuple(np.zeros((H, W), np.float32) for _ in range(6))
    Sx, Sy, gxi, gyi, g1x, g1y = planes
    kn.smooth_x(lum, gs, Sx, 0, H, 0, W)
    kn.smooth_y(lum, gs, Sy, 0, H, 0, W)
    kn.deriv_x2(Sy, ka, kb, gxi, g1x, 0, H, 0, W)
    kn.deriv_y2(Sx, ka, kb, gyi, g1y, 0, H, 0, W)
    near = np.zeros((H, W), np.uint8)
    near[30:90, 60:120] = 1
    rect, grid = (9, 191, 9, 141, 192, 144), (1, 16, 0, 0, H // 16, W // 16)
    checks = (np.float32(1e-3), 10, np.float32(0.3), lines, 1.5, 0.06, 1e-3)
    out = []
    for workers in (1, 3):
        edge = np.zeros((H, W), bool) if lines else np.zeros((0, 0), bool)
        amb = np.zeros(H * W if lines else 0, np.int64)
        res = kn.run_measure_plane(planes, c0, c2, near, rect, grid, checks, (edge, amb, amb.copy()), workers)
        out.append((res, edge, amb))
    (r1, e1, a1), (r3, e3, a3) = out
    assert r1[3].sum() > 100 and r1[7] == r3[7] and r1[4].any() and r1[6].any()
    for x, y in zip(r1[:7], r3[:7]):
        assert np.array_equal(x, y)
    assert np.array_equal(e1, e3) and np.array_equal(a1, a3)
