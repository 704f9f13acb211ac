"""The course (docs/course.md, issue 31): each step the teaching notebooks compute by hand
gives the number of the library call beside it, and every teaching notebook opens with its
learning goals and ends with exercises whose answers are folded.

The hand computations here are the notebooks' own (written out again, so that a change to the
library that moves a number the course teaches fails here, fast, without running a notebook).
"""

import math
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import brentq

import blurlib
from blurlib.collision.filters import KALMAN_Q, KALMAN_R
from blurlib.estimate import MAX_SIGMA_PX
from blurlib.simulate import optics, patterns

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "notebooks"
COURSE = ROOT / "docs" / "course.md"

#: The teaching notebooks, in the course's order (docs/course.md), and the practitioners'.
TEACHING = ["01_thin_lens_and_blur_map", "10_interactive_defocus_and_looming", "14_the_reblur_estimator",
            "02_blur_vs_range", "03_blur_spread_vs_range", "04_looming_raw", "05_looming_moving_average",
            "06_looming_kalman", "12_longer_lens", "07_real_camera", "08_looming_cues",
            "09_closed_loop_avoidance"]
PRACTITIONER = ["11_your_own_camera", "13_lines_and_texture"]


# --- the structure of the course ---------------------------------------------------------------
def _cells(stem):
    return nbformat.read(NB_DIR / f"{stem}.ipynb", as_version=4).cells


@pytest.mark.parametrize("stem", TEACHING)
def test_teaching_notebook_has_goals_and_folded_exercises(stem):
    cells = _cells(stem)
    md = [c.source for c in cells if c.cell_type == "markdown"]
    assert any("After this notebook you can" in s for s in md[:2]), f"{stem}: no learning goals at the top"
    ex = [i for i, s in enumerate(md) if re.match(r"#+ Exercises", s)]
    assert ex, f"{stem}: no Exercises cell"
    items = re.findall(r"^\d+\. ", md[ex[-1]], flags=re.M)
    assert len(items) >= 2, f"{stem}: {len(items)} exercises, at least two wanted"
    answers = "\n".join(md[ex[-1]:])
    assert re.search(r"<details>\s*<summary>(<b>)?Answer", answers), f"{stem}: the answers are not folded"
    assert len(re.findall(r"^\d+\. ", answers.split("<details>", 1)[1], flags=re.M)) >= len(items), \
        f"{stem}: fewer answers than exercises"


@pytest.mark.parametrize("stem", PRACTITIONER)
def test_practitioner_notebook_is_marked(stem):
    assert "For practitioners" in _cells(stem)[0].source


def test_course_and_readme_list_every_notebook():
    course, readme = COURSE.read_text(), (ROOT / "README.md").read_text()
    for stem in TEACHING + PRACTITIONER:
        assert stem in course, f"docs/course.md does not list {stem}"
        assert stem[:2] in readme, f"README's course table does not list notebook {stem[:2]}"
    on_disk = {p.stem for p in NB_DIR.glob("[0-9][0-9]_*.ipynb")} - {"00_the_paper_claim_by_claim"}
    assert on_disk <= set(TEACHING + PRACTITIONER), f"notebooks not in the course: {on_disk - set(TEACHING + PRACTITIONER)}"


# --- step by step, by hand and by the library ---------------------------------------------------
def test_thin_lens_by_hand():
    # notebooks 01 and 10: c, sigma_d = c / 4, K_c and K = K_c / (4 p), c_inf and c_f = c_inf / 4
    cam = optics.paper_camera("25mm", 1000.0)
    f, N, p, sf, s = 25.0, 2.8, cam.pixel_pitch_mm, 1000.0, 700.0
    A = f / N
    c_px = A * f * abs(s - sf) / (s * (sf - f)) / p
    assert c_px == pytest.approx(float(optics.blur_circle_px(cam, s)), rel=1e-12)
    assert c_px / 4 == pytest.approx(float(optics.blur_sigma_px(cam, s, include_floor=False)), rel=1e-12)
    Kc = A * f * sf / (sf - f)
    assert Kc == pytest.approx(optics.blur_constant_mm2(cam), rel=1e-12)
    assert Kc / (4 * p) == pytest.approx(7734.4, abs=0.1)      # K, px mm: what the fits print
    assert A * f / (sf - f) / p == pytest.approx(30.94, abs=0.01)  # c_inf, px (diameter)
    assert A * f / (sf - f) / (4 * p) == pytest.approx(7.73, abs=0.01)  # c_f, px (sigma scale)


