"""More than one core for one frame (issue 29): ``blur_map(..., workers=N)``.

Each pyramid plane's candidate rows are measured in bands on threads, cut where a row of
blocks begins (``_kernels.row_bands``), so every block's sums are added as in one piece: the
maps must be the same bit for bit whatever the number of workers, on the Gaussian one-call
path, the disc's per-plane path, the line model's ambiguous pixels, the texture model and
windows. Speed is the benchmark's (benchmarks/bench_blur.py), not asserted here.
"""

import dataclasses
import warnings

import numpy as np
import pytest

from blurlib import blur_map, mean_blur
from blurlib.estimate import _kernels as kn
from blurlib.simulate.patterns import checkerboard, disc_checkerboard, step_edge

FIELDS = ("sigma", "status", "level", "model", "n_edge", "misfit")


def _same(a, b):
    for k in FIELDS:
        x, y = np.asarray(getattr(a, k)), np.asarray(getattr(b, k))
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


def _frames():
    dense = checkerboard(2.0, 24.0, (480, 640), noise=1.0, seed=0)
    clipped = np.clip(dense.astype(np.int32) * 3 // 2 - 50, 0, 255).astype(np.uint8)
    rgb = np.dstack([dense, np.roll(dense, 5, axis=1), dense[:, ::-1]])
    return {
        "dense": dense,
        "clipped": clipped,
        "rgb": rgb,
        "sparse_step": step_edge(3.0, (300, 260), theta=0.4, seed=1),
        "disc": disc_checkerboard(3.0, 30.0, (400, 520), seed=2),
        "odd": checkerboard(1.5, 17.0, (203, 317), seed=3),
    }


FRAMES = _frames()


@pytest.mark.parametrize("name", sorted(FRAMES))
@pytest.mark.parametrize("workers", [2, 3])
def test_two_or_three_workers_give_the_single_thread_map_bit_for_bit(name, workers):
    img = FRAMES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _same(blur_map(img, workers=workers), blur_map(img))
        a, b = mean_blur(img, 0.5, workers=workers), mean_blur(img, 0.5)
        assert a == b and np.isfinite(a)


@pytest.mark.parametrize("kwargs", [{"psf": "disc"}, {"block": 8}, {"block": 24}, {"lines": True},
                                    {"texture": True}, {"psf": "disc", "texture": True}])
def test_settings_on_other_paths_are_unchanged_by_workers(kwargs):
    img = FRAMES["dense"][:320, :400]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _same(blur_map(img, workers=2, **kwargs), blur_map(img, **kwargs))
        win = (37, 51, 300, 260)
        a, b = mean_blur(img, win, workers=2, **kwargs), mean_blur(img, win, **kwargs)
        assert a == b or (np.isnan(a) and np.isnan(b))


def test_a_monitor_passes_workers_on():
    import pandas as pd

    from blurlib import LoomingMonitor

    frames = [checkerboard(1.0 + 0.3 * k, 24.0, (240, 320), seed=k) for k in range(4)]
    one, two = LoomingMonitor(speed=20.0, r_min=300.0), LoomingMonitor(speed=20.0, r_min=300.0, workers=2)
    for fr in frames:
        one.update(fr)
        two.update(fr)
    pd.testing.assert_frame_equal(one.history(), two.history(), check_exact=True)


@pytest.mark.parametrize("f, block", [(1, 16), (2, 16), (4, 16), (16, 8), (1, 24), (8, 24)])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_bands_cut_only_where_a_row_of_blocks_begins(f, block, n):
    ey0, ey1 = 9, 471
    bands = kn.row_bands(ey0, ey1, f, block, n)
    assert bands[0][0] == ey0 and bands[-1][1] == ey1 and 1 <= len(bands) <= n
    for (a0, a1), (b0, b1) in zip(bands, bands[1:]):
        assert a1 == b0 and a0 < a1
        # the rows either side of a cut lie in different rows of blocks
        assert (b0 - 1) * f // block < b0 * f // block


@pytest.mark.parametrize("bad, err", [("2", TypeError), (1.5, TypeError), (True, TypeError), (0, ValueError),
                                      (-1, ValueError)])
def test_a_bad_workers_names_itself(bad, err):
    img = FRAMES["odd"]
    with pytest.raises(err, match="workers"):
        blur_map(img, workers=bad)
    with pytest.raises(err, match="workers"):
        mean_blur(img, 0.5, workers=bad)
