"""Tests for blurlib.estimate: the re-blur blur estimator of Hu & de Haan (docs/theory.md, "The re-blur estimator").

Accuracy on analytic inputs (blurlib.simulate.patterns: the erf image of a Gaussian-blurred step or
checkerboard sampled at pixel centres, 130 grey levels on 60, noise std 1, rounded to uint8),
the edge model r_0 and its inversions against hand-worked numbers, invariances as hypothesis
properties, edge cases that must give NaN and a reason, and bad input that must raise an
error naming the argument. Every random draw is seeded.
"""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blurlib.estimate import (
    DEFAULT_LEVELS,
    BlockStatus,
    BlurMap,
    WindowStats,
    as_luminance,
    blur_map,
    central_window,
    invert_ratio,
    mean_blur,
    reblur_ratio,
)
from blurlib.simulate.patterns import checkerboard, step_edge

#: hypothesis: few examples (each runs the estimator on a few small images), reproducible.
PROPS = settings(max_examples=12, deadline=None, derandomize=True)


def _median_valid(bm: BlurMap) -> float:
    """Median of the valid block sigmas (px), NaN when there is none."""
    v = bm.sigma[bm.valid]
    return float(np.median(v)) if v.size else math.nan


def _edge_side(sigma: float) -> int:
    """Edge image side (px): the estimator drops a ~33 px margin and needs the edge's tails."""
    return 160 if sigma <= 2 else (224 if sigma <= 4 else 320)


def _square_px(sigma: float) -> float:
    """Checkerboard square (px), wider than 8 sigma so neighbouring edges stay apart."""
    return max(16.0, 8.0 * sigma + 4.0)


