"""The per-plane edge measurement in bands of rows (issue 29): ``_kernels.run_measure_plane``
with several workers against one, on planes of a real pattern, with a saturated patch, the
straightness check and the line model's outputs (edge pixels, the ambiguous pixels' list in
its order): the same sums, flags and lists, bit for bit.
"""

import numpy as np
import pytest

from blurlib.estimate import _kernels as kn
from blurlib.estimate.derivatives import ALONG_EDGE, _half_kernels
from blurlib.simulate.patterns import checkerboard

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
