"""Inputs users pass every day (issue 15): every NumPy dtype and layout of an image, and
what the estimator does with random images (fuzzing), and series arguments (lists, tuples,
arrays, pandas Series; None as a missing value). The rule is in blurlib.io.images and
docs/inputs.md; every random draw is seeded and hypothesis runs derandomized.
"""

import math
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from blurlib import (
    blur_map,
    collision_warning,
    kalman_filter,
    looming,
    mean_blur,
    moving_average,
    time_to_contact,
    true_looming,
)
from blurlib.io.images import FLOAT_SAFE, estimator_input
from blurlib.estimate import BlockStatus, as_luminance
from blurlib.simulate.patterns import checkerboard, step_edge

#: few examples (each runs the estimator on a small image), reproducible in CI
PROPS = settings(max_examples=15, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow])

INT_DTYPES = ["i1", "i2", "i4", "i8", "u1", "u4", "u8"]
BYTE_ORDERS = ["<", ">"]
FLOAT_DTYPES = ["f2", "f4", "f8"]


def _same_map(a, b) -> None:
    """Bit-identical blur maps: sigma (NaN in the same blocks), status, level, edge counts."""
    np.testing.assert_array_equal(a.sigma, b.sigma)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.level, b.level)
    np.testing.assert_array_equal(a.n_edge, b.n_edge)
    assert a.noise_sigma == b.noise_sigma


def _close_map(a, b, rtol=1e-3, max_flips=0.05) -> None:
    """Nearly the same map: sigma within ``rtol`` where both are valid, few status changes."""
    both = a.valid & b.valid
    assert both.sum() >= 0.9 * max(a.valid.sum(), 1) - 1
    np.testing.assert_allclose(a.sigma[both], b.sigma[both], rtol=rtol)
    assert np.mean(a.status != b.status) <= max_flips


def _layout(arr: np.ndarray, layout: str, tmpdir: Path) -> np.ndarray:
    """The same pixels in another memory layout."""
    if layout == "contiguous":
        return np.ascontiguousarray(arr)
    if layout == "fortran":
        return np.asfortranarray(arr)
    if layout == "strided":  # every second pixel of a bigger array: a non-contiguous view
        big = np.zeros((arr.shape[0] * 2, arr.shape[1] * 2) + arr.shape[2:], arr.dtype)
        big[::2, ::2] = arr
        view = big[::2, ::2]
        assert not view.flags.c_contiguous
        return view
    if layout == "memmap":
        mm = np.memmap(tmpdir / f"img_{arr.dtype.str.replace('<', 'l').replace('>', 'b')}.dat",
                       dtype=arr.dtype, mode="w+", shape=arr.shape)
        mm[...] = arr
        mm.flush()
        return np.memmap(mm.filename, dtype=arr.dtype, mode="r", shape=arr.shape)
    raise AssertionError(layout)


@st.composite
def _uint8_images(draw):
    """A noisy blurred step edge or checkerboard, grey, RGB or RGBA, some of it clipped."""
    side = draw(st.sampled_from([48, 64, 80]))
    sigma = draw(st.floats(0.7, 5.0))
    low = draw(st.integers(0, 120))
    amp = draw(st.integers(30, 280 - low))  # low + amp > 255: the bright side clips
    seed = draw(st.integers(0, 2**16))
    if draw(st.booleans()):
        g = step_edge(sigma, (side, side), theta=draw(st.floats(0.0, 3.1)), low=low,
                      amplitude=amp, noise=draw(st.sampled_from([0.0, 1.0, 3.0])), seed=seed)
    else:
        g = checkerboard(sigma, max(16.0, 8 * sigma), (side, side), low=low, amplitude=amp,
                         seed=seed)
    channels = draw(st.sampled_from([0, 3, 4]))
    if channels:
        rng = np.random.default_rng(seed)
        planes = [g] + [np.clip(g.astype(int) + rng.integers(-20, 21), 0, 255).astype(np.uint8)
                        for _ in range(2)]
        if channels == 4:
            planes.append(rng.integers(0, 256, g.shape).astype(np.uint8))  # alpha: ignored
        g = np.stack(planes, axis=2)
    return g


