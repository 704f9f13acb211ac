"""The estimator's compiled fast path (blurlib.estimate._kernels, issue 13).

Its filters against OpenCV's (the filters the estimator used before, same BORDER_REFLECT);
the derivative read at one pixel against the whole plane, bit for bit (the coarse scale is
read only at edge pixels, so this is what makes the fast path equal its reference); planes
filtered on a rectangle against the whole plane; the noise median against numpy.median, bit
for bit; mean_blur of a window against the whole map, exactly; and the compiled code cached
for later processes.
"""

import os
import subprocess
import sys
import warnings

import cv2
import numpy as np
import pytest

from blurlib import blur_map, mean_blur
from blurlib.io.datasets import load_fpd_xp005
from blurlib.estimate import _kernels as kn
from blurlib.estimate.derivatives import ALONG_EDGE, _half_kernels, _kernels, _Plane
from blurlib.estimate.luminance import as_luminance, noise_sigma
from blurlib.simulate.patterns import checkerboard
from blurlib.estimate import GAUSSIAN
from blurlib.estimate.frame import prepare_frame
from blurlib.estimate.pipeline import window_blur_map
from blurlib.estimate.settings import settings_of

RNG = np.random.default_rng(13)


@pytest.mark.parametrize("shape", [(48, 64), (17, 33), (6, 5), (3, 40), (1, 9)])
@pytest.mark.parametrize("t", [0.0, 1.0, 2.0, 4.0, 1.3])
def test_plane_derivatives_match_opencv(shape, t):
    lum = RNG.random(shape, dtype=np.float32)
    pl = _Plane(lum, 0, 0.0, None, 0.01)
    _, dg = _kernels(t)
    ge, _ = _kernels(ALONG_EDGE)
    gx, gy = pl.signed(t)
    ref_x = cv2.sepFilter2D(lum, cv2.CV_32F, dg, ge, borderType=cv2.BORDER_REFLECT)
    ref_y = cv2.sepFilter2D(lum, cv2.CV_32F, ge, dg, borderType=cv2.BORDER_REFLECT)
    # the same separable filter in another order of float32 operations
    np.testing.assert_allclose(gx, ref_x, rtol=0, atol=2e-7)
    np.testing.assert_allclose(gy, ref_y, rtol=0, atol=2e-7)


@pytest.mark.parametrize("t", [1.0, 2.0, 4.0, 0.75])
def test_derivative_at_a_pixel_is_the_planes_value_bit_for_bit(t):
    lum = RNG.random((40, 52), dtype=np.float32)
    pl = _Plane(lum, 0, 0.0, None, 0.01)
    gx, gy = pl.signed(t)
    sx, sy = pl.smoothed(pl.full)
    c = _half_kernels(t)[1]
    for y in range(40):  # every pixel, the borders (reflected) included
        for x in range(52):
            assert kn.deriv_x_at(sy, c, y, x) == gx[y, x]
            assert kn.deriv_y_at(sx, c, y, x) == gy[y, x]


def test_two_scales_in_one_pass_equal_one_at_a_time():
    lum = RNG.random((50, 70), dtype=np.float32)
    one, two = _Plane(lum, 0, 0.0, None, 0.01), _Plane(lum, 0, 0.0, None, 0.01)
    (ax, ay), (bx, by) = two.derivatives(ALONG_EDGE, 2.0, two.full)
    for (gx, gy), t in (((ax, ay), ALONG_EDGE), ((bx, by), 2.0)):
        rx, ry = one.signed(t)
        np.testing.assert_array_equal(gx, rx)
        np.testing.assert_array_equal(gy, ry)