def _peak(g):
    k = int(np.argmax(g))
    lo, mid, hi = np.log(g[k - 1:k + 2])
    d = 0.5 * (lo - hi) / (lo - 2 * mid + hi)
    return math.exp(mid - 0.25 * (lo - hi) * d)


def test_reblur_ratio_and_inversion_by_hand():
    # notebook 14: three Gaussian derivatives of one edge, their ratio, its two inversions
    sigma, sa, sb = 3.0, 2.0, 4.0
    scales = (sa / 2, sa, sb)
    image = patterns.step_edge(sigma, (32, 129), noise=0.0, quantise=False)
    g = [_peak(np.abs(gaussian_filter1d(image[16], t, order=1, truncate=6.0))) for t in scales]
    r = (g[0] - g[1]) / (g[1] - g[2])
    assert r == pytest.approx(float(blurlib.reblur_ratio(sigma, scales)), rel=1e-4)

    def r0(s):
        g0, ga, gb = (1 / math.sqrt(s * s + t * t) for t in scales)
        return (g0 - ga) / (ga - gb)

    exact = brentq(lambda s: r0(s) - r, 0.05, 400.0)
    assert exact == pytest.approx(float(blurlib.invert_ratio(r, scales)), rel=1e-4)
    assert exact == pytest.approx(sigma, rel=1e-4)
    t0 = scales[0]
    a_, b_ = math.sqrt(sa**2 - t0**2), math.sqrt(sb**2 - t0**2)
    closed = math.sqrt(max((a_ * b_ / ((b_ - a_) * r + b_)) ** 2 - t0**2, 0.0))
    assert closed == pytest.approx(float(blurlib.invert_ratio(r, scales, inversion="approx")), rel=1e-9)
    assert closed < 0.35 * sigma  # the closed form saturates below sigma_a
    # the published pair on the original image: a true sigma of 2 reads 0.78 (theory.md)
    assert float(blurlib.invert_ratio(blurlib.reblur_ratio(2.0, (0, 1, 2)), (0, 1, 2), "approx")) == \
        pytest.approx(0.78, abs=0.005)
    # the library's own call on the same edge, the pair as one level
    assert np.nanmedian(blurlib.blur_map(image, sigma_a=sa, sigma_b=sb).sigma) == pytest.approx(exact, rel=5e-3)


def test_estimator_range_is_the_coarsest_level_times_its_reach():
    from blurlib.estimate.scales import DEFAULT_LEVELS, DISC_REACH, LEVEL_UPPER, TABULATED_LEVELS

    assert MAX_SIGMA_PX["disc"] == pytest.approx(DISC_REACH * TABULATED_LEVELS[-1][0]) == pytest.approx(46.4)
    assert MAX_SIGMA_PX["gaussian"] == pytest.approx(LEVEL_UPPER * DEFAULT_LEVELS[-1][0]) == 96.0
    # the rendered 50 mm approach: valid to 44 px, BEYOND_RANGE at 48 px (docs/psf-models.md)
    assert 44.0 < MAX_SIGMA_PX["disc"] < 48.0


def _series(seed=0, n=41):
    rng = np.random.default_rng(seed)
    R = np.linspace(1000.0, 200.0, n)
    sigma = 7734.0 * (1 / R - 1 / 1000.0) + 0.5 + rng.normal(0, 0.05, n)
    sigma[[5, 17]] = np.nan
    return R, sigma


