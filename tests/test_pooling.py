"""The estimator's one block pooling (estimate/pooling.py): every model's per-block sums."""

import numpy as np
import pytest

from blurlib.estimate import _kernels as kn
from blurlib.estimate.lines import model as lines
from blurlib.estimate.pooling import pool_sums


def _numpy_pool(a, k, nby, nbx):
    """The same sums in NumPy, in the same order: along the row over dx, then over dy."""
    g = np.asarray(a, float).reshape(a.shape[:-1] + (nby, nbx))
    p = np.zeros(a.shape[:-1] + (nby + 2 * k, nbx + 2 * k))
    p[..., k:k + nby, k:k + nbx] = g
    rows = p[..., :, 0:nbx]
    for dx in range(1, 2 * k + 1):
        rows = rows + p[..., :, dx:dx + nbx]
    out = rows[..., 0:nby, :]
    for dy in range(1, 2 * k + 1):
        out = out + rows[..., dy:dy + nby, :]
    return out.reshape(a.shape)


@pytest.mark.parametrize("shape, k", [((30, 40), 2), ((7, 5), 3), ((1, 1), 2), ((2, 9), 1), ((4, 4), 6)])
def test_compiled_pooling_equals_the_numpy_sums_bit_for_bit(shape, k):
    rng = np.random.default_rng(k)
    n = shape[0] * shape[1]
    a = rng.random((3, n)) * 10.0 ** rng.uniform(-8, 8, (3, n))
    for arr in (a, a[0]):
        got = pool_sums(arr, k, *shape)
        assert got.shape == arr.shape and np.array_equal(got, _numpy_pool(arr, k, *shape))


@pytest.mark.parametrize("seed", range(5))
def test_a_block_pools_its_neighbourhood_only_and_integers_add_exactly(seed):
    rng = np.random.default_rng(seed)
    nby, nbx, k = int(rng.integers(1, 12)), int(rng.integers(1, 12)), int(rng.integers(0, 4))
    a = rng.integers(0, 50, nby * nbx).astype(float)
    got = pool_sums(a, k, nby, nbx).reshape(nby, nbx)
    g = a.reshape(nby, nbx)
    for y in range(nby):
        for x in range(nbx):
            want = g[max(0, y - k):y + k + 1, max(0, x - k):x + k + 1].sum()
            assert got[y, x] == want
    # a window's blocks pool as in the whole grid: changing a block far away changes nothing
    if nbx > 2 * k + 1:
        b = a.reshape(nby, nbx).copy()
        b[:, -1] += 7.0
        moved = pool_sums(b.ravel(), k, nby, nbx).reshape(nby, nbx)
        assert np.array_equal(moved[:, :nbx - 1 - k], got[:, :nbx - 1 - k])


def test_the_step_and_line_sums_pool_with_the_same_function():
    rng = np.random.default_rng(3)
    nby, nbx, k, nb = 6, 7, 2, 42
    snum, sden, mc2 = rng.random(nb), rng.random(nb), rng.random(nb)
    cnt = rng.integers(0, 3, nb)
    ps, pd, pc, pm = kn.pool_blocks(snum, sden, mc2, cnt, k, nby, nbx)
    box = pool_sums(np.stack([snum, sden, mc2 * sden, cnt.astype(float)]), k, nby, nbx)
    own = cnt > 0
    assert np.array_equal(ps, np.where(own, box[0], 0.0)) and np.array_equal(pd, np.where(own, box[1], 0.0))
    assert np.array_equal(pc, np.where(own, np.rint(box[3]).astype(np.int64), 0))
    assert np.array_equal(pm, np.where(box[1] > 0, box[2] / np.where(box[1] > 0, box[1], 1.0), 1.0))
    sums = {kd: {key: rng.random(nb) for key in ("snum", "sden", "sd", "sw")} | {"cnt": cnt.copy()}
            for kd in (lines.BAR, lines.GRATING)}
    pooled = lines.pool_sums(sums, k, nby, nbx)
    for kd in (lines.BAR, lines.GRATING):
        assert np.array_equal(pooled[kd]["sd"], np.where(own, pool_sums(sums[kd]["sd"], k, nby, nbx), 0.0))