@pytest.mark.parametrize("rect", [(0, 7, 0, 9), (10, 30, 3, 41), (25, 50, 50, 70), (5, 6, 0, 70)])
def test_a_rectangle_filters_as_the_whole_plane_does(rect):
    lum = RNG.random((50, 70), dtype=np.float32)
    part, whole = _Plane(lum, 0, 0.0, None, 0.01), _Plane(lum, 0, 0.0, None, 0.01)
    (ix, iy), (gx, gy) = part.derivatives(ALONG_EDGE, 2.0, rect)
    y0, y1, x0, x1 = rect
    for got, t in (((ix, iy), ALONG_EDGE), ((gx, gy), 2.0)):
        for a, b in zip(got, whole.signed(t)):
            np.testing.assert_array_equal(a[y0:y1, x0:x1], b[y0:y1, x0:x1])


def _median_as_before(resp, near):
    """numpy's median of the noise estimate's samples, as noise_sigma took it before."""
    keep = np.ones(resp.shape, bool)
    keep[[0, -1], :] = False
    keep[:, [0, -1]] = False
    if near.size:
        keep &= near == 0
    return np.median(np.abs(resp)[::2, ::2][keep[::2, ::2]])


@pytest.mark.parametrize("case", range(12))
def test_noise_median_is_numpys_bit_for_bit(case):
    rng = np.random.default_rng(case)
    H, W = (int(v) for v in rng.integers(3, 90, 2))
    resp = (rng.standard_normal((H, W)) * 10.0 ** rng.integers(-4, 3)).astype(np.float32)
    if case % 3 == 0:
        resp = np.round(resp * 4).astype(np.float32) / 4  # many ties
    if case == 4:
        resp[:] = -0.25
    near = kn.NONE_U8 if case % 2 else (rng.random((H, W)) < 0.3).astype(np.uint8)
    want = _median_as_before(resp, near)
    got, n = kn.noise_median(resp, near, 2)
    assert n > 0
    assert np.float32(got).tobytes() == want.tobytes()


