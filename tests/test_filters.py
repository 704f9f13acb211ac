"""Tests for blurlib.collision.filters: the moving average and the Kalman filter, each against an
independent implementation written here, plus properties (fixed points, ramps, NaN rules)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blurlib.collision.filters import KALMAN_Q, KALMAN_R, kalman_filter, moving_average


def _with_nans(rng, n, frac=0.2):
    x = rng.normal(0.05, 0.03, n)
    x[rng.random(n) < frac] = np.nan
    return x


# --- moving average: reference -------------------------------------------------------------
def _ma_loop(x, window, mode):
    """Plain loop over samples: the mean of the finite values in the (truncated) window."""
    n = len(x)
    out = np.full(n, np.nan)
    h = (window - 1) // 2
    for k in range(n):
        lo, hi = (k - window + 1, k + 1) if mode == "trailing" else (k - h, k + h + 1)
        seg = x[max(lo, 0) : min(hi, n)]
        seg = seg[np.isfinite(seg)]
        if seg.size:
            out[k] = seg.mean()
    return out


@pytest.mark.parametrize("mode", ["trailing", "centred"])
@pytest.mark.parametrize("window", [1, 3, 5, 15, 41])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ma_matches_loop(mode, window, seed):
    rng = np.random.default_rng(seed)
    x = _with_nans(rng, 60, frac=0.3)
    x[20:37] = np.nan  # a gap longer than the window (for most windows)
    np.testing.assert_allclose(
        moving_average(x, window, mode), _ma_loop(x, window, mode), rtol=0, atol=1e-13
    )


def test_ma_hand_worked():
    x = [1.0, 2.0, np.nan, 4.0]
    np.testing.assert_array_equal(moving_average(x, 3), [1.0, 1.5, 1.5, 3.0])
    np.testing.assert_array_equal(moving_average(x, 3, "centred"), [1.5, 1.5, 3.0, 4.0])
    np.testing.assert_array_equal(moving_average(x, 3, "centered"), [1.5, 1.5, 3.0, 4.0])


def test_ma_nan_only_where_window_empty():
    x = np.array([1.0, np.nan, np.nan, np.nan, np.nan, 3.0, np.nan])
    y = moving_average(x, 3)
    np.testing.assert_array_equal(np.isnan(y), [False, False, False, True, True, False, False])
    np.testing.assert_array_equal(y[[0, 1, 2, 5, 6]], [1.0, 1.0, 1.0, 3.0, 3.0])
    yc = moving_average(x, 3, "centred")
    np.testing.assert_array_equal(np.isnan(yc), [False, False, True, True, False, False, False])


def test_ma_inf_is_missing():
    np.testing.assert_array_equal(moving_average([1.0, np.inf, 3.0], 3), [1.0, 1.0, 2.0])


def test_ma_all_nan_and_empty():
    assert np.isnan(moving_average([np.nan] * 5, 3)).all()
    assert moving_average([], 15).shape == (0,)
    assert moving_average([], 15, "centred").shape == (0,)


def test_ma_window_one_is_identity():
    x = np.array([0.1, np.nan, 0.3, -2.0])
    np.testing.assert_array_equal(moving_average(x, 1), x)
    np.testing.assert_array_equal(moving_average(x, 1, "centred"), x)


def test_ma_shorter_than_window():
    x = np.array([1.0, 2.0, 3.0, 6.0])
    np.testing.assert_allclose(moving_average(x, 15), [1.0, 1.5, 2.0, 3.0])  # running mean
    np.testing.assert_allclose(moving_average(x, 15, "centred"), np.full(4, 3.0))


@pytest.mark.parametrize("window", [3, 7, 15])
def test_ma_centred_ramp_exact_in_interior(window):
    k = np.arange(80.0)
    x = 0.02 + 0.001 * k
    h = (window - 1) // 2
    y = moving_average(x, window, "centred")
    np.testing.assert_allclose(y[h:-h], x[h:-h], rtol=0, atol=1e-14)
    assert y[0] > x[0] and y[-1] < x[-1]  # truncated ends are one-sided


@pytest.mark.parametrize("window", [2, 5, 15])
def test_ma_trailing_ramp_lags_half_window(window):
    k = np.arange(80.0)
    slope = 0.001
    x = 0.02 + slope * k
    y = moving_average(x, window)
    lag = (window - 1) / 2
    np.testing.assert_allclose(
        y[window - 1 :], (0.02 + slope * (k - lag))[window - 1 :], rtol=0, atol=1e-14
    )


@given(
    c=st.floats(-1e3, 1e3, allow_nan=False),
    n=st.integers(1, 60),
    window=st.integers(1, 20),
    mode=st.sampled_from(["trailing", "centred"]),
    seed=st.integers(0, 2**16),
)
@settings(max_examples=50, deadline=None)
def test_ma_constant_is_fixed_point(c, n, window, mode, seed):
    if mode == "centred" and window % 2 == 0:
        window += 1
    x = np.full(n, c)
    x[np.random.default_rng(seed).random(n) < 0.3] = np.nan
    y = moving_average(x, window, mode)
    ok = np.isfinite(y)
    assert np.all(y[ok] == c)  # exact, not approximate
    np.testing.assert_array_equal(ok, np.isfinite(_ma_loop(x, window, mode)))


@given(
    x=st.lists(st.one_of(st.floats(-10, 10), st.just(float("nan"))), max_size=40),
    window=st.integers(1, 25),
)
@settings(max_examples=50, deadline=None)
def test_ma_property_matches_loop(x, window):
    x = np.array(x, dtype=float)
    np.testing.assert_allclose(
        moving_average(x, window), _ma_loop(x, window, "trailing"), rtol=0, atol=1e-12
    )
    w = window | 1
    np.testing.assert_allclose(
        moving_average(x, w, "centred"), _ma_loop(x, w, "centred"), rtol=0, atol=1e-12
    )


# --- moving average: bad input --------------------------------------------------------------
BAD_SERIES = [
    (None, TypeError),
    ("0.1 0.2", TypeError),
    (True, TypeError),
    ([True, False], TypeError),
    ([1j, 2j], TypeError),
    (np.array([0.1, "a"], dtype=object), TypeError),  # None is a missing value (NaN): test_inputs
    (0.5, ValueError),
    ([[0.1, 0.2]], ValueError),
    ([0.1, [0.2]], ValueError),
]


@pytest.mark.parametrize("value, exc", BAD_SERIES)
def test_ma_bad_x(value, exc):
    with pytest.raises(exc, match=r"^x must be a numeric 1-D array-like"):
        moving_average(value)


@pytest.mark.parametrize(
    "window, exc",
    [(True, TypeError), (15.0, TypeError), ("15", TypeError), (None, TypeError),
     (0, ValueError), (-3, ValueError)],
)
def test_ma_bad_window(window, exc):
    with pytest.raises(exc, match=r"^window must be an int >= 1"):
        moving_average([0.1, 0.2], window)


def test_ma_numpy_int_window_ok():
    np.testing.assert_array_equal(moving_average([1.0, 3.0], np.int64(2)), [1.0, 2.0])


def test_ma_even_window_centred():
    with pytest.raises(ValueError, match=r"^window must be odd for mode='centred', got 4"):
        moving_average([0.1, 0.2], 4, "centred")


@pytest.mark.parametrize("mode, exc", [("forward", ValueError), ("", ValueError),
                                       (None, TypeError), (1, TypeError)])
def test_ma_bad_mode(mode, exc):
    with pytest.raises(exc, match=r"^mode must be 'trailing' or 'centred'"):
        moving_average([0.1, 0.2], 3, mode)


# --- Kalman filter: an independent recursion -----------------------------------------------
def _kalman_reference(z, dt, q, r, x0=None, p0=None):
    """Textbook constant-velocity Kalman filter in plain NumPy (no filterpy)."""
    z = np.asarray(z, float)
    n = z.size
    F = np.array([[1.0, dt], [0.0, 1.0]])
    # discrete white-noise acceleration: G = [dt²/2, dt], Q = G Gᵀ q
    G = np.array([[0.5 * dt**2], [dt]])
    Q = q * (G @ G.T)
    if p0 is None:
        P = np.diag([r, r / dt**2])
    else:
        P = np.array(p0, float)
        P = P * np.eye(2) if P.ndim == 0 else (np.diag(P) if P.ndim == 1 else P)
    means = np.full((n, 2), np.nan)
    covs = np.full((n, 2, 2), np.nan)

    def update(x, P, zk):
        S = P[0, 0] + r
        K = P[:, 0] / S
        x = x + K * (zk - x[0])
        P = P - np.outer(K, P[0, :])
        return x, 0.5 * (P + P.T)

    good = np.isfinite(z)
    if x0 is not None:
        start, x = 0, np.array(x0, float)
        if good[0]:
            x, P = update(x, P, z[0])
    elif good.any():
        start = int(np.flatnonzero(good)[0])
        x = np.array([z[start], 0.0])
    else:
        return means[:, 0], means, covs
    means[start], covs[start] = x, P
    for k in range(start + 1, n):
        x = F @ x
        P = F @ P @ F.T + Q
        if good[k]:
            x, P = update(x, P, z[k])
        means[k], covs[k] = x, P
    return means[:, 0], means, covs


@pytest.mark.parametrize("q", [0.0, 1e-8, KALMAN_Q, 1e-3])
@pytest.mark.parametrize("r", [1e-4, KALMAN_R, 0.1])
@pytest.mark.parametrize("dt", [1.0, 0.04, 2.5])
def test_kalman_matches_reference(q, r, dt):
    rng = np.random.default_rng(int(1e6 * q + 1e3 * r + dt * 7))
    z = _with_nans(rng, 80)
    z[:3] = np.nan  # starts late
    z[3] = 0.04
    L, m, P = kalman_filter(z, dt, q=q, r=r, return_state=True)
    Lr, mr, Pr = _kalman_reference(z, dt, q, r)
    np.testing.assert_allclose(L, Lr, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m, mr, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P, Pr, rtol=1e-12, atol=1e-14)
    assert np.isnan(L[:3]).all() and np.isfinite(L[3:]).all()


@pytest.mark.parametrize(
    "x0, p0",
    [
        ([0.0, 0.0], None),
        ([0.05, 0.001], 0.5),
        (None, [1e-2, 1e-4]),
        ([0.02, 0.0], [[1e-2, 1e-4], [1e-4, 1e-3]]),
    ],
)
@pytest.mark.parametrize("first_nan", [False, True])
def test_kalman_matches_reference_with_start(x0, p0, first_nan):
    rng = np.random.default_rng(5)
    z = _with_nans(rng, 50)
    z[0] = np.nan if first_nan else 0.04
    L, m, P = kalman_filter(z, 1.0, q=1e-5, r=2e-3, x0=x0, p0=p0, return_state=True)
    Lr, mr, Pr = _kalman_reference(z, 1.0, 1e-5, 2e-3, x0=x0, p0=p0)
    np.testing.assert_allclose(m, mr, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P, Pr, rtol=1e-12, atol=1e-14)
    if x0 is not None:
        assert np.isfinite(L).all()  # output from sample 0 on
        if first_nan:
            assert L[0] == x0[0]


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 40),
    q=st.sampled_from([0.0, 1e-7, 1e-4]),
    r=st.sampled_from([1e-4, 1e-2]),
    dt=st.sampled_from([1.0, 0.1]),
)
@settings(max_examples=40, deadline=None)
def test_kalman_property_matches_reference(seed, n, q, r, dt):
    z = _with_nans(np.random.default_rng(seed), n, frac=0.4)
    np.testing.assert_allclose(
        kalman_filter(z, dt, q=q, r=r), _kalman_reference(z, dt, q, r)[0], rtol=1e-12, atol=1e-12
    )


# --- Kalman filter: properties ---------------------------------------------------------------
@given(
    c=st.floats(-10, 10, allow_nan=False),
    n=st.integers(1, 40),
    seed=st.integers(0, 2**16),
    q=st.sampled_from([0.0, KALMAN_Q, 1e-2]),
)
@settings(max_examples=50, deadline=None)
def test_kalman_constant_is_fixed_point(c, n, seed, q):
    z = np.full(n, c)
    z[np.random.default_rng(seed).random(n) < 0.3] = np.nan
    L, m, _ = kalman_filter(z, q=q, return_state=True)
    good = np.flatnonzero(np.isfinite(z))
    if good.size == 0:
        assert np.isnan(L).all()
        return
    assert np.isnan(L[: good[0]]).all()
    assert np.all(L[good[0] :] == c)  # exact once initialised
    assert np.all(m[good[0] :, 1] == 0.0)


def test_kalman_nan_measurement_outputs_prediction():
    z = np.array([0.02, 0.03, 0.035, np.nan, np.nan, 0.05])
    dt = 0.5
    L, m, P = kalman_filter(z, dt, return_state=True)
    F = np.array([[1.0, dt], [0.0, 1.0]])
    for k in (3, 4):
        np.testing.assert_allclose(m[k], F @ m[k - 1], rtol=1e-15)
        assert P[k, 0, 0] > P[k - 1, 0, 0]  # uncertainty grows without a measurement
    assert L[3] == m[3, 0]


def test_kalman_initialises_from_first_finite():
    L, m, P = kalman_filter([np.nan, np.nan, 0.07, 0.07], return_state=True)
    assert np.isnan(L[:2]).all() and np.isnan(m[:2]).all() and np.isnan(P[:2]).all()
    np.testing.assert_array_equal(m[2], [0.07, 0.0])
    np.testing.assert_allclose(P[2], np.diag([KALMAN_R, KALMAN_R]))  # default p0, dt = 1


def test_kalman_all_nan_and_empty():
    assert np.isnan(kalman_filter([np.nan, np.inf, np.nan])).all()
    assert kalman_filter([]).shape == (0,)
    L, m, P = kalman_filter([], return_state=True)
    assert m.shape == (0, 2) and P.shape == (0, 2, 2)
    assert kalman_filter([], x0=[0.0, 0.0]).shape == (0,)


def test_kalman_tracks_ramp_without_lag():
    # constant-velocity model: a straight line is tracked with vanishing error
    k = np.arange(300.0)
    z = 0.02 + 2e-4 * k
    L, m, _ = kalman_filter(z, return_state=True)
    assert abs(L[-1] - z[-1]) < 1e-6
    assert m[-1, 1] == pytest.approx(2e-4, rel=1e-3)


def test_kalman_smooths_noise_on_true_looming():
    # the paper's approach, 1000 -> 200 mm in 20 mm steps, noise std 0.03 per frame
    R = np.arange(1000.0, 199.0, -20.0)
    truth = 20.0 / R
    rng = np.random.default_rng(0)
    raw = truth + rng.normal(0, 0.03, truth.size)
    kf = kalman_filter(raw)
    rms_raw = np.sqrt(np.mean((raw - truth) ** 2))
    rms_kf = np.sqrt(np.mean((kf - truth) ** 2))
    assert rms_kf < 0.6 * rms_raw


def test_kalman_return_state_shapes():
    L, m, P = kalman_filter(np.linspace(0.02, 0.1, 9), return_state=True)
    assert L.shape == (9,) and m.shape == (9, 2) and P.shape == (9, 2, 2)
    np.testing.assert_array_equal(L, m[:, 0])
    np.testing.assert_allclose(P, np.transpose(P, (0, 2, 1)), rtol=1e-12)  # symmetric


# --- Kalman filter: bad input ---------------------------------------------------------------
@pytest.mark.parametrize("value, exc", BAD_SERIES)
def test_kalman_bad_z(value, exc):
    with pytest.raises(exc, match=r"^z must be a numeric 1-D array-like"):
        kalman_filter(value)


@pytest.mark.parametrize("dt, exc", [(0.0, ValueError), (-1.0, ValueError), (np.inf, ValueError),
                                     ("1", TypeError), (True, TypeError)])
def test_kalman_bad_dt(dt, exc):
    with pytest.raises(exc, match=r"^dt must be a positive finite number"):
        kalman_filter([0.1], dt)


@pytest.mark.parametrize("q, exc", [(-1e-6, ValueError), (np.nan, ValueError), (np.inf, ValueError),
                                    ("1e-6", TypeError), (None, TypeError)])
def test_kalman_bad_q(q, exc):
    with pytest.raises(exc, match=r"^q must be a non-negative finite number"):
        kalman_filter([0.1], q=q)


@pytest.mark.parametrize("r, exc", [(0.0, ValueError), (-1.0, ValueError), (np.nan, ValueError),
                                    ("1e-3", TypeError), (None, TypeError)])
def test_kalman_bad_r(r, exc):
    with pytest.raises(exc, match=r"^r must be a positive finite number"):
        kalman_filter([0.1], r=r)


@pytest.mark.parametrize("x0, exc", [([0.1], ValueError), ([0.1, 0.0, 0.0], ValueError),
                                     ([np.nan, 0.0], ValueError), ("0 0", TypeError),
                                     ([1j, 0], TypeError), (True, TypeError)])
def test_kalman_bad_x0(x0, exc):
    with pytest.raises(exc, match=r"^x0 must be None or 2"):
        kalman_filter([0.1], x0=x0)


@pytest.mark.parametrize(
    "p0, exc",
    [
        (0.0, ValueError),
        (-1.0, ValueError),
        ([1.0, -1.0], ValueError),
        ([1.0, 2.0, 3.0], ValueError),
        ([[1.0, 0.5], [0.0, 1.0]], ValueError),  # not symmetric
        ([[1e-10, 1e-11], [0.0, 1e-10]], ValueError),  # not symmetric, at a small scale
        ([[1.0, 2.0], [2.0, 1.0]], ValueError),  # not positive semi-definite
        ([[np.nan, 0.0], [0.0, 1.0]], ValueError),
        ("1", TypeError),
        (True, TypeError),
        ([[1j, 0], [0, 1]], TypeError),
    ],
)
def test_kalman_bad_p0(p0, exc):
    with pytest.raises(exc, match=r"^p0 "):
        kalman_filter([0.1], p0=p0)


def test_kalman_small_scale_p0_accepted():
    P0 = [[1e-10, 1e-11], [1e-11, 1e-10]]
    _, _, P = kalman_filter([0.1, 0.1], p0=P0, return_state=True)
    np.testing.assert_array_equal(P[0], P0)


def test_kalman_bad_return_state():
    with pytest.raises(TypeError, match=r"^return_state must be a bool"):
        kalman_filter([0.1], return_state=1)
