"""Tests for blurlib.looming: hand-worked numbers, exactness of the discrete forms, NaN rules."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from blurlib.collision.looming import (
    collision_warning,
    looming,
    looming_threshold,
    time_to_contact,
    true_looming,
)

#: The paper's approach: 1000 mm down to 200 mm in 20 mm steps.
PAPER_RANGE = np.arange(1000.0, 199.0, -20.0)


# --- hand-worked numbers --------------------------------------------------------------------
def test_true_looming_hand_worked():
    L = true_looming(PAPER_RANGE)
    assert np.isnan(L[0])
    assert L[1] == pytest.approx(20 / 980, rel=1e-15)
    assert L[-1] == pytest.approx(0.1, rel=1e-15)  # 20 / 200
    np.testing.assert_allclose(L[1:], 20 / PAPER_RANGE[1:], rtol=1e-15)


def test_true_looming_dt_scales_inverse():
    # 20 mm per 0.5 s is 40 mm/s: looming per second doubles.
    L = true_looming(PAPER_RANGE, dt=0.5)
    np.testing.assert_allclose(L[1:], 40 / PAPER_RANGE[1:], rtol=1e-15)


def test_true_looming_receding_is_negative():
    L = true_looming(PAPER_RANGE[::-1])
    assert np.all(L[1:] < 0)
    assert L[1] == pytest.approx(-20 / 220, rel=1e-15)


def test_true_looming_zeroed_at_focus():
    L0 = true_looming(PAPER_RANGE, zero_at_mm=1000.0)
    L = true_looming(PAPER_RANGE)
    np.testing.assert_allclose(L0[1:], L[1:] - 20 / 1000, rtol=0, atol=1e-15)
    # crosses zero where R equals the zeroing range
    assert true_looming([1020.0, 1000.0], zero_at_mm=1000.0)[1] == pytest.approx(0, abs=1e-15)
    assert L0[-1] == pytest.approx(0.1 - 0.02, rel=1e-14)


def test_looming_paper_form_hand_worked():
    # blur radius 2, 2.5 px: L = 0.5 / 2
    np.testing.assert_array_equal(looming([2.0, 2.5, 2.0]), [np.nan, 0.25, -0.2])


# --- exactness: looming(g(R)) == true_looming(R) --------------------------------------------
@pytest.mark.parametrize("power", [1.0, 2.0, -1.0, 0.5, 3])
@pytest.mark.parametrize("dt", [1.0, 0.04])
def test_looming_exact_for_power_law(power, dt):
    g = 7.3e4 * PAPER_RANGE ** (-power)
    np.testing.assert_allclose(
        looming(g, dt, power=power), true_looming(PAPER_RANGE, dt), rtol=1e-12, atol=1e-12
    )


def test_looming_exact_for_area_is_sahin_gaudiano():
    # projected area A ∝ 1/R²: L = ΔA / (2A) to first order; the exact discrete form agrees
    A = 1e6 / PAPER_RANGE**2
    L = looming(A, power=2)
    first_order = np.diff(A) / (2 * A[:-1])
    np.testing.assert_allclose(L[1:], first_order, rtol=0.06)
    np.testing.assert_allclose(L, true_looming(PAPER_RANGE), rtol=1e-12)


@given(
    start=st.floats(300.0, 5000.0),
    step=st.floats(0.1, 50.0),
    n=st.integers(2, 40),
    power=st.sampled_from([1.0, 2.0, -1.0]),
    scale=st.floats(1e-3, 1e6),
)
@settings(max_examples=50, deadline=None)
def test_looming_exact_property(start, step, n, power, scale):
    R = start - step * np.arange(n)
    R = R[R > 10.0]
    if R.size < 2:
        return
    np.testing.assert_allclose(
        looming(scale * R ** (-power), power=power), true_looming(R), rtol=1e-10, atol=1e-12
    )


# --- finite focus ---------------------------------------------------------------------------
SF = 1000.0  # focus distance (mm)
K = 0.05 * 25.0 * SF / (SF - 25.0)  # A f s_f / (s_f - f) for a 25 mm f/2 lens (mm²)
CF = K / SF  # blur of an object at infinity (mm)


def _blur_near(s):
    return K * (1.0 / s - 1.0 / SF)


def test_looming_with_offset_is_exact_finite_focus():
    s = PAPER_RANGE[1:]  # strictly nearer than focus
    c = _blur_near(s)
    np.testing.assert_allclose(looming(c, offset=CF), true_looming(s), rtol=1e-12, atol=1e-14)


def test_paper_form_overestimates_by_sf_over_sf_minus_s():
    s = PAPER_RANGE[1:]
    c = _blur_near(s)
    L_paper = looming(c)
    L_true = looming(c, offset=CF)
    # exact discrete relation: the factor uses the previous frame's range
    np.testing.assert_allclose(L_paper[1:], L_true[1:] * SF / (SF - s[:-1]), rtol=1e-12)
    assert np.all(L_paper[1:] > L_true[1:])
    ratio = L_paper[1:] / L_true[1:]
    assert np.all(np.diff(ratio) < 0)  # overestimate largest near focus ...
    assert ratio[0] == pytest.approx(SF / 20.0)  # 50 times at 980 mm
    assert ratio[-1] == pytest.approx(SF / (SF - 220.0))  # ... and shrinking at close range


def test_paper_form_nan_at_focus():
    # at s = s_f the blur is 0: no looming from the ratio, no warning, no crash
    c = _blur_near(PAPER_RANGE)
    assert c[0] == 0.0
    L = looming(c)
    assert np.isnan(L[:2]).all() and np.isfinite(L[2:]).all()


# --- NaN and non-positive values ------------------------------------------------------------
def test_dropped_frame_changes_only_two_elements():
    g = 5e3 / PAPER_RANGE
    ref = looming(g)
    g2 = g.copy()
    g2[10] = np.nan
    L = looming(g2)
    changed = np.flatnonzero(~((L == ref) | (np.isnan(L) & np.isnan(ref))))
    np.testing.assert_array_equal(changed, [10, 11])
    assert np.isnan(L[[10, 11]]).all()


def test_nan_at_ends():
    g = 5e3 / PAPER_RANGE
    g[[0, -1]] = np.nan
    L = looming(g)
    assert np.isnan(L[[0, 1, -1]]).all()
    assert np.isfinite(L[2:-1]).all()


def test_inf_treated_like_nan():
    L = looming([1.0, np.inf, 2.0, 3.0])
    assert np.isnan(L[:3]).all() and L[3] == pytest.approx(0.5)


@pytest.mark.parametrize("power", [1.0, 2.0, -1.0])
def test_non_positive_gives_nan_without_warning(power, recwarn):
    L = looming([1.0, 0.0, 2.0, -1.0, 4.0, 5.0], power=power)
    assert np.isnan(L[:5]).all() and np.isfinite(L[5])
    assert len(recwarn) == 0


def test_offset_rescues_non_positive():
    L = looming([-0.5, 0.5], offset=1.0)
    assert L[1] == pytest.approx(2.0)  # h: 0.5 -> 1.5


def test_empty_and_single():
    assert looming([]).shape == (0,)
    assert true_looming([]).shape == (0,)
    assert np.isnan(looming([3.0])).all() and looming([3.0]).shape == (1,)
    assert np.isnan(true_looming([300.0])).all()


def test_accepts_lists_and_ints():
    np.testing.assert_array_equal(looming([2, 4]), [np.nan, 1.0])
    assert looming(np.array([2, 4], dtype=np.int32)).dtype == float


# --- warning and time to contact ------------------------------------------------------------
def test_threshold_hand_worked():
    assert looming_threshold(20.0, 400.0) == pytest.approx(0.05)


def test_collision_warning_fires_inside_safe_range():
    # at constant speed, L > v / R_min exactly when R < R_min
    L = true_looming(PAPER_RANGE)
    warn = collision_warning(L, speed=20.0, r_min=410.0)
    np.testing.assert_array_equal(warn, PAPER_RANGE < 410.0)
    assert warn.dtype == bool


def test_collision_warning_nan_is_false_and_scalars():
    np.testing.assert_array_equal(
        collision_warning([np.nan, 0.2, 0.01], 10.0, 100.0), [False, True, False]
    )
    assert collision_warning(0.2, 10.0, 100.0) is True
    assert collision_warning(np.nan, 10.0, 100.0) is False
    assert collision_warning(0.1, 10.0, 100.0) is False  # strictly greater
    assert collision_warning([], 10.0, 100.0).shape == (0,)


def test_time_to_contact():
    np.testing.assert_array_equal(
        time_to_contact([0.1, 0.0, -0.05, np.nan, 0.5]), [10.0, np.inf, np.inf, np.nan, 2.0]
    )
    assert time_to_contact(0.25) == 4.0 and isinstance(time_to_contact(0.25), float)
    assert time_to_contact(-1.0) == np.inf
    assert np.isnan(time_to_contact(np.nan))


def test_time_to_contact_pairs_with_true_looming():
    # tau[k] = R[k] / v: frames left at 20 mm per frame
    tau = time_to_contact(true_looming(PAPER_RANGE))
    np.testing.assert_allclose(tau[1:], PAPER_RANGE[1:] / 20.0, rtol=1e-14)
    assert tau[-1] == pytest.approx(10.0)


# --- bad input ------------------------------------------------------------------------------
BAD_SERIES = [
    (None, TypeError),
    ("1, 2, 3", TypeError),
    (b"12", TypeError),
    (True, TypeError),
    ([True, False], TypeError),
    ([1 + 2j, 3j], TypeError),
    (np.array([1, "a"], dtype=object), TypeError),
    (["a", "b"], TypeError),
    ([[1.0, 2.0], [3.0, 4.0]], ValueError),
    ([1.0, [2.0, 3.0]], ValueError),
]


@pytest.mark.parametrize("value, exc", BAD_SERIES)
def test_looming_bad_g(value, exc):
    with pytest.raises(exc, match=r"^g must be a numeric 1-D array-like"):
        looming(value)


def test_looming_scalar_g_rejected():
    with pytest.raises(ValueError, match=r"g must be .*1-D.*got 3\.0.*shape \(\)"):
        looming(3.0)


def test_error_message_abbreviates_value():
    with pytest.raises(ValueError, match=r"g must be") as info:
        looming(np.ones((100, 100)))
    assert "..." in str(info.value) and len(str(info.value)) < 200


@pytest.mark.parametrize("value, exc", BAD_SERIES[:-2] + [([[1.0, 2.0]], ValueError)])
def test_true_looming_bad_range_type(value, exc):
    with pytest.raises(exc, match=r"^range_mm must be"):
        true_looming(value)


@pytest.mark.parametrize(
    "R, index",
    [
        ([1000.0, 980.0, 0.0, 940.0], 2),
        ([1000.0, -5.0], 1),
        ([np.nan, 980.0], 0),
        ([1000.0, np.inf], 1),
    ],
)
def test_true_looming_non_positive_range(R, index):
    with pytest.raises(ValueError, match=rf"range_mm must be positive and finite.*index {index}"):
        true_looming(R)


@pytest.mark.parametrize(
    "R, index",
    [
        ([1000.0, 980.0, 980.0, 940.0], 2),
        ([1000.0, 980.0, 990.0], 2),
        ([500.0, 500.0], 1),
        ([200.0, 220.0, 240.0, 230.0], 3),
    ],
)
def test_true_looming_not_monotone(R, index):
    with pytest.raises(ValueError, match=rf"range_mm must be strictly monotone.*index {index}"):
        true_looming(R)


@pytest.mark.parametrize("dt, exc", [(0.0, ValueError), (-1.0, ValueError),
                                     (np.inf, ValueError), (np.nan, ValueError),
                                     ("1", TypeError), (None, TypeError), (True, TypeError),
                                     ([1.0], TypeError)])
def test_bad_dt(dt, exc):
    with pytest.raises(exc, match=r"^dt must be a positive finite number"):
        looming([1.0, 2.0], dt)
    with pytest.raises(exc, match=r"^dt must be a positive finite number"):
        true_looming([2.0, 1.0], dt)


@pytest.mark.parametrize("power, exc", [(0, ValueError), (0.0, ValueError), (np.inf, ValueError),
                                        (np.nan, ValueError), ("2", TypeError), (None, TypeError),
                                        (False, TypeError)])
def test_bad_power(power, exc):
    with pytest.raises(exc, match=r"^power must be a nonzero finite number"):
        looming([1.0, 2.0], power=power)


@pytest.mark.parametrize("offset, exc", [(np.nan, ValueError), (-np.inf, ValueError),
                                         ("0", TypeError), (None, TypeError)])
def test_bad_offset(offset, exc):
    with pytest.raises(exc, match=r"^offset must be a finite number"):
        looming([1.0, 2.0], offset=offset)


@pytest.mark.parametrize("z, exc", [(0.0, ValueError), (-1000.0, ValueError),
                                    (np.nan, ValueError), ("1000", TypeError)])
def test_bad_zero_at(z, exc):
    with pytest.raises(exc, match=r"^zero_at_mm must be a positive"):
        true_looming([2.0, 1.0], zero_at_mm=z)


@pytest.mark.parametrize("name", ["speed", "r_min"])
@pytest.mark.parametrize("value, exc", [(0.0, ValueError), (-2.0, ValueError),
                                        (np.inf, ValueError), (np.nan, ValueError),
                                        ("20", TypeError), (None, TypeError), (True, TypeError)])
def test_bad_speed_rmin(name, value, exc):
    kwargs = {"speed": 20.0, "r_min": 400.0, name: value}
    with pytest.raises(exc, match=rf"^{name} must be a positive finite number"):
        collision_warning([0.1], **kwargs)
    with pytest.raises(exc, match=rf"^{name} must be a positive finite number"):
        looming_threshold(**kwargs)


@pytest.mark.parametrize("value, exc", BAD_SERIES)
def test_bad_L(value, exc):
    with pytest.raises(exc, match=r"^L must be a numeric 1-D array-like or a number"):
        collision_warning(value, 20.0, 400.0)
    with pytest.raises(exc, match=r"^L must be a numeric 1-D array-like or a number"):
        time_to_contact(value)


def test_focus_looming_is_the_looming_of_a_cue_proportional_to_the_focus_offset():
    # blur focused at R_f is proportional to |1/R - 1/R_f| (thin lens): looming() of such a
    # cue is focus_looming, to rounding, on both sides of focus, and ~ L R_f / (R_f - R)
    from blurlib.collision.looming import FOCUS_MARGIN, focus_looming

    near = np.arange(780.0, 199.0, -20.0)
    cue = 7.7e3 * np.abs(1.0 / near - 1.0 / 1000.0)
    Lf = focus_looming(near, 1000.0)
    np.testing.assert_allclose(Lf[1:], looming(cue)[1:], rtol=1e-12)
    # the continuous form L R_f / (R_f - R), to first order in the 20 mm step (a step is up to
    # 10 % of the distance to focus, and of the range, here)
    L = true_looming(near)
    np.testing.assert_allclose(Lf[1:], L[1:] * 1000.0 / (1000.0 - near[1:]), rtol=0.1)
    far = np.arange(3000.0, 1300.0, -20.0)  # approaching from beyond focus: the blur shrinks
    assert np.all(focus_looming(far, 1000.0)[1:] < 0)
    # inside the margin and across focus there is no value, not a huge number
    cross = np.arange(1400.0, 599.0, -20.0)
    Lc = focus_looming(cross, 1000.0)
    inside = np.abs(cross - 1000.0) < FOCUS_MARGIN * 1000.0
    assert np.isnan(Lc[inside]).all() and np.isfinite(Lc[1:][~inside[1:]]).all()
    assert np.isnan(focus_looming([1010.0, 990.0], 1000.0, margin=0.0)[1])  # crosses focus
    with pytest.raises(ValueError, match="margin must be in"):
        focus_looming(near, 1000.0, margin=1.0)
    with pytest.raises(ValueError, match="focus_mm must be a positive"):
        focus_looming(near, -1.0)