@pytest.mark.parametrize("case", range(16))
def test_the_fused_laplacian_median_is_filter2d_then_the_median(case):
    # _kernels.laplace_noise_median filters only where the median reads: bit for bit
    # cv2.filter2D's response there, whatever the values (8-bit levels, ties, any scale)
    rng = np.random.default_rng(100 + case)
    H, W = (int(v) for v in rng.integers(3, 120, 2))
    kind = case % 4
    if kind == 0:
        lum = rng.integers(0, 256, (H, W)).astype(np.float32) * np.float32(1 / 255)
    elif kind == 1:
        lum = rng.random((H, W), dtype=np.float32)
    elif kind == 2:
        lum = (np.round(rng.random((H, W)) * 3) / 3).astype(np.float32)  # many ties
    else:
        lum = (rng.standard_normal((H, W)) * 10.0 ** rng.integers(-4, 4)).astype(np.float32)
    near = kn.NONE_U8 if case % 2 else (rng.random((H, W)) < 0.3).astype(np.uint8)
    k = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    resp = cv2.filter2D(lum, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
    want, n_want = kn.noise_median(resp, near, 2)
    got, n = kn.laplace_noise_median(lum, near, 2)
    assert n == n_want
    if n:
        assert np.float32(got).tobytes() == _median_as_before(resp, near).tobytes()
    assert np.float32(got).tobytes() == np.float32(want).tobytes()


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_grey_integer_luminance_is_the_numpy_expression(dtype):
    rng = np.random.default_rng(7)
    hi = np.iinfo(dtype).max
    img = rng.integers(0, hi, (37, 53), endpoint=True).astype(dtype)
    img[0, :3] = 0
    img[5, 7] = hi
    lum, clipped = as_luminance(img)
    assert lum.tobytes() == (img.astype(np.float32) * np.float32(1.0 / hi)).tobytes()
    np.testing.assert_array_equal(clipped, (img == 0) | (img == hi))


def test_noise_sigma_of_an_image_is_unchanged():
    img = checkerboard(2.0, 24.0, (120, 161), seed=5).astype(np.float32) / 255.0
    k = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    resp = cv2.filter2D(img, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
    assert noise_sigma(img) == float(1.4826 * _median_as_before(resp, kn.NONE_U8) / 6.0)


def _real_frame():
    seq = load_fpd_xp005()
    return np.asarray(seq.frames[len(seq.frames) // 2])


@pytest.mark.parametrize("kwargs", [{}, {"block": 24}, {"block": 8}, {"pyramid": False},
                                    {"sigma_a": 3.0, "sigma_b": 6.0}, {"inversion": "approx"},
                                    {"psf": "disc"}, {"lines": True}], ids=str)
def test_mean_blur_of_any_window_equals_the_whole_map(kwargs):
    # the window's sub-grid, its pooling neighbours and each plane's filter reach: corners,
    # borders, odd image sizes, one-block windows; every setting that changes the reach
    n_valid = 0
    for img in (checkerboard(5.0, 30.0, (333, 517), seed=3), _real_frame()):
        H, W = img.shape[:2]
        whole = blur_map(img, **kwargs)
        for window in (None, 0.2, (0, 0, 160, 160), (W - 100, H - 90, W, H), (5, 7, W // 3, H - 3),
                       (W // 2, 0, W // 2 + 40, 30), (W - 17, 3, W, 20)):
            st = whole.stats(window)
            n_valid += st.n_valid
            with warnings.catch_warnings():  # a window without a valid block warns; checked below
                warnings.simplefilter("ignore", RuntimeWarning)
                got = mean_blur(img, window, **kwargs)
            assert got == st.mean or (np.isnan(got) and np.isnan(st.mean)), (window, got, st.mean)
    assert n_valid > 0  # the check compared numbers, not only NaNs


_CHILD = """
import numpy as np
import blurlib
from blurlib.estimate import _kernels as kn
from blurlib.simulate.patterns import step_edge
img = step_edge(2.0, (96, 96), theta=0.3, low=100, amplitude=200, seed=1)
blurlib.blur_map(img)
blurlib.mean_blur(img, 0.5, psf="disc")
misses = sum(sum(f.stats.cache_misses.values()) for f in vars(kn).values() if hasattr(f, "stats"))
hits = sum(sum(f.stats.cache_hits.values()) for f in vars(kn).values() if hasattr(f, "stats"))
print(misses, hits)
"""


def test_compiled_kernels_are_cached_for_later_processes():
    # make env compiles them (blurlib dev warm); whatever ran before, the
    # second process must load every kernel it runs from the cache, compiling none
    env = dict(os.environ, NUMBA_DISABLE_JIT="0")
    runs = [subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, check=True, env=env)
            for _ in range(2)]
    misses, hits = (int(v) for v in runs[1].stdout.split())
    assert misses == 0, runs[1].stdout
    assert hits >= 4


@pytest.mark.parametrize("kwargs", [{}, {"block": 24}, {"snr": 5.0, "min_edge_pixels": 3, "precision": 0.1},
                                    {"psf": "gaussian", "pyramid": True}], ids=str)
def test_a_planned_window_is_the_normal_window_bit_for_bit(kwargs, monkeypatch):
    # a plan learnt on one frame (estimate._window) measures the next frames of that shape: the
    # same map as the normal path, field for field; grey, RGB, 16-bit, clipped and float frames
    from blurlib.estimate import _window

    shape = (333, 517)
    a = checkerboard(3.0, 30.0, shape, seed=3)
    b = checkerboard(1.5, 36.0, shape, seed=4)
    variants = {
        "grey": lambda c: c,
        "rgb": lambda c: np.dstack([c, np.roll(c, 5, axis=1), c[::-1]]).astype(np.uint8),
        "uint16": lambda c: c.astype(np.uint16) * 257,
        "clipped": lambda c: np.clip(c.astype(np.int32) * 2 - 60, 0, 255).astype(np.uint8),
        "float": lambda c: c.astype(np.float64) / 255.0,
    }
    W, H = shape[1], shape[0]
    planned_calls = n_valid = 0
    for name, make in variants.items():
        fa, fb = make(a), make(b)
        for window in (None, 0.3, (0, 0, 160, 160), (W - 100, H - 90, W, H), (5, 7, W // 3, H - 3)):
            monkeypatch.setattr(_window, "_PLANS", {})
            settings = settings_of(dict(kwargs), "test")
            window_blur_map(prepare_frame(fa), window, settings)  # learns the plan
            planned = _window.window_map(prepare_frame(fb), window, settings)
            assert planned is not None, (name, window)
            planned_calls += 1
            monkeypatch.setattr(_window, "_PLANS", {})
            normal = window_blur_map(prepare_frame(fb), window, settings)
            assert planned[1] == normal[1]
            p, q = planned[0], normal[0]
            for field in ("sigma", "status", "level", "n_edge", "misfit", "model"):
                assert np.array_equal(getattr(p, field), getattr(q, field), equal_nan=field in ("sigma", "misfit")), \
                    (name, window, field)
            assert (p.block, p.image_shape, p.levels, p.inversion, p.noise_sigma, p.psf) == \
                (q.block, q.image_shape, q.levels, q.inversion, q.noise_sigma, q.psf)
            n_valid += int(np.isfinite(q.sigma).sum())
    assert planned_calls == 25 and n_valid > 100  # numbers compared, not only NaNs


def test_settings_a_plan_does_not_cover_go_the_normal_way(monkeypatch):
    from blurlib.estimate import _window

    monkeypatch.setattr(_window, "_PLANS", {})
    img = prepare_frame(checkerboard(3.0, 30.0, (200, 240), seed=5))
    for kwargs in ({"psf": "disc"}, {"lines": True}, {"sigma_a": 2.0, "sigma_b": 4.0}, {"inversion": "approx"},
                   {"pyramid": False}, {"presmooth": 0.5}, {"texture": True}, {"texture": np.True_},
                   {"psf": GAUSSIAN}):
        settings = settings_of(dict(kwargs), "test")
        for _ in range(2):
            window_blur_map(img, None, settings)
            assert _window.window_map(img, None, settings) is None, kwargs
    window_blur_map(img, None, settings_of({"block": 16}, "test"))  # learnt for 16 ...
    with pytest.raises(TypeError, match="block"):
        settings_of({"block": 16.0}, "test")  # ... a float block is refused at the door, every time


def _table_invert_numpy(t, r, cos2=None):
    """The NumPy reading of a tabulated level that ``LevelTable.invert`` compiled (issue 29):
    the reference its compiled pass must equal bit for bit."""
    x_all = -np.asarray(r, dtype=float).ravel()
    nb_all = x_all.size
    c2 = np.ones(nb_all) if cos2 is None else np.clip(np.broadcast_to(np.asarray(cos2, float).ravel(), (nb_all,)),
                                                      0.5, 1.0)
    rows_in = np.nonzero(np.isfinite(x_all))[0]
    out_all, lo_all, hi_all = np.full(nb_all, np.nan), np.zeros(nb_all, bool), np.zeros(nb_all, bool)
    if rows_in.size == 0:
        return out_all, lo_all, hi_all
    x, c2 = x_all[rows_in], c2[rows_in]
    m = t.thetas.size
    pos = np.interp(np.arccos(np.sqrt(c2)), t.thetas, np.arange(m, dtype=float))
    i0 = np.minimum(np.floor(pos).astype(int), max(m - 2, 0))
    w = (pos - i0)[:, None]
    Q = -t.ratio
    curve = (1.0 - w) * Q[i0] + w * Q[np.minimum(i0 + 1, m - 1)]
    S = np.log(t.sigma)
    valid = np.isfinite(curve)
    fin = np.isfinite(x) & valid.any(axis=1)
    first = np.argmax(valid, axis=1)
    last = valid.shape[1] - 1 - np.argmax(valid[:, ::-1], axis=1)
    with np.errstate(invalid="ignore"):
        below_n = np.sum(valid & (curve < x[:, None]), axis=1)
    k = first + below_n
    lo, hi = fin & (below_n == 0), fin & (k > last)
    good = fin & ~lo & ~hi
    out = np.full(x.size, np.nan)
    rows = np.nonzero(good)[0]
    kk = k[rows]
    c0, c1 = curve[rows, kk - 1], curve[rows, kk]
    out[rows] = np.exp(S[kk - 1] + (x[rows] - c0) / (c1 - c0) * (S[kk] - S[kk - 1]))
    out_all[rows_in], lo_all[rows_in], hi_all[rows_in] = out, lo, hi
    return out_all, lo_all, hi_all


def _same_bits(a, b):
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a.view(np.uint8), b.view(np.uint8))


def _table_inputs(t, n=4000):
    """Ratios over and beyond the table (the nodes themselves, NaN, inf) and cos^2 over and
    beyond 0.5-1 (the orientations' nodes and their ends too)."""
    fin = t.ratio[np.isfinite(t.ratio)]
    r = np.concatenate([RNG.uniform(fin.min() - 0.2, fin.max() + 0.2, n), fin, [np.nan, np.inf, -np.inf]])
    c2 = np.concatenate([RNG.uniform(0.4, 1.1, n), np.cos(np.resize(t.thetas, fin.size)) ** 2, [0.5, 1.0, 0.7]])
    return r, c2


def test_a_tabulated_levels_compiled_inversion_is_the_numpy_one_bit_for_bit():
    from blurlib.estimate.models import DISC
    from blurlib.estimate.psf_tables import level_table
    from blurlib.estimate.scales import TABULATED_LEVELS

    for pair in TABULATED_LEVELS:
        t = level_table(DISC, pair)
        r, c2 = _table_inputs(t)
        for cos2 in (c2, None, 0.8):
            got, want = t.invert(r, cos2), _table_invert_numpy(t, r, cos2)
            assert all(_same_bits(a, b) for a, b in zip(got, want)), (pair, cos2 is None)
        assert 0 < np.isfinite(got[0]).sum() < r.size and got[1].any() and got[2].any()  # all three cases met


def test_a_tabulated_levels_blocks_are_read_as_before():
    """``LevelTable.invert_level`` (one compiled pass) against the NumPy steps of
    ``scales._invert_level`` it replaced: the table at r, r - dr and r + dr, eps and the flags."""
    from blurlib.estimate.models import DISC
    from blurlib.estimate.psf_tables import level_table
    from blurlib.estimate.scales import TABULATED_LEVELS, ratio_limit

    pair = TABULATED_LEVELS[1]
    t = level_table(DISC, pair)
    r, c2 = _table_inputs(t)
    nb = r.size
    dr = np.abs(RNG.normal(0.0, 0.05, nb))
    dr[::97] = np.nan
    ok = np.isfinite(r) & (RNG.uniform(size=nb) < 0.9)
    r = np.where(ok, r, np.nan)
    strong = RNG.uniform(size=nb) < 0.7
    limit = ratio_limit((pair[0] / 2.0, pair[0], pair[1]))
    s3, lo3, hi3 = _table_invert_numpy(t, np.concatenate([r, r - dr, r + dr]), np.concatenate([c2, c2, c2]))
    est, lo, hi = s3[:nb], lo3[:nb], hi3[:nb]
    with np.errstate(invalid="ignore", divide="ignore"):
        eps = 0.5 * (s3[nb:2 * nb] - s3[2 * nb:]) / est
    eps[~np.isfinite(eps)] = np.inf
    with np.errstate(invalid="ignore"):
        want = (est, eps, ok & lo & strong, ok & hi, ok & (r - dr <= limit))
    got = t.invert_level(r, dr, c2, ok, strong, limit)
    assert all(_same_bits(a, b) for a, b in zip(got, want))
    assert np.isfinite(got[1]).sum() > nb // 2 and got[2].any() and got[3].any() and got[4].any()