def test_looming_by_hand():
    # notebook 04: L[k] = sigma[k] / sigma[k-1] - 1, and with the offset c_f
    _, s = _series()
    by_hand = np.concatenate([[np.nan], s[1:] / s[:-1] - 1])
    np.testing.assert_allclose(blurlib.looming(s), by_hand, equal_nan=True, rtol=1e-12)
    c_f = 7.73
    by_hand = np.concatenate([[np.nan], (s[1:] + c_f) / (s[:-1] + c_f) - 1])
    np.testing.assert_allclose(blurlib.looming(s, offset=c_f), by_hand, equal_nan=True, rtol=1e-12)
    R = np.linspace(1000.0, 200.0, 41)
    np.testing.assert_allclose(blurlib.true_looming(R)[1:], 20.0 / R[1:], rtol=1e-12)


def _ma_by_hand(x, window, mode):
    half = window // 2
    out = np.full(x.size, np.nan)
    for k in range(x.size):
        lo, hi = (k - half, k + half + 1) if mode == "centred" else (k - window + 1, k + 1)
        w = x[max(lo, 0):min(hi, x.size)]
        if np.isfinite(w).any():
            out[k] = np.nanmean(w)
    return out


@pytest.mark.parametrize("mode", ["centred", "trailing"])
def test_moving_average_by_hand(mode):
    # notebook 05: the mean of the valid frames in the window, shrinking at the ends
    _, s = _series()
    L = blurlib.looming(s)
    np.testing.assert_allclose(blurlib.moving_average(L, 15, mode=mode), _ma_by_hand(L, 15, mode),
                               equal_nan=True, rtol=1e-12)


def _kalman_by_hand(z, q, r):
    F, H = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    Q = Q_discrete_white_noise(dim=2, dt=1.0, var=q)
    out = np.full(z.size, np.nan)
    k0 = int(np.flatnonzero(np.isfinite(z))[0])
    x, P = np.array([z[k0], 0.0]), np.diag([r, r])
    out[k0] = x[0]
    for k in range(k0 + 1, z.size):
        x, P = F @ x, F @ P @ F.T + Q
        if np.isfinite(z[k]):
            S = H @ P @ H.T + r
            K = P @ H.T / S
            x = x + (K * (z[k] - H @ x)).ravel()
            P = (np.eye(2) - K @ H) @ P
        out[k] = x[0]
    return out


@pytest.mark.parametrize("q, r", [(KALMAN_Q, KALMAN_R), (1e-4, 1e-3), (1e-6, 1e-1)])
def test_kalman_filter_by_hand(q, r):
    # notebook 06: predict, update where the frame has a value, the prediction where not
    _, s = _series()
    L = blurlib.looming(s)
    np.testing.assert_allclose(blurlib.kalman_filter(L, q=q, r=r), _kalman_by_hand(L, q, r),
                               equal_nan=True, rtol=1e-9, atol=1e-12)


def test_warning_by_hand():
    # notebook 09: L > v / R_min
    L = np.array([0.01, 0.05, 0.0667, 0.07, np.nan, 0.2])
    np.testing.assert_array_equal(blurlib.collision_warning(L, 20.0, 300.0), L > 20.0 / 300.0)


def test_quadrature_inversion_by_hand():
    # notebook 07: 1/R = 1/R_f + sigma_d / K on the near side, sigma_d = sqrt(sigma^2 - sigma_0^2)
    from blurlib.analysis import calibrate

    K, Rf, s0 = 7734.0, 1000.0, 0.6
    R = np.linspace(950.0, 250.0, 15)
    sigma = np.sqrt(s0**2 + (K * (1 / R - 1 / Rf)) ** 2)
    cal = calibrate.fit_blur_quadrature(R, sigma)
    sd = np.sqrt(np.maximum(sigma**2 - cal.floor_px**2, 0))
    by_hand = 1 / (1 / cal.focus_mm + sd / cal.slope_px_mm)
    np.testing.assert_allclose(by_hand, R, rtol=1e-4)
    assert cal.focus_offset_px == pytest.approx(cal.slope_px_mm / cal.focus_mm, rel=1e-12)