# --- 1. every dtype gives the uint8 blur ---------------------------------------------------------
@PROPS
@given(img=_uint8_images(), dtype=st.sampled_from(INT_DTYPES), order=st.sampled_from(BYTE_ORDERS),
       layout=st.sampled_from(["contiguous", "fortran", "strided", "memmap"]))
def test_integer_dtypes_give_the_uint8_map_bit_for_bit(img, dtype, order, layout):
    """int8..int64, uint8..uint64, either byte order and layout: the same map as uint8."""
    if dtype == "i1" and img.max() > 127:
        img = img // 2  # int8 cannot hold 128..255: compare the halved image in both
    ref = blur_map(img)
    with tempfile.TemporaryDirectory() as tmp:
        x = _layout(img.astype(np.dtype(dtype).newbyteorder(order)), layout, Path(tmp))
        got = blur_map(x)
        del x
    _same_map(got, ref)


@PROPS
@given(img=_uint8_images(), dtype=st.sampled_from(FLOAT_DTYPES), order=st.sampled_from(BYTE_ORDERS),
       layout=st.sampled_from(["contiguous", "fortran", "strided", "memmap"]),
       scale=st.sampled_from([1.0, 1.0 / 255.0]))
def test_float_dtypes_agree_with_each_other_and_with_uint8(img, dtype, order, layout, scale):
    """Floats are used as they are: every float dtype and layout gives the float32 map of the
    same values bit for bit, and that map agrees with uint8's on 0..255 or 0..1 scale (no
    clipped pixels, no quantisation floor, so only rounding and threshold cases differ)."""
    if dtype == "f2" and scale != 1.0:
        scale = 1.0  # float16 holds 0..255 exactly, not k/255
    vals = img.astype(np.float64) * scale
    ref32 = blur_map(vals.astype(np.float32))
    with tempfile.TemporaryDirectory() as tmp:
        x = _layout(vals.astype(np.dtype(dtype).newbyteorder(order)), layout, Path(tmp))
        got = blur_map(x)
        del x
    _same_map(got, ref32)
    clipped = as_luminance(img)[1]
    if not clipped.any():  # away from clipping, floats and uint8 read the same blur
        _close_map(got, blur_map(img))


def test_uint16_full_scale_is_the_same_image_as_uint8():
    """uint16 keeps its full-scale meaning: v * 257 in uint16 is the uint8 image v."""
    img = step_edge(2.5, (96, 96), theta=0.4, low=40, amplitude=150, seed=3)
    _close_map(blur_map(img.astype(np.uint16) * 257), blur_map(img))
    for order in BYTE_ORDERS:  # byte order alone changes nothing
        x = (img.astype(np.uint16) * 257).astype(np.dtype("u2").newbyteorder(order))
        _same_map(blur_map(x), blur_map(img.astype(np.uint16) * 257))


def test_python_ints_read_like_uint8_the_issue_case():
    """The reported case: np.array built from Python ints (int64) read NaN, uint8 1.95 px."""
    img = step_edge(2.0, (128, 128), theta=0.3, seed=0)
    from_ints = np.array(img.tolist())
    assert from_ints.dtype == np.int64
    m8, m64 = mean_blur(img), mean_blur(from_ints)
    assert math.isfinite(m8) and m64 == m8


def test_integer_values_above_255_read_as_uint16():
    """int32 pixels up to 4095 (a 12-bit camera) are read as the same uint16 image."""
    rng = np.random.default_rng(5)
    img = (step_edge(2.0, (96, 96), theta=0.2, quantise=False, low=500, amplitude=3000, noise=0)
           + rng.normal(0, 8, (96, 96))).round().clip(0, 4095)
    _same_map(blur_map(img.astype(np.int32)), blur_map(img.astype(np.uint16)))
    _same_map(blur_map(img.astype(np.uint64)), blur_map(img.astype(np.uint16)))


