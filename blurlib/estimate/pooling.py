"""Block pooling, once: per-block sums added over each block's (2k+1)^2 neighbours.

Part of :mod:`blurlib.estimate`. A coarse level's kernels see past its own block, so its
sums are pooled over the neighbouring blocks (``scales._pool_blocks``, the step model); the
line model's sums (:func:`blurlib.estimate.lines.model.pool_sums`) and the texture model's
energies (:mod:`blurlib.estimate.texture.model`) are pooled the same way, by the one
function here. The sums are direct, in a fixed order (along a row of blocks, then down the
columns), never prefix sums: a block's pooled value depends on its neighbours' values only,
so the blocks of a window pool exactly as in the whole map, bit for bit.
"""

from __future__ import annotations

import numpy as np

from .derivatives import _kn

__all__ = ["pool_sums"]


def pool_sums(a, k: int, nby: int, nbx: int) -> np.ndarray:
    """Sums of ``a`` over the ``(2k + 1)^2`` neighbouring blocks of each block.

    Parameters
    ----------
    a : numpy.ndarray
        Per-block values, last axis the blocks of a ``nby x nbx`` grid in row-major order
        (any leading axes: several quantities pooled at once).
    k : int
        Neighbours on each side (blocks); 0 returns ``a`` itself.
    nby, nbx : int
        The block grid's rows and columns.

    Returns
    -------
    numpy.ndarray
        float64, ``a``'s shape: each block's sum over its neighbourhood; neighbours beyond
        the grid count as zero.
    """
    if k == 0:
        return a
    lead = np.shape(a)[:-1]
    flat = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, int(nby) * int(nbx))
    out = np.empty_like(flat)
    _kn().box_sums(flat, int(k), int(nby), int(nbx), out)
    return out.reshape(lead + (int(nby) * int(nbx),))