# --- 1. accuracy on the inputs ----------------------------------------------------------
SIGMAS = [0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
N_EDGES = 9
N_BOARDS = 5


def _tolerance(sigma):
    return 0.10 if sigma < 0.7 else 0.05


def _median_rel_error(est, sigma):
    """Median |est/sigma - 1|, an image without an estimate counting as an infinite error."""
    err = np.abs(np.asarray(est) / sigma - 1.0)
    return float(np.median(np.where(np.isfinite(err), err, np.inf)))


@pytest.mark.parametrize("sigma", SIGMAS)
def test_accuracy_step_edges(sigma):
    rng = np.random.default_rng(1000 + int(sigma * 10))
    n = _edge_side(sigma)
    est = []
    for _ in range(N_EDGES):
        img = step_edge(
            sigma, (n, n), theta=rng.uniform(0, 2 * np.pi), offset=rng.uniform(-0.5, 0.5), seed=rng
        )
        est.append(_median_valid(blur_map(img)))
    err = _median_rel_error(est, sigma)
    assert err <= _tolerance(sigma), (
        f"edges, sigma={sigma} px: median relative error {err:.3f} > {_tolerance(sigma)}; "
        f"estimates {np.round(est, 3).tolist()}"
    )


@pytest.mark.parametrize("sigma", SIGMAS)
def test_accuracy_checkerboards(sigma):
    rng = np.random.default_rng(2000 + int(sigma * 10))
    sq = _square_px(sigma)
    shape = (240, 320) if 4 * sq <= 240 else (480, 640)
    est = []
    for _ in range(N_BOARDS):
        phase = tuple(rng.uniform(0, 2 * sq, 2))
        img = checkerboard(sigma, sq, shape, phase=phase, seed=rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a NaN counts as an error below
            est.append(mean_blur(img, window=1.0))
    err = _median_rel_error(est, sigma)
    assert err <= _tolerance(sigma), (
        f"checkerboards ({sq:.0f} px squares, {shape}), sigma={sigma} px: median relative "
        f"error {err:.3f} > {_tolerance(sigma)}; estimates {np.round(est, 3).tolist()}"
    )


# --- 2. the edge model and its inversions ------------------------------------------------------
def test_reblur_ratio_hand_worked():
    # sigma = 1, scales (0, 1, 2): (1 - 1/sqrt2) / (1/sqrt2 - 1/sqrt5) = 0.292893 / 0.259893
    assert reblur_ratio(1.0, (0.0, 1.0, 2.0)) == pytest.approx(1.126975, rel=1e-5)


def test_exact_inversion_round_trip():
    scales = (0.0, 1.0, 2.0)
    s = np.geomspace(0.1, 50.0, 200)
    back = invert_ratio(reblur_ratio(s, scales), scales, "exact")
    np.testing.assert_allclose(back, s, rtol=1e-4)


def test_exact_inversion_round_trip_with_presmoothing():
    scales = (1.0, 2.0, 4.0)  # a default level: t0 = sigma_a / 2
    s = np.geomspace(0.1, 50.0, 200)
    np.testing.assert_allclose(invert_ratio(reblur_ratio(s, scales), scales, "exact"), s, rtol=1e-4)


def test_approx_inversion_saturates_as_published():
    # docs/theory.md: "with sigma_a=1, sigma_b=2 a true sigma of 2 reads 0.78";
    # by hand r_0(2) = 0.05279 / 0.09366 = 0.5636, 1*2 / (1*0.5636 + 2) = 0.780
    got = float(invert_ratio(reblur_ratio(2.0, (0, 1, 2)), (0, 1, 2), "approx"))
    assert got == pytest.approx(0.78, abs=0.01)


def test_approx_inversion_is_right_for_small_blur():
    # the closed form assumes sigma << sigma_a: at sigma = 0.05 it is within a few per cent
    got = float(invert_ratio(reblur_ratio(0.05, (0, 1, 2)), (0, 1, 2), "approx"))
    assert got == pytest.approx(0.05, rel=0.05)


@pytest.mark.parametrize("scales", [(0.0, 1.0, 2.0), (0.0, 2.0, 3.0), (1.0, 2.0, 4.0)])
def test_reblur_ratio_decreases_in_sigma(scales):
    r = reblur_ratio(np.geomspace(0.05, 200.0, 500), scales)
    assert np.all(np.diff(r) < 0)


@pytest.mark.parametrize("t1, t2", [(1.0, 2.0), (2.0, 4.0), (1.5, 2.5)])
def test_reblur_ratio_limit_for_large_blur(t1, t2):
    limit = t1 * t1 / (t2 * t2 - t1 * t1)
    assert float(reblur_ratio(1e4, (0.0, t1, t2))) == pytest.approx(limit, rel=1e-3)
    assert np.all(reblur_ratio(np.geomspace(0.1, 1e3, 50), (0.0, t1, t2)) > limit)


@pytest.mark.parametrize("k", [0.5, 2.0, 7.3])
def test_reblur_ratio_scale_invariance(k):
    s = np.geomspace(0.1, 30.0, 40)
    for scales in [(0.0, 1.0, 2.0), (1.0, 2.0, 4.0)]:
        np.testing.assert_allclose(
            reblur_ratio(k * s, tuple(k * t for t in scales)), reblur_ratio(s, scales), rtol=1e-12
        )


def test_invert_ratio_out_of_range_is_nan():
    scales = (0.0, 1.0, 2.0)
    # below the large-blur limit 1/3 and above the ratio of the smallest tabulated blur
    assert np.isnan(invert_ratio(0.2, scales, "exact"))
    assert np.isnan(invert_ratio(1e6, scales, "exact"))
    assert np.isnan(invert_ratio(-1.0, scales, "approx"))


# --- 3. properties -----------------------------------------------------------------------------
@PROPS
@given(
    a=st.floats(0.3, 3.0),
    b=st.floats(-50.0, 50.0),
    theta=st.floats(0.0, 2 * np.pi),
    sigma=st.sampled_from([1.0, 2.0, 3.0]),
)
def test_contrast_and_offset_invariance_edge(a, b, theta, sigma):
    img = step_edge(sigma, (128, 128), theta=theta, offset=0.3, quantise=False, seed=7)
    m0 = _median_valid(blur_map(img))
    m1 = _median_valid(blur_map(a * img + b))
    assert np.isfinite(m0)
    assert m1 == pytest.approx(m0, rel=0.02)


@PROPS
@given(a=st.floats(0.3, 3.0), b=st.floats(-50.0, 50.0), sigma=st.sampled_from([1.0, 2.5]))
def test_contrast_and_offset_invariance_checkerboard(a, b, sigma):
    img = checkerboard(sigma, 32.0, (160, 160), quantise=False, seed=8)
    m0 = mean_blur(img, window=1.0)
    m1 = mean_blur(a * img + b, window=1.0)
    assert np.isfinite(m0)
    assert m1 == pytest.approx(m0, rel=0.02)


_TRANSFORMS = {
    "rot90": lambda x: np.rot90(x, 1),
    "rot180": lambda x: np.rot90(x, 2),
    "rot270": lambda x: np.rot90(x, 3),
    "fliplr": np.fliplr,
    "flipud": np.flipud,
    "transpose": lambda x: x.T,
}


@PROPS
@given(
    name=st.sampled_from(sorted(_TRANSFORMS)),
    theta=st.floats(0.0, 2 * np.pi),
    offset=st.floats(-3.0, 3.0),
    sigma=st.sampled_from([0.8, 2.0, 3.5]),
)
def test_rotations_and_flips(name, theta, offset, sigma):
    f = _TRANSFORMS[name]
    img = step_edge(sigma, (128, 128), theta=theta, offset=offset, seed=11)  # 128 = 8 blocks
    bm = blur_map(img)
    bt = blur_map(np.ascontiguousarray(f(img)))
    m0, m1 = _median_valid(bm), _median_valid(bt)
    assert np.isfinite(m0)
    assert m1 == pytest.approx(m0, rel=0.02)
    # the map itself moves with the image: exactly at full resolution. With the pyramid the
    # coarse planes sample even pixels, which a flip maps to odd ones, and a 16 px block holds
    # only ~4 plane-2 pixels along an edge: block values then differ by noise of up to ~3 %
    # (measured) and a few blocks change between valid and NaN; the image's median (above)
    # stays within 2 %.
    for kwargs, rtol, flips in (({"pyramid": False}, 1e-3, 1), ({}, 5e-2, 4)):
        bm = blur_map(img, **kwargs)
        bt = blur_map(np.ascontiguousarray(f(img)), **kwargs)
        expect = f(bm.sigma)
        both = np.isfinite(expect) & np.isfinite(bt.sigma)
        assert both.sum() >= 1
        np.testing.assert_allclose(bt.sigma[both], expect[both], rtol=rtol)
        assert np.sum(np.isfinite(expect) != np.isfinite(bt.sigma)) <= flips


@PROPS
@given(
    theta=st.floats(0.0, 2 * np.pi),
    offset=st.floats(-1.0, 1.0),
    seed=st.integers(0, 2**16),
)
def test_monotone_in_true_sigma(theta, offset, seed):
    sigmas = [0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
    est = [
        _median_valid(blur_map(step_edge(s, (192, 192), theta=theta, offset=offset, seed=seed)))
        for s in sigmas
    ]
    assert np.all(np.isfinite(est)), est
    assert np.all(np.diff(est) > 0), est


@PROPS
@given(
    theta=st.floats(0.0, 2 * np.pi),
    sigma=st.floats(0.6, 5.0),
    board=st.booleans(),
)
def test_rgb_path_equals_grey_path(theta, sigma, board):
    if board:
        img = checkerboard(sigma, 40.0, (128, 128), seed=3)
    else:
        img = step_edge(sigma, (128, 128), theta=theta, offset=0.2, seed=3)
    rgb = np.repeat(img[..., None], 3, axis=2)
    lum_g, _ = as_luminance(img)
    lum_c, _ = as_luminance(rgb)
    np.testing.assert_allclose(lum_c, lum_g, rtol=1e-6)
    a, b = blur_map(img), blur_map(rgb)
    np.testing.assert_array_equal(b.status, a.status)
    # the luminance is float32: one-ulp differences in it (6e-8) come out of the ratio of
    # gradient differences amplified to a few 1e-6, so the map is compared to 1e-5
    np.testing.assert_allclose(b.sigma, a.sigma, rtol=1e-5, equal_nan=True)


@PROPS
@given(theta=st.floats(0.0, 2 * np.pi), sigma=st.floats(0.6, 5.0))
def test_bit_depth_independence(theta, sigma):
    img8 = step_edge(sigma, (128, 128), theta=theta, offset=-0.4, seed=5)
    m8 = _median_valid(blur_map(img8))
    m16 = _median_valid(blur_map(img8.astype(np.uint16) * np.uint16(257)))
    mf = _median_valid(blur_map(img8 / 255.0))
    assert np.isfinite(m8)
    assert m16 == pytest.approx(m8, rel=0.01)
    assert mf == pytest.approx(m8, rel=0.01)


# --- 4. edge cases: NaN and a reason, not a crash, never a made-up number -----------------------
def test_constant_frame():
    img = np.full((96, 128), 128, np.uint8)
    bm = blur_map(img)
    assert np.all(np.isnan(bm.sigma))
    assert np.all(bm.status == BlockStatus.NO_EDGE)
    assert bm.reasons() == {"NO_EDGE": bm.sigma.size}
    with pytest.warns(RuntimeWarning, match=r"no valid block.*NO_EDGE"):
        m = mean_blur(img)
    assert math.isnan(m)


def test_pure_noise_frame():
    rng = np.random.default_rng(42)
    img = np.clip(np.round(rng.normal(128.0, 10.0, (160, 160))), 0, 255).astype(np.uint8)
    bm = blur_map(img)
    assert bm.sigma.shape == (10, 10)
    assert np.mean(bm.valid) <= 0.02, bm.reasons()
    assert np.all(np.isnan(bm.sigma[~bm.valid]))


def test_one_edge_gives_values_only_along_it():
    n, sigma, theta, offset = 192, 2.0, 0.5, 6.0
    img = step_edge(sigma, (n, n), theta=theta, offset=offset, seed=9)
    bm = blur_map(img)
    assert bm.valid.sum() >= 4, bm.reasons()
    # distance of each valid block's centre to the edge line (px)
    iy, ix = np.nonzero(bm.valid)
    cy, cx = (iy + 0.5) * bm.block, (ix + 0.5) * bm.block
    d = (cx - (n - 1) / 2) * math.cos(theta) + (cy - (n - 1) / 2) * math.sin(theta) - offset
    assert np.all(np.abs(d) <= bm.block / math.sqrt(2) + 1.0), d
    assert np.all(np.abs(bm.sigma[bm.valid] / sigma - 1) < 0.1)
    # reasons() counts every block once, by name
    r = bm.reasons()
    assert sum(r.values()) == bm.sigma.size
    assert r["VALID"] == int(bm.valid.sum())
    assert r["NO_EDGE"] == int(np.sum(bm.status == BlockStatus.NO_EDGE))
    assert set(r) <= {s.name for s in BlockStatus}


@pytest.mark.parametrize("low, amplitude", [(100.0, 200.0), (-60.0, 200.0)])
def test_saturated_edge_is_flagged_not_measured(low, amplitude):
    # a step clipped at 255 (or at 0) on one side: its profile is no longer an erf
    sigma = 2.0
    img = step_edge(sigma, (160, 160), theta=0.3, low=low, amplitude=amplitude, seed=1)
    assert np.mean((img == 255) | (img == 0)) > 0.3
    bm = blur_map(img)
    assert bm.reasons().get("SATURATED", 0) > 0, bm.reasons()
    vals = bm.sigma[bm.valid]
    assert np.all(np.abs(vals / sigma - 1) < 0.1), (
        f"valid blocks with wrong values on a clipped edge: {vals.tolist()} "
        f"at {np.argwhere(bm.valid).tolist()}; reasons {bm.reasons()}"
    )
    assert np.all(np.isnan(bm.sigma[~bm.valid]))


def test_very_blurred_edge_is_beyond_range():
    # past the coarsest default level (32, 64), which measures a Gaussian to about 3 x 32 px
    img = step_edge(150.0, (400, 400), theta=0.2, seed=1)
    bm = blur_map(img)
    r = bm.reasons()
    assert np.all(np.isnan(bm.sigma)), f"values {bm.sigma[bm.valid].tolist()} for a 150 px blur"
    assert r.get("BEYOND_RANGE", 0) > 0, r
    # BELOW_RANGE says "blur below 0.05 px": the wrong reason for a 150 px blur
    assert r.get("BELOW_RANGE", 0) == 0, r


def _hand_map():
    """A 3 x 4 block map of a 50 x 70 px image (block 16) with known values."""
    sigma = np.array(
        [[1.0, 2.0, np.nan, 4.0], [np.nan, 3.0, 5.0, np.nan], [6.0, np.nan, np.nan, 7.0]]
    )
    status = np.where(np.isfinite(sigma), BlockStatus.VALID, BlockStatus.NO_EDGE).astype(np.int8)
    status[2, 1] = BlockStatus.BEYOND_RANGE
    return BlurMap(
        sigma=sigma,
        status=status,
        level=np.where(np.isfinite(sigma), 0, -1).astype(np.int8),
        n_edge=np.where(np.isfinite(sigma), 10, 0),
        block=16,
        image_shape=(50, 70),
        levels=DEFAULT_LEVELS,
        inversion="exact",
        noise_sigma=0.004,
    )


def test_stats_by_hand():
    bm = _hand_map()
    assert bm.reasons() == {"VALID": 7, "NO_EDGE": 4, "BEYOND_RANGE": 1}
    s = bm.stats(1.0)  # the whole image: block centres 8, 24, 40 (rows) and 8..56 (cols)
    assert (s.n_valid, s.n_blocks) == (7, 12)
    assert s.mean == pytest.approx(4.0)
    assert s.median == pytest.approx(4.0)
    assert s.std == pytest.approx(np.std([1, 2, 4, 3, 5, 6, 7], ddof=1))
    s = bm.stats((16, 16, 48, 32))  # centres x = 24, 40 and y = 24: blocks (1, 1), (1, 2)
    assert (s.n_valid, s.n_blocks, s.mean) == (2, 2, 4.0)


def test_stats_on_an_empty_window_mask():
    bm = _hand_map()
    s = bm.stats((0, 0, 4, 4))  # no block centre inside
    assert isinstance(s, WindowStats)
    assert (s.n_valid, s.n_blocks) == (0, 0)
    assert all(math.isnan(v) for v in (s.mean, s.std, s.median))
    with pytest.warns(RuntimeWarning, match="no valid block"):
        assert math.isnan(mean_blur(bm, window=(0, 0, 4, 4)))


def test_stats_on_a_window_without_valid_blocks():
    bm = _hand_map()
    s = bm.stats((0, 16, 16, 32))  # block (1, 0): NO_EDGE
    assert (s.n_valid, s.n_blocks) == (0, 1)
    assert math.isnan(s.mean)
    with pytest.warns(RuntimeWarning, match="NO_EDGE: 1"):
        assert math.isnan(mean_blur(bm, window=(0, 16, 16, 32)))


def test_single_valid_block_has_nan_std():
    s = _hand_map().stats((0, 0, 16, 16))
    assert (s.n_valid, s.mean, s.median) == (1, 1.0, 1.0)
    assert math.isnan(s.std)


# --- 5. bad input: errors name the argument --------------------------------------------------
def _img(shape=(64, 64)):
    return step_edge(2.0, shape, theta=0.3, seed=0)


@pytest.mark.parametrize(
    "bad, exc",
    [
        (None, TypeError),
        ([[1, 2], [3, 4]], TypeError),
        ("frame.png", TypeError),
        (np.array(3.0), ValueError),
        (np.zeros(64), ValueError),
        (np.zeros((8, 8, 3, 2)), ValueError),
        (np.zeros((16, 16, 2)), ValueError),
        (np.zeros((0, 0)), ValueError),
        (np.zeros((0, 32)), ValueError),
        (np.zeros((2, 2)), ValueError),
        (np.zeros((32, 32), complex), TypeError),
        (np.zeros((32, 32), bool), TypeError),
        (np.zeros((32, 32), object), TypeError),
    ],
    ids=["None", "list", "str", "0-d", "1-d", "4-d", "2-channel", "empty", "empty-rows", "2x2",
         "complex", "bool", "object"],
)
def test_bad_image(bad, exc):
    with pytest.raises(exc, match="image"):
        blur_map(bad)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_pixels(value):
    img = np.full((32, 32), 0.5)
    img[5, 7] = value
    with pytest.raises(ValueError, match="image.*finite"):
        blur_map(img)


def test_rgba_is_rgb_with_alpha_dropped():
    rng = np.random.default_rng(4)
    g = step_edge(2.0, (96, 96), theta=0.7, seed=4)
    rgb = np.dstack([g, np.clip(g.astype(int) + 10, 0, 255).astype(np.uint8), g])
    rgba = np.dstack([rgb, rng.integers(0, 256, g.shape, dtype=np.uint8)])
    a, b = blur_map(rgb), blur_map(rgba)
    np.testing.assert_array_equal(b.sigma, a.sigma)
    np.testing.assert_array_equal(b.status, a.status)
    assert a.valid.any()


def test_sixteen_bit_accepted():
    img = (step_edge(2.0, (96, 96), theta=0.7, quantise=False, seed=4) * 257).round()
    bm = blur_map(img.astype(np.uint16))
    assert _median_valid(bm) == pytest.approx(2.0, rel=0.05)


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        ({"sigma_a": 0.0, "sigma_b": 2.0}, ValueError, r"sigma_a.*0\.0"),
        ({"sigma_a": -1.0, "sigma_b": 2.0}, ValueError, r"sigma_a.*-1\.0"),
        ({"sigma_a": np.nan, "sigma_b": 2.0}, ValueError, "sigma_a"),
        ({"sigma_a": 2.0, "sigma_b": 2.0}, ValueError, r"sigma_b.*larger than sigma_a"),
        ({"sigma_a": 3.0, "sigma_b": 2.0}, ValueError, r"sigma_b.*larger than sigma_a"),
        ({"sigma_a": 1.0}, ValueError, r"sigma_a.*sigma_b"),
        ({"sigma_b": 2.0}, ValueError, r"sigma_a.*sigma_b"),
        ({"sigma_a": "1", "sigma_b": 2.0}, TypeError, "sigma_a"),
        ({"block": 0}, ValueError, r"block.*0"),
        ({"block": -16}, ValueError, r"block.*-16"),
        ({"block": 65}, ValueError, r"block.*65"),
        ({"block": 16.0}, TypeError, r"block.*16\.0"),
        ({"block": True}, TypeError, "block"),
        ({"inversion": "foo"}, ValueError, r"inversion.*'foo'"),
        ({"presmooth": 5.0}, ValueError, "presmooth"),
        ({"psf": "foo"}, ValueError, r"psf.*'foo'"),
        ({"psf": 3}, TypeError, r"psf.*3"),
    ],
)
def test_bad_arguments(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        blur_map(_img((64, 64)), **kwargs)


def test_invert_ratio_bad_inversion():
    with pytest.raises(ValueError, match=r"inversion.*'foo'"):
        invert_ratio(0.5, (0.0, 1.0, 2.0), "foo")


@pytest.mark.parametrize(
    "window, exc",
    [
        ((0, 0, 80, 40), ValueError),  # wider than the 70 px image
        ((-5, 0, 30, 30), ValueError),  # starts outside
        ((10, 10, 10, 30), ValueError),  # empty: x0 == x1
        ((30, 10, 20, 30), ValueError),  # x1 < x0
        (0.0, ValueError),  # fraction outside (0, 1]
        (1.5, ValueError),
        ("centre", TypeError),
        ((1, 2, 3), TypeError),
        (object(), TypeError),
    ],
    ids=["too-wide", "negative", "empty", "reversed", "frac0", "frac1.5", "str", "3-tuple",
         "object"],
)
def test_bad_window(window, exc):
    bm = _hand_map()
    with pytest.raises(exc, match="window"):
        bm.stats(window)
    with pytest.raises(exc, match="window"):
        mean_blur(bm, window=window)


def test_bad_window_on_an_image():
    with pytest.raises(ValueError, match="window"):
        mean_blur(_img((64, 64)), window=(0, 0, 65, 64))


# --- 6. numbers by hand -------------------------------------------------------------------------
def test_central_window_by_hand():
    assert central_window((480, 640), 0.5) == (160, 120, 480, 360)
    assert central_window((480, 640, 3), 0.5) == (160, 120, 480, 360)
    assert central_window((480, 640), 1.0) == (0, 0, 640, 480)
    assert central_window((100, 200), 0.3) == (70, 35, 130, 65)  # 60 x 30 px


def test_to_image_by_hand():
    bm = _hand_map()
    full = bm.to_image()
    assert full.shape == (50, 70)
    assert full[0, 0] == 1.0 and full[15, 15] == 1.0 and full[0, 16] == 2.0
    assert full[40, 63] == 7.0
    assert np.all(np.isnan(full[48:, :]))  # rows past the last whole block
    assert np.all(np.isnan(full[:, 64:]))
    assert np.isnan(full[0, 40])  # a NaN block stays NaN


def test_to_image_has_the_image_shape():
    img = step_edge(2.0, (100, 150), theta=0.2, seed=2)
    bm = blur_map(img)
    assert bm.sigma.shape == (100 // 16, 150 // 16)
    full = bm.to_image()
    assert full.shape == img.shape
    np.testing.assert_array_equal(full[:96:16, :144:16], bm.sigma)


@pytest.mark.parametrize("window", [(0, 0, 160, 160), (864, 600, 1024, 768), 0.2])
@pytest.mark.parametrize("psf", ["gaussian", "disc"])
def test_mean_blur_of_a_window_equals_the_whole_map(window, psf):
    # mean_blur computes only the window's blocks plus the filters' reach (issue 13): the
    # same numbers as the whole map, exactly
    img = checkerboard(3.0, 40.0, (768, 1024), seed=6)
    whole = blur_map(img, psf=psf).stats(window)
    assert whole.n_valid > 0
    assert mean_blur(img, window=window, psf=psf) == whole.mean


# --- blocks far from their truth (issue: "a confident wrong number") ---------------------------
@pytest.mark.slow  # VGA frames with the disc's tables, ~10 s
@pytest.mark.parametrize("sigma", [12.0, 16.0, 20.0])
def test_no_valid_block_reads_far_from_a_wide_disc_edge(sigma):
    # VGA-sized disc checkerboards at blur the coarse levels read: a block beside a wide edge,
    # whose fine levels' edge pixels sit on the ramp's plateau off its centre, is NaN (UNSTABLE)
    # rather than a fraction of the blur. Seeds and phases none of the estimator's constants
    # were chosen on (scripts/outlier_blocks.py measures more).
    from blurlib.simulate.patterns import disc_checkerboard

    rng = np.random.default_rng(int(sigma) + 300)
    for seed in (300, 301):
        img = disc_checkerboard(sigma, 8 * sigma, shape=(480, 640), seed=seed,
                                phase=tuple(float(x) for x in rng.uniform(0, 1, 2)))
        bm = blur_map(img, psf="disc")
        v = bm.sigma[bm.valid]
        assert v.size >= 10
        assert np.all((v >= sigma / 2) & (v <= 2 * sigma)), np.sort(v)[:5]


def test_a_lone_level_reading_is_kept_only_where_it_is_precise(monkeypatch):
    # the rule in scales._blend_levels: a block one level alone measures keeps its value only
    # within LONE_LEVEL_PRECISION x precision; with the check off, the same image keeps more
    # valid blocks, and every block the check removes is a lone level's imprecise reading
    from blurlib.estimate import BlockStatus, scales
    from blurlib.simulate.patterns import disc_checkerboard

    img = disc_checkerboard(6.0, 48.0, shape=(480, 640), seed=8, phase=(0.5, 0.1))
    on = blur_map(img, psf="disc")
    monkeypatch.setattr(scales, "LONE_LEVEL_PRECISION", math.inf)
    off = blur_map(img, psf="disc")
    removed = off.valid & ~on.valid
    assert removed.any() and not (on.valid & ~off.valid).any()
    assert np.all(off.sigma[removed] < 6.0 / 2)  # what it removes are the readings far from the blur
    assert np.array_equal(on.sigma[on.valid], off.sigma[on.valid])  # the others untouched
    assert np.all(np.isin(on.status[removed], (BlockStatus.UNSTABLE, BlockStatus.BEYOND_RANGE)))
