"""The texture model's fast path (blurlib/estimate/texture/model.py, docs/realtime.md "How the fast
path works", 8).

Measuring only the blocks wanted (and their pooling neighbours, in the rectangles ``_cover``
chooses) reads them bit for bit as measuring the whole grid does; ``_cover`` holds every
wanted block once and cuts distant ones apart; the compiled block sums and pooling
(``_kernels.block_energy``, ``pool_sums``) equal the NumPy code bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from blurlib.simulate.patterns import random_phase_texture
from blurlib.estimate import GAUSSIAN
from blurlib.estimate.texture import model as tx


def _prepared(img, block):
    from blurlib.estimate.frame import _prepare, prepare_frame
    from blurlib.estimate.settings import EstimatorSettings

    return _prepare(prepare_frame(img), EstimatorSettings(block=block))


def _masks(nby, nbx, rng):
    """Sets of wanted blocks: scattered, two clusters far apart, one corner block, the border
    ring, every block."""
    scattered = rng.random((nby, nbx)) < 0.06
    clusters = np.zeros((nby, nbx), bool)
    clusters[1:3, 1:4] = True
    clusters[nby - 3:nby - 1, nbx - 2:] = True
    corner = np.zeros((nby, nbx), bool)
    corner[0, nbx - 1] = True
    ring = np.ones((nby, nbx), bool)
    ring[1:-1, 1:-1] = False
    return {"scattered": scattered, "clusters": clusters, "corner": corner, "ring": ring,
            "all": np.ones((nby, nbx), bool)}


@pytest.mark.parametrize("block", [16, 8, 24])
def test_measuring_only_the_wanted_blocks_reads_them_as_the_whole_grid_does(block):
    # each wanted block's reading must not depend on which other blocks are measured (its
    # pooled sums hold its own and its neighbours' pixels alone): the readings of the blocks
    # wanted equal, bit for bit, those of the whole grid, on the whole image and on a window's
    # sub-grid; the blocks not wanted get no reading
    rng = np.random.default_rng(21)
    img = random_phase_texture(2.0, 1.5, (251, 333), seed=5)
    prep = _prepared(img, block)
    grids = [None, (2, prep.nby - 1, 3, prep.nbx - 2)]
    for grid in grids:
        p = prep if grid is None else dataclasses.replace(prep, nby=grid[1] - grid[0], nbx=grid[3] - grid[2])
        whole = tx.measure_blocks(p, block, True, GAUSSIAN, grid)
        assert np.isfinite(whole["sigma"]).sum() > 10
        for name, m in _masks(p.nby, p.nbx, rng).items():
            m = m.ravel()
            part = tx.measure_blocks(p, block, True, GAUSSIAN, grid, blocks=m)
            for key, v in whole.items():
                assert np.array_equal(part[key][m], v[m], equal_nan=True), (grid, name, key)
            assert not np.isfinite(part["sigma"][~m]).any() and np.all(part["level"][~m] == -1)
            assert not any(part[key][~m].any() for key in ("below", "beyond", "noisy", "unstable"))


def test_cover_holds_every_wanted_block_once_and_cuts_apart_distant_ones():
    rng = np.random.default_rng(3)
    plane = (480, 640)
    cost = tx._tile_cost(plane, (1.0, 2.0, 4.0), 1, 16, (0, 30, 0, 40))
    for name, need in _masks(30, 40, rng).items():
        tiles = tx._cover(need, cost)
        cover = np.zeros(need.shape, int)
        for r0, r1, c0, c1 in tiles:
            cover[r0:r1, c0:c1] += 1
        assert cover.max() == 1 and np.all(cover[need] == 1), name
        assert sum(cost(*t) for t in tiles) <= cost(0, 30, 0, 40) + 1e-9
        if name == "clusters":  # two far corners: two rectangles, not the whole grid
            assert len(tiles) == 2 and cover.sum() == 6 + 4
    # scattered blocks on the coarsest plane (filter reach of many blocks): one rectangle
    coarse = tx._tile_cost((120, 160), (1.0, 2.0, 4.0), 4, 16, (0, 30, 0, 40))
    assert len(tx._cover(_masks(30, 40, rng)["scattered"], coarse)) == 1


@pytest.mark.parametrize("f, block", [(1, 16), (2, 16), (4, 16), (1, 8), (2, 24), (1, 10), (4, 10), (1, 160), (4, 24)])
def test_compiled_block_energies_equal_the_numpy_sums(f, block):
    # the compiled kernel adds in reduceat's order (pairwise sums, two runs of one length at a
    # time; runs of 160 px take the halving branch, blocks of 2.5 plane px alternate runs of 2
    # and 3): the same bits on odd shapes, whole grids and sub-grids
    rng = np.random.default_rng(f * 100 + block)
    lum = (rng.random((203, 341), dtype=np.float32) * rng.random((1, 341), dtype=np.float32) * 3.0)
    nby, nbx = 203 * f // block, 341 * f // block
    for grid in ((0, nby, 0, nbx), (1, max(2, nby - 1), 0, max(1, nbx // 2))):
        ref = tx._block_energies(lum, (1.0, 2.0, 4.0), f, block, grid, fast=False)
        got = tx._block_energies(lum, (1.0, 2.0, 4.0), f, block, grid)
        assert ref[0].any() and np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1]), grid