def test_estimator_input_returns_uint8_as_is_and_converts_the_rest():
    img = step_edge(2.0, (32, 32), seed=1)
    assert estimator_input(img) is img  # no copy for the common case
    assert estimator_input(img.astype(np.int64)).dtype == np.uint8
    assert estimator_input((img.astype(np.int32) * 100)).dtype == np.uint16
    be = estimator_input(img.astype(">f8"))
    assert be.dtype == np.float64 and be.dtype.isnative
    rgba = np.dstack([img, img, img, np.full_like(img, 7)])
    assert estimator_input(rgba).shape == (32, 32, 3)  # alpha dropped first


# --- the errors: values that cannot be an image ------------------------------------------------
_BASE = np.full((32, 32), 100)
_BAD = [
    ("int8 negative", _BASE.astype(np.int8) - 120, ValueError, r"int8.*0\.\.65535.*-20\.\.-20"),
    ("int16 negative", np.where(np.eye(32, dtype=bool), -1, _BASE).astype(np.int16), ValueError,
     r"int16.*-1\.\.100"),
    ("int32 above 65535", (_BASE * 1000).astype(np.int32), ValueError, r"int32.*100000"),
    ("uint64 above 65535", np.full((32, 32), 2**40, np.uint64), ValueError, r"uint64.*65535"),
    ("big-endian int64 negative", (_BASE - 200).astype(">i8"), ValueError, r">i8.*-100"),
    ("float NaN", np.where(np.eye(32, dtype=bool), np.nan, 0.5), ValueError, r"finite"),
    ("float16 inf", np.full((32, 32), np.inf, np.float16), ValueError, r"finite"),
    ("bool", np.zeros((32, 32), bool), TypeError, r"integer or float dtype.*bool"),
    ("complex", np.zeros((32, 32), np.complex64), TypeError, r"complex64"),
    ("object from None", np.array([[1, None]] * 16, dtype=object), TypeError, r"object"),
    ("str", np.full((32, 32), "a"), TypeError, r"<U1"),
    ("datetime", np.zeros((32, 32), "datetime64[s]"), TypeError, r"datetime64"),
    ("masked array", np.ma.masked_array(_BASE.astype(np.uint8), mask=_BASE > 50), TypeError,
     r"masked array.*filled"),
    ("list", _BASE.tolist(), TypeError, r"numpy array"),
]


@pytest.mark.parametrize("name,image,exc,match", _BAD, ids=[b[0] for b in _BAD])
def test_values_that_cannot_be_an_image_raise_naming_the_dtype(name, image, exc, match):
    with pytest.raises(exc, match=match):
        blur_map(image)


@pytest.mark.parametrize("scale", [1e-300, 1e-20, 1e-6, 1e-3, 1e6, 1e20, 1e300])
def test_float_scale_is_free(scale):
    """Floats on any scale read the same blur (the noise is measured; far from any grey
    scale a power of two brings the image back, exactly)."""
    img = step_edge(2.0, (96, 96), theta=0.5, seed=2).astype(np.float64)
    _close_map(blur_map(img * scale), blur_map(img), rtol=1e-3)


def test_float_rescaling_is_exact_and_only_outside_the_safe_band():
    img = step_edge(2.0, (32, 32), seed=2).astype(np.float64)
    assert estimator_input(img) is img  # 60..190: used as it is
    assert FLOAT_SAFE[0] < 1 / 255 and estimator_input(img / 255).max() == (img / 255).max()
    tiny = img * 2.0**-40
    out = estimator_input(tiny)
    assert 0.5 <= out.max() < 1
    k = out.max() / tiny.max()
    assert math.frexp(k)[0] == 0.5  # a power of two ...
    np.testing.assert_array_equal(out, tiny * k)  # ... applied exactly: only exponents moved


# --- 6. fuzzing: random images -----------------------------------------------------------------
DOCUMENTED = (TypeError, ValueError)
FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def _random_images(draw):
    """Any dtype, shape from 8 x 8 up, grey/RGB/RGBA, contents from flat to noise to extremes."""
    h = draw(st.integers(8, 72))
    w = draw(st.integers(8, 72))
    shape = (h, w) + draw(st.sampled_from([(), (3,), (4,), (2,), (1,)]))
    dtype = np.dtype(draw(st.sampled_from(INT_DTYPES + FLOAT_DTYPES + ["u2"]))).newbyteorder(
        draw(st.sampled_from(BYTE_ORDERS)))
    seed = draw(st.integers(0, 2**20))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["flat", "noise", "steps", "extremes", "pattern", "sparse"]))
    if kind == "flat":
        v = np.full(shape, draw(st.integers(0, 255)), float)
    elif kind == "noise":
        v = rng.normal(draw(st.floats(0, 200)), draw(st.floats(0, 80)), shape)
    elif kind == "steps":
        v = np.where(rng.random(shape) < 0.5, draw(st.integers(0, 255)), draw(st.integers(0, 255)))
        v = v.astype(float)
    elif kind == "extremes":  # the dtype's own limits: negative, huge, 0 and max
        info = np.iinfo(dtype) if dtype.kind in "iu" else np.finfo(dtype)
        v = rng.choice([float(info.min), 0.0, float(info.max), 1.0], shape)
    elif kind == "pattern":
        s = draw(st.floats(0.5, 8.0))
        v = step_edge(s, (h, w), theta=draw(st.floats(0, 3.1)), quantise=False,
                      seed=seed).astype(float)
        if len(shape) == 3:
            v = np.repeat(v[..., None], shape[2], axis=2)
    else:
        v = np.zeros(shape)
        v[tuple(rng.integers(0, n) for n in shape)] = draw(st.floats(-1e6, 1e6))
    if dtype.kind in "iu":
        info = np.iinfo(dtype)
        v = np.clip(np.round(v), info.min, info.max)
    with np.errstate(over="ignore", invalid="ignore"):
        return v.astype(dtype)


@FUZZ
@given(img=_random_images(), block=st.sampled_from([8, 16]))
def test_fuzz_blur_map_raises_only_documented_errors_and_explains_every_nan(img, block):
    try:
        bm = blur_map(img, block=min(block, *img.shape[:2]))
    except DOCUMENTED as exc:
        assert "image" in str(exc)  # the message names the argument
        return
    s = bm.sigma
    assert not np.any(np.isinf(s)), "an infinite sigma"
    assert not np.any(s[np.isfinite(s)] < 0), "a negative sigma"
    assert math.isfinite(bm.noise_sigma) and bm.noise_sigma >= 0
    valid = bm.status == BlockStatus.VALID
    np.testing.assert_array_equal(np.isnan(s), ~valid)  # every NaN has a reason, no other
    assert set(np.unique(bm.status)) <= {int(c) for c in BlockStatus}
    assert np.all(bm.n_edge >= 0)


# --- 3. series arguments: lists, tuples, arrays, pandas Series alike ------------------------------
_RANGE = 1000.0 - 20.0 * np.arange(12)
_BLUR = 4000.0 / _RANGE + np.random.default_rng(7).normal(0, 0.05, 12)
_LOOM = np.diff(_RANGE, prepend=np.nan) / -_RANGE
_SERIES_FUNCS = [
    ("looming", lambda x: looming(x), _BLUR),
    ("looming power 2 offset", lambda x: looming(x, power=2.0, offset=0.5), _BLUR),
    ("true_looming", lambda x: true_looming(x), _RANGE),
    ("true_looming zeroed", lambda x: true_looming(x, zero_at_mm=1000.0), _RANGE),
    ("moving_average", lambda x: moving_average(x, 5), _LOOM),
    ("moving_average centred", lambda x: moving_average(x, 5, mode="centred"), _LOOM),
    ("kalman_filter", lambda x: kalman_filter(x), _LOOM),
    ("collision_warning", lambda x: collision_warning(x, speed=20.0, r_min=900.0), _LOOM),
    ("time_to_contact", lambda x: time_to_contact(x), _LOOM),
]
_IDS = [f[0] for f in _SERIES_FUNCS]


def _containers(values):
    """The same values as list, tuple, array, float32 array and pandas Series (three kinds)."""
    n = len(values)
    labels = np.arange(100, 100 + n)[::-1]  # a descending, non-default index: it is dropped
    return {
        "list": list(values), "tuple": tuple(float(v) for v in values),
        "array": np.asarray(values), "array big-endian": np.asarray(values, ">f8"),
        "series": pd.Series(values, index=labels),
        "series Float64": pd.Series(values, index=labels, dtype="Float64"),
        "series object": pd.Series(list(values), index=labels, dtype=object),
    }


@pytest.mark.parametrize("name,func,values", _SERIES_FUNCS, ids=_IDS)
def test_series_arguments_take_every_container_alike(name, func, values):
    ref = func(np.asarray(values, float))
    for kind, x in _containers(values).items():
        out = func(x)
        assert isinstance(out, np.ndarray), kind  # a plain array: the Series' index is dropped
        np.testing.assert_array_equal(out, ref, err_msg=kind)


@pytest.mark.parametrize("name,func,values", [f for f in _SERIES_FUNCS if "true" not in f[0]],
                         ids=[i for i in _IDS if "true" not in i])
def test_none_in_a_list_is_a_missing_value(name, func, values):
    """None (or pandas.NA) in a list, or NA in a nullable Series, is NaN: a missing sample."""
    with_nan = np.asarray(values, float).copy()
    with_nan[[3, 7]] = np.nan
    ref = func(with_nan)
    as_list = [None if i in (3, 7) else float(v) for i, v in enumerate(values)]
    np.testing.assert_array_equal(func(as_list), ref)
    as_na = [pd.NA if v is None else v for v in as_list]
    np.testing.assert_array_equal(func(as_na), ref)
    np.testing.assert_array_equal(func(pd.Series(as_list, dtype="Float64")), ref)
    assert not np.isnan(ref).all()  # the test compares something


def test_none_in_a_range_is_an_error_naming_its_index():
    rng = [float(r) for r in _RANGE]
    rng[4] = None
    with pytest.raises(ValueError, match=r"range_mm must be positive and finite.*nan at index 4"):
        true_looming(rng)


@pytest.mark.parametrize("bad,exc,match", [
    ([0.1, "a", 0.3], TypeError, r"dtype <U"),
    (np.array([0.1, "a", 0.3], dtype=object), TypeError, r"'a' \(str\) at index 1"),
    ([0.1, True, None], None, None),  # numpy makes this an object array: True is refused below
    (pd.Series(["0.1", "0.2"]), TypeError, r"dtype str"),
    (pd.Series([True, False], dtype="boolean"), TypeError, r"dtype boolean"),
    (pd.Series(pd.to_datetime(["2020-01-01", "2020-01-02"])), TypeError, r"datetime64"),
    (pd.DataFrame({"a": [1.0, 2.0], "b": [3.0, 4.0]}), ValueError, r"shape \(2, 2\)"),
    (None, TypeError, r"got None"),
])
def test_series_arguments_refuse_what_is_not_a_number(bad, exc, match):
    if exc is None:
        exc, match = TypeError, r"True \(bool\) at index 1"
    with pytest.raises(exc, match=r"^g must be a numeric 1-D array-like.*" + match):
        looming(bad)
