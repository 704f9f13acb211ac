"""blurlib.analysis.calibrate: defocus, side of focus, the blur-vs-1/R line and the focus offset c_f."""

import math

import numpy as np
import pandas as pd
import pytest

from blurlib.analysis import calibrate
from blurlib.analysis.calibrate import (
    BlurRangeCalibration,
    calibrate_focus_offset,
    corrected_results,
    defocus,
    fit_blur_vs_inverse_range,
    select_side,
    spearman_by_side,
)

NEAR, FAR = (-95.0, -52.0), (-48.0, 20.0)


# --- defocus ------------------------------------------------------------------------------------
def test_defocus_hand_worked_numbers():
    # |1/50 - 1/100| = 0.01 /mm; |1/200 - 1/100| = 0.005 /mm; zero at focus
    assert defocus(50.0, 100.0) == pytest.approx(0.01, abs=1e-15)
    assert isinstance(defocus(50.0, 100.0), float)
    np.testing.assert_allclose(defocus([25.0, 100.0, 200.0], 100.0), [0.03, 0.0, 0.005], atol=1e-15)
    assert defocus(40.0, math.inf) == pytest.approx(0.025)  # focused at infinity: 1/R


def test_defocus_same_value_either_side_of_focus():
    # the ambiguity of blur: 1/R = 1/R_f -/+ d give the same defocus
    rf, d = 56.0, 0.004
    assert defocus(1 / (1 / rf + d), rf) == pytest.approx(defocus(1 / (1 / rf - d), rf), rel=1e-12)


def test_defocus_nan_passes_through():
    out = defocus([50.0, np.nan], 100.0)
    assert np.isnan(out[1]) and out[0] == pytest.approx(0.01)


@pytest.mark.parametrize("kw, exc, word", [
    ({"range_mm": [10.0, -1.0], "focus_mm": 56.0}, ValueError, "range_mm"),
    ({"range_mm": 0.0, "focus_mm": 56.0}, ValueError, "range_mm"),
    ({"range_mm": "far", "focus_mm": 56.0}, TypeError, "range_mm"),
    ({"range_mm": 10.0, "focus_mm": 0.0}, ValueError, "focus_mm"),
    ({"range_mm": 10.0, "focus_mm": None}, TypeError, "focus_mm"),
])
def test_defocus_bad_inputs_name_the_argument(kw, exc, word):
    with pytest.raises(exc, match=word):
        defocus(**kw)


# --- the blur-vs-1/R line --------------------------------------------------------------------------
def test_fit_recovers_slope_and_intercept_and_inverts():
    K, b = 157.0, -1.7
    r = np.arange(11.0, 55.0, 1.0)
    cal = fit_blur_vs_inverse_range(r, K / r + b)
    assert isinstance(cal, BlurRangeCalibration)
    assert cal.slope_px_mm == pytest.approx(K, rel=1e-9)
    assert cal.intercept_px == pytest.approx(b, abs=1e-9)
    assert cal.focus_offset_px == pytest.approx(1.7, abs=1e-9)
    assert cal.implied_focus_mm == pytest.approx(157.0 / 1.7, rel=1e-9)
    assert cal.n_frames == r.size
    np.testing.assert_allclose(cal.range_from_blur(K / r + b), r, rtol=1e-9)
    np.testing.assert_allclose(cal.relative_range_error(r, cal.blur_at(r)), 0.0, atol=1e-9)


def test_fit_hand_worked_two_points():
    # through (1/20, 4) and (1/40, 2): slope (4 - 2) / (1/20 - 1/40) = 80, intercept 4 - 80/20 = 0
    cal = fit_blur_vs_inverse_range([20.0, 40.0], [4.0, 2.0])
    assert cal.slope_px_mm == pytest.approx(80.0, rel=1e-12)
    assert cal.intercept_px == pytest.approx(0.0, abs=1e-12)
    assert cal.range_from_blur(1.0) == pytest.approx(80.0)


def test_fit_ignores_nan_pairs_and_agrees_with_polyfit():
    rng = np.random.default_rng(0)
    r = np.linspace(12.0, 50.0, 30)
    g = 150.0 / r - 1.2 + rng.normal(0, 0.1, r.size)
    g_nan = g.copy()
    g_nan[[3, 7]] = np.nan
    cal = fit_blur_vs_inverse_range(r, g_nan)
    keep = np.isfinite(g_nan)
    K, b = np.polyfit(1 / r[keep], g[keep], 1)  # an independent implementation
    assert cal.n_frames == 28
    assert cal.slope_px_mm == pytest.approx(K, rel=1e-9)
    assert cal.intercept_px == pytest.approx(b, rel=1e-9)


def test_range_from_blur_is_nan_at_or_below_the_intercept():
    cal = BlurRangeCalibration(slope_px_mm=100.0, intercept_px=-1.0, n_frames=2)
    out = cal.range_from_blur([-2.0, -1.0, 0.0, 1.0, np.nan])
    assert np.isnan(out[[0, 1, 4]]).all()
    np.testing.assert_allclose(out[[2, 3]], [100.0, 50.0])
    assert BlurRangeCalibration(100.0, 1.0, 2).implied_focus_mm != BlurRangeCalibration(100.0, 1.0, 2).implied_focus_mm


def test_fit_too_few_points_gives_nan():
    cal = fit_blur_vs_inverse_range([20.0, 30.0], [1.0, np.nan])
    assert math.isnan(cal.slope_px_mm) and math.isnan(cal.intercept_px) and cal.n_frames == 1
    same = fit_blur_vs_inverse_range([20.0, 20.0], [1.0, 2.0])
    assert math.isnan(same.slope_px_mm)


def test_calibration_is_frozen():
    cal = BlurRangeCalibration(1.0, 0.0, 2)
    with pytest.raises(AttributeError):
        cal.slope_px_mm = 2.0


@pytest.mark.parametrize("args, exc, word", [
    (([10.0, 20.0], [1.0]), ValueError, "same length"),
    (([10.0, -20.0], [1.0, 2.0]), ValueError, "range_mm"),
    ((None, [1.0, 2.0]), TypeError, "range_mm"),
    (([10.0, 20.0], "blur"), TypeError, "blur"),
    (([[10.0, 20.0]], [[1.0, 2.0]]), ValueError, "range_mm"),
])
def test_fit_bad_inputs_name_the_argument(args, exc, word):
    with pytest.raises(exc, match=word):
        fit_blur_vs_inverse_range(*args)


# --- sides of focus ----------------------------------------------------------------------------------
def _sweep():
    z = np.arange(20.0, -96.0, -1.0)
    r = z + 106.1
    return pd.DataFrame({"z_mm": z, "range_mm": r, "blur_mean": 50.0 * defocus(r, 56.0) + 1.0,
                         "blur_median": 40.0 * defocus(r, 56.0) + 1.0})


def test_select_side_keeps_the_inclusive_interval_in_order():
    t = _sweep()
    near = select_side(t, "near", near=NEAR, far=FAR)
    far = select_side(t, "far", near=NEAR, far=FAR)
    assert near["z_mm"].iloc[0] == -52.0 and near["z_mm"].iloc[-1] == -95.0 and len(near) == 44
    assert far["z_mm"].iloc[0] == 20.0 and far["z_mm"].iloc[-1] == -48.0 and len(far) == 69
    assert list(near.index) == list(range(44))
    by_range = select_side(t, "near", near=(11.0, 54.5), far=(58.0, 127.0), column="range_mm")
    assert len(by_range) == 44


@pytest.mark.parametrize("kw, exc, word", [
    ({"side": "left"}, ValueError, "side"),
    ({"near": (-52.0, -95.0)}, ValueError, "near"),
    ({"far": 5.0}, TypeError, "far"),
    ({"column": "nope"}, ValueError, "column"),
])
def test_select_side_bad_inputs_name_the_argument(kw, exc, word):
    args = {"side": "near", "near": NEAR, "far": FAR} | kw
    with pytest.raises(exc, match=word):
        select_side(_sweep(), **args)


def test_spearman_by_side_is_one_for_a_thin_lens_blur_and_minus_one_reversed():
    t = _sweep()
    tab = spearman_by_side(t, 56.0, near=NEAR, far=FAR).set_index(["side", "stat"])
    assert np.allclose(tab["rho"], 1.0)
    assert tab.loc[("near", "blur_mean"), "n_frames"] == 44
    t["blur_mean"] = -t["blur_mean"]
    t.loc[3, "blur_median"] = np.nan
    tab = spearman_by_side(t, 56.0, near=NEAR, far=FAR).set_index(["side", "stat"])
    assert np.allclose(tab.xs("blur_mean", level="stat")["rho"], -1.0)
    assert tab.loc[("far", "blur_median"), "n_valid"] == 68


def test_spearman_matches_scipy():
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=40), rng.normal(size=40)
    a[5] = a[6]  # a tie
    assert calibrate._spearman(a, b) == pytest.approx(scipy_stats.spearmanr(a, b).statistic, abs=1e-12)


# --- per-run focus offset and corrected looming --------------------------------------------------------
def _runs():
    rows = []
    rng = np.arange(1000.0, 399.0, -20.0)
    for lens, K, cf in (("25mm", 15000.0, 15.0), ("8mm", 1500.0, 1.5)):
        for test in (1, 2):
            blur = K / rng - cf + 0.5
            df = pd.DataFrame({"lens": lens, "test": test, "frame": np.arange(rng.size),
                               "range_mm": rng, "blur_mean": blur, "blur_std": 0.01 * blur,
                               "blur_median": blur, "n_valid_blocks": 96, "n_window_blocks": 300,
                               "n_beyond_range": 0, "blur_valid": True})
            df.loc[df.index[-3:], ["blur_valid", "blur_mean", "n_valid_blocks"]] = [False, 99.0, 0]  # left out
            rows.append(df)
    return pd.concat(rows, ignore_index=True)


def test_calibrate_focus_offset_recovers_offset_and_slope():
    off = calibrate_focus_offset(_runs()).set_index(["lens", "test"])
    assert list(off.columns) == ["offset", "slope", "n_frames"]
    # blur = K/R - c_f + 0.5, so the fitted offset is c_f - 0.5 and the slope K
    assert off.loc[("25mm", 1), "offset"] == pytest.approx(14.5, rel=1e-9)
    assert off.loc[("8mm", 2), "slope"] == pytest.approx(1500.0, rel=1e-9)
    assert off.loc[("8mm", 2), "n_frames"] == 28


def test_corrected_looming_is_exact_for_an_exact_cue():
    res = _runs()
    cor = corrected_results(res, calibrate_focus_offset(res))
    assert set(res.columns) <= set(cor.columns) and len(cor) == len(res)
    ok = cor["blur_valid"] & cor["error_raw"].notna()
    assert ok.sum() > 20
    assert np.abs(cor.loc[ok, "error_raw"]).max() < 1e-9


def test_corrected_results_bad_inputs():
    res = _runs()
    with pytest.raises(ValueError, match="offsets"):
        corrected_results(res, pd.DataFrame({"lens": ["25mm"], "test": [1], "offset": [1.0]}))
    with pytest.raises(ValueError, match="results"):
        corrected_results(res.drop(columns="blur_std"), calibrate_focus_offset(res))
    with pytest.raises(TypeError, match="results"):
        calibrate_focus_offset({"lens": []})


def test_focus_from_both_sides_recovers_a_thin_lens_with_a_floor():
    t = _sweep()
    t["blur_mean"] = 160.0 * defocus(t["range_mm"], 56.0) + 0.6
    near = select_side(t, "near", near=NEAR, far=FAR)
    far = select_side(t, "far", near=NEAR, far=FAR)
    out = calibrate.focus_from_both_sides(fit_blur_vs_inverse_range(near["range_mm"], near["blur_mean"]),
                                          fit_blur_vs_inverse_range(far["range_mm"], far["blur_mean"]))
    assert out["slope_px_mm"] == pytest.approx(160.0, rel=1e-9)
    assert out["slope_asymmetry"] == pytest.approx(0.0, abs=1e-9)
    assert out["floor_px"] == pytest.approx(0.6, rel=1e-9)
    assert out["focus_mm"] == pytest.approx(56.0, rel=1e-9)
    with pytest.raises(TypeError, match="far"):
        calibrate.focus_from_both_sides(fit_blur_vs_inverse_range([20.0, 40.0], [4.0, 2.0]), None)


def test_thin_lens_blur_hand_worked_and_symmetric():
    # 100 * |1/50 - 1/100| + 0.5 = 1.5 px; the same defocus beyond focus gives the same blur
    assert calibrate.thin_lens_blur(50.0, 100.0, 100.0, 0.5) == pytest.approx(1.5, abs=1e-12)
    np.testing.assert_allclose(calibrate.thin_lens_blur([50.0, 1e12], 100.0, 100.0), [1.0, 1.0], rtol=1e-9)
    with pytest.raises(TypeError, match="slope_px_mm"):
        calibrate.thin_lens_blur(50.0, "K", 100.0)


# --- the floor in quadrature ------------------------------------------------------------------------
from blurlib.analysis.calibrate import (  # noqa: E402
    CalibrationWarning,
    QuadratureCalibration,
    calibrate_quadrature,
    fit_blur_quadrature,
    quadrature_results,
)


def _quad(r, K, rf, s0):
    return np.sqrt(s0**2 + (K * defocus(r, rf)) ** 2)


def test_quadrature_fit_recovers_known_constants_both_sides_of_focus():
    K, rf, s0 = 160.0, 56.0, 0.7
    r = np.arange(11.0, 127.0, 1.0)  # the fpd-xp005 sweep: crosses focus
    cal = fit_blur_quadrature(r, _quad(r, K, rf, s0))
    assert isinstance(cal, QuadratureCalibration) and cal.status == "ok" and cal.focus_fitted
    assert cal.slope_px_mm == pytest.approx(K, rel=1e-8)
    assert cal.focus_mm == pytest.approx(rf, rel=1e-8)
    assert cal.floor_px == pytest.approx(s0, rel=1e-7)
    assert cal.focus_offset_px == pytest.approx(K / rf, rel=1e-8)
    assert cal.n_frames == r.size and len(cal.residuals_px) == r.size
    assert cal.rms_residual_px < 1e-8


def test_quadrature_fit_one_side_with_noise_and_nan():
    # the synthetic approach: near side only, from focus (1000 mm) to 200 mm, noise 1 %
    K, rf, s0 = 7734.0, 1000.0, 0.49
    r = np.arange(1000.0, 199.0, -20.0)
    g = _quad(r, K, rf, s0) * (1 + 0.01 * np.random.default_rng(4).normal(size=r.size))
    g[[5, 9]] = np.nan
    cal = fit_blur_quadrature(r, g)
    assert cal.n_frames == r.size - 2
    assert np.isnan(cal.residuals_px[5]) and np.isfinite(cal.residuals_px[6])
    assert cal.slope_px_mm == pytest.approx(K, rel=0.02)
    assert cal.focus_mm == pytest.approx(rf, rel=0.02)
    assert cal.floor_px == pytest.approx(s0, abs=0.1)
    # a second, independent check of the residuals: measured minus model
    np.testing.assert_allclose(np.asarray(cal.residuals_px)[6], g[6] - cal.blur_at(r[6]), atol=1e-12)


def test_quadrature_fit_with_given_focus():
    K, rf, s0 = 300.0, 1000.0, 0.5
    r = np.arange(1000.0, 199.0, -20.0)
    cal = fit_blur_quadrature(r, _quad(r, K, rf, s0), focus_mm=rf)
    assert not cal.focus_fitted and cal.focus_mm == rf
    assert cal.slope_px_mm == pytest.approx(K, rel=1e-9)
    assert cal.floor_px == pytest.approx(s0, rel=1e-8)
    inf = fit_blur_quadrature(r, _quad(r, K, math.inf, s0), focus_mm=math.inf)  # focused at infinity
    assert inf.slope_px_mm == pytest.approx(K, rel=1e-9) and inf.focus_offset_px == 0.0


def test_quadrature_fits_the_floor_the_straight_line_cannot():
    # with a floor in quadrature the straight line misfits near focus (its offset even turns
    # negative, as for the 4.3 mm lens); the quadrature model fits to rounding
    r = np.arange(1000.0, 199.0, -20.0)
    g = _quad(r, 313.7, 1000.0, 0.49)
    line = fit_blur_vs_inverse_range(r, g)
    quad = fit_blur_quadrature(r, g)
    assert line.focus_offset_px < 0
    assert np.max(np.abs(line.blur_at(r) - g)) > 0.05
    assert quad.rms_residual_px < 1e-8


def test_corrected_looming_equals_the_thin_lens_truth():
    """Hand-worked: 25 mm f/2.8 at 1 m on 7.4 um pixels, disc moment-matched (k = 0.5).

    A = 25 / 2.8 = 8.92857 mm; c = A f s_f / (s_f - f) |1/R - 1/R_f| = 228.938 mm^2 x d;
    sigma_d = 0.5 c / 2 / 0.0074 mm, so K = 228.938 / 0.0296 = 7734.4 px mm and c_f = K / 1000
    = 7.734 px; at 800 mm sigma_d = 7734.4 (1/800 - 1/1000) = 1.934 px.
    """
    from blurlib.simulate import optics
    from blurlib.collision.looming import looming, true_looming

    cam = optics.paper_camera("25mm", focus_mm=1000.0)
    r = np.arange(1000.0, 199.0, -20.0)
    sigma = optics.blur_sigma_px(cam, r)  # sqrt(sigma_d^2 + 0.4^2)
    cal = fit_blur_quadrature(r, sigma)
    assert cal.slope_px_mm == pytest.approx(7734.4, rel=1e-4)
    assert cal.focus_mm == pytest.approx(1000.0, rel=1e-8)
    assert cal.floor_px == pytest.approx(0.4, rel=1e-7)
    assert cal.defocus_px(cal.blur_at(800.0)) == pytest.approx(1.934, abs=1e-3)
    truth = true_looming(r)
    np.testing.assert_allclose(cal.looming(sigma)[1:], truth[1:], rtol=1e-7)
    # the paper's form on the same blur is far off near focus (0.075 against 0.0204 at 980 mm)
    assert looming(sigma)[1] > 3 * truth[1]
    # far side: a target beyond focus, approaching it, shrinking blur
    rfar = np.arange(3000.0, 1100.0, -100.0)
    far = cal.looming(optics.blur_sigma_px(cam, rfar), side="far")
    np.testing.assert_allclose(far[1:], true_looming(rfar)[1:], rtol=1e-6)


@pytest.mark.parametrize("side, r", [("near", np.array([20.0, 30.0, 45.0])),
                                      ("far", np.array([60.0, 100.0, 400.0]))])
def test_quadrature_inversion_round_trip(side, r):
    cal = QuadratureCalibration(160.0, 56.0, 0.7, True, 10)
    back = cal.range_from_blur(cal.blur_at(r), side)
    np.testing.assert_allclose(back, r, rtol=1e-12)
    np.testing.assert_allclose(cal.relative_range_error(r, cal.blur_at(r), side), 0.0, atol=1e-12)
    assert isinstance(cal.range_from_blur(float(cal.blur_at(r[0])), side), float)


def test_quadrature_inversion_nan_with_reasons_and_a_warning():
    cal = QuadratureCalibration(160.0, 56.0, 0.7, True, 10)
    c_f = 160.0 / 56.0
    g = np.array([np.nan, 0.5, 0.7, 2.0, math.hypot(0.7, c_f + 0.1)])
    assert list(cal.range_reasons(g, "near")) == ["nan_blur", "at_floor", "at_floor", "ok", "ok"]
    assert list(cal.range_reasons(g, "far")) == ["nan_blur", "at_floor", "at_floor", "ok",
                                                 "beyond_infinity"]
    with pytest.warns(CalibrationWarning, match="2 value"):
        out = cal.range_from_blur(g, "near")
    assert np.isnan(out[:3]).all() and np.isfinite(out[3:]).all()
    with pytest.warns(CalibrationWarning, match="outside the thin-lens model"):
        far = cal.range_from_blur(g, "far")
    assert np.isnan(far[[0, 1, 2, 4]]).all() and np.isfinite(far[3])
    assert cal.range_reasons(2.0) == "ok"
    empty = fit_blur_quadrature([20.0, 30.0], [1.0, 2.0])  # 2 frames, 3 constants
    assert empty.status == "too few frames" and math.isnan(empty.slope_px_mm)
    assert list(empty.range_reasons([1.0])) == ["no_fit"]
    flat = fit_blur_quadrature([20.0, 30.0, 40.0, 50.0], [1.0, 1.0, 1.0, 1.0])
    assert flat.status == "no defocus" and math.isnan(flat.slope_px_mm)  # constant blur: no K


@pytest.mark.parametrize("args, kw, exc, word", [
    (([10.0, 20.0, 30.0], [1.0, 2.0]), {}, ValueError, "same length"),
    (([10.0, -20.0, 30.0], [1.0, 2.0, 3.0]), {}, ValueError, "range_mm"),
    (([10.0, 20.0, 30.0], [1.0, -2.0, 3.0]), {}, ValueError, "blur"),
    ((None, [1.0, 2.0]), {}, TypeError, "range_mm"),
    (([10.0, 20.0, 30.0], "blur"), {}, TypeError, "blur"),
    (([10.0, 20.0, 30.0], [1.0, 2.0, 3.0]), {"focus_mm": 0.0}, ValueError, "focus_mm"),
    (([10.0, 20.0, 30.0], [1.0, 2.0, 3.0]), {"focus_mm": "1 m"}, TypeError, "focus_mm"),
])
def test_quadrature_fit_bad_inputs_name_the_argument(args, kw, exc, word):
    with pytest.raises(exc, match=word):
        fit_blur_quadrature(*args, **kw)


def test_quadrature_methods_bad_inputs_name_the_argument():
    cal = QuadratureCalibration(160.0, 56.0, 0.7, True, 10)
    with pytest.raises(ValueError, match="side"):
        cal.range_from_blur(2.0, "left")
    with pytest.raises(TypeError, match="blur"):
        cal.defocus_px("2 px")
    with pytest.raises(ValueError, match="same length"):
        cal.relative_range_error([20.0, 30.0], [2.0])
    with pytest.raises(AttributeError):
        cal.floor_px = 0.0
    with pytest.raises(ValueError, match="focus"):
        calibrate_quadrature(_runs(), focus="guess")


def _quad_runs():
    rows = []
    rng = np.arange(1000.0, 199.0, -20.0)
    for lens, K, s0 in (("25mm", 7734.0, 0.49), ("4.3mm", 313.7, 0.49)):
        for test in (1, 2):
            blur = _quad(rng, K, 1000.0 + 10 * test, s0)
            rows.append(pd.DataFrame({"lens": lens, "test": test, "frame": np.arange(rng.size),
                                      "range_mm": rng, "focus_mm": 1000.0 + 10 * test, "blur_mean": blur,
                                      "blur_std": 0.01 * blur, "blur_median": blur, "n_valid_blocks": 96,
                                      "n_window_blocks": 300, "n_beyond_range": 0, "blur_valid": True}))
    return pd.concat(rows, ignore_index=True)


@pytest.mark.parametrize("focus", ["fit", "hand"])
def test_calibrate_quadrature_per_run_and_exact_corrected_looming(focus):
    res = _quad_runs()
    fits = calibrate_quadrature(res, focus=focus).set_index(["lens", "test"])
    assert fits.loc[("25mm", 2), "focus_mm"] == pytest.approx(1020.0, rel=1e-7)
    assert fits.loc[("4.3mm", 1), "slope"] == pytest.approx(313.7, rel=1e-7)
    assert fits.loc[("4.3mm", 1), "floor_px"] == pytest.approx(0.49, rel=1e-6)
    assert fits.loc[("25mm", 1), "offset"] == pytest.approx(7734.0 / 1010.0, rel=1e-7)
    cor = quadrature_results(res, fits.reset_index())
    assert len(cor) == len(res) and "defocus_px" in cor
    np.testing.assert_allclose(cor["blur_mean"], res["blur_mean"])  # the blur is kept
    ok = cor["error_raw"].notna()
    assert ok.sum() > 70
    assert np.abs(cor.loc[ok, "error_raw"]).max() < 1e-6
    with pytest.raises(ValueError, match="fits"):
        quadrature_results(res, fits.reset_index().iloc[:1])


@pytest.mark.parametrize("lens, r", [("25mm", 800.0), ("50mm", 900.0), ("4.3mm", 400.0)])
def test_paper_form_ratio_is_the_discrete_paper_looming_over_the_truth(lens, r):
    """L_b / L = R_f/(R_f - R) c^2/(c^2 + sigma0^2), against the paper's form on tiny steps."""
    from blurlib.simulate import optics
    from blurlib.collision.looming import looming, true_looming

    cam = optics.paper_camera(lens)
    cal = QuadratureCalibration.from_camera(cam, pixel_area=False)
    assert cal.slope_px_mm == pytest.approx(fit_blur_quadrature(
        np.arange(1000.0, 199.0, -20.0), optics.blur_sigma_px(cam, np.arange(1000.0, 199.0, -20.0))).slope_px_mm,
        rel=1e-7)
    rr = np.array([r + 0.01, r])
    ratio = looming(optics.blur_sigma_px(cam, rr))[1] / true_looming(rr)[1]
    assert ratio == pytest.approx(cal.paper_form_ratio(r), rel=1e-4)
    c = cal.defocus_px(cal.blur_at(r))
    assert cal.paper_form_ratio(r) == pytest.approx(1000.0 / (1000.0 - r) * c**2 / (c**2 + 0.16), rel=1e-12)
    assert np.isnan(cal.paper_form_ratio(1200.0))  # beyond focus
    with pytest.raises(TypeError, match="camera"):
        QuadratureCalibration.from_camera("25mm")


def _real_like():
    """Three 'sequences' of the fpd-xp005 sweep with a thin-lens blur, the floor in quadrature."""
    z = np.arange(20.0, -96.0, -1.0)
    r = z + 106.1
    return pd.concat([pd.DataFrame({"sequence": f"img{n}", "z_mm": z, "range_mm": r, "frame": np.arange(z.size),
                                    "blur_mean": _quad(r, 200.0, 56.0, 0.6) * (1 + 0.001 * n),
                                    "blur_median": _quad(r, 200.0, 56.0, 0.6), "blur_std": 0.1,
                                    "n_valid_blocks": 20, "n_window_blocks": 169, "n_beyond_range": 0})
                      for n in (1, 2, 3)], ignore_index=True)


def test_frame_set_splits_by_sequence_and_parity():
    t = _real_like()
    cal = calibrate.frame_set(t, sequence="img1", parity="even")
    test = calibrate.frame_set(t, sequence="img2", parity="odd")
    assert len(cal) == 58 and len(test) == 58
    assert (cal["z_mm"] % 2 == 0).all() and (test["z_mm"] % 2 != 0).all()
    assert set(cal["sequence"]) == {"img1"} and set(test["sequence"]) == {"img2"}
    assert len(calibrate.frame_set(t, sequence=["img2", "img3"])) == 2 * 116
    assert len(calibrate.frame_set(t, parity="all")) == len(t)
    with pytest.raises(ValueError, match="parity"):
        calibrate.frame_set(t, parity="even-ish")
    with pytest.raises(ValueError, match="sequence"):
        calibrate.frame_set(t, sequence="img9")
    with pytest.raises(TypeError, match="table"):
        calibrate.frame_set(t.to_dict(), sequence="img1")


def test_range_from_blur_test_calibrates_on_one_set_and_inverts_another():
    near = select_side(_real_like(), "near", near=NEAR, far=FAR)
    cal_frames = calibrate.frame_set(near, sequence="img1", parity="even")
    test_frames = calibrate.frame_set(near, sequence="img2", parity="odd")
    quad, ranges = calibrate.range_from_blur_test(cal_frames, test_frames, stat="blur_median")
    assert quad.slope_px_mm == pytest.approx(200.0, rel=1e-6) and quad.focus_mm == pytest.approx(56.0, rel=1e-6)
    assert len(ranges) == len(test_frames) and set(ranges["reason"]) == {"ok"}
    np.testing.assert_allclose(ranges["range_est_mm"], test_frames["range_mm"], rtol=1e-6)
    summ = calibrate.range_error_summary(ranges)
    assert summ.loc["img2", "median_abs_rel_error"] < 1e-6 and summ.loc["img2", "n_inverted"] == 22
    # a 0.1 % blur error (img1's mean) costs about 0.1 % x sigma / (c + c_f) in range: small, not zero
    _, biased = calibrate.range_from_blur_test(cal_frames, calibrate.frame_set(near, sequence="img3"))
    e = calibrate.range_error_summary(biased)
    assert 1e-4 < e.loc["img3", "median_abs_rel_error"] < 3e-3
    with pytest.raises(ValueError, match="test_frames"):
        calibrate.range_from_blur_test(cal_frames, test_frames.drop(columns="blur_mean"))


def test_corrected_looming_table_is_exact_on_the_near_side():
    near = select_side(_real_like(), "near", near=NEAR, far=FAR)
    g = calibrate.frame_set(near, sequence="img2")
    quad = fit_blur_quadrature(g["range_mm"], g["blur_median"])
    lt = calibrate.corrected_looming_table(g.assign(blur_mean=g["blur_median"]), quad, ma_window=5)
    ok = lt["error_raw"].notna()
    assert ok.sum() == len(g) - 1 and np.abs(lt.loc[ok, "error_raw"]).max() < 1e-6
    np.testing.assert_allclose(lt["blur_mean"], g["blur_median"])  # the measured blur is kept
    with pytest.raises(TypeError, match="calibration"):
        calibrate.corrected_looming_table(g, None)
    with pytest.raises(TypeError, match="offset"):
        calibrate.corrected_looming_table(g, quad, offset=1.0)


def test_robust_relative_fit_ignores_a_few_failed_frames():
    # an estimator that reads blur beyond its range low (0.4-0.5 x, as the 50 mm run's last
    # frames did) must not bend the calibration; least squares in px is bent by them
    K, rf, s0 = 31752.0, 1019.8, 0.49
    r = np.arange(1000.0, 419.0, -20.0)
    g = _quad(r, K, rf, s0) * (1 + 0.01 * np.random.default_rng(7).normal(size=r.size))
    g[-3:] *= [0.85, 0.47, 0.40]
    robust = fit_blur_quadrature(r, g)
    relative_ls = fit_blur_quadrature(r, g, robust=False)
    plain = fit_blur_quadrature(r, g, relative=False, robust=False)
    assert robust.slope_px_mm == pytest.approx(K, rel=0.05)  # measured 3.2 % low
    assert robust.focus_mm == pytest.approx(rf, rel=0.01)
    assert abs(relative_ls.slope_px_mm / K - 1) > 3 * abs(robust.slope_px_mm / K - 1)  # 22 % low
    assert plain.status == "no defocus"  # the squared blur of the failed frames bends the quadratic
    with pytest.raises(TypeError, match="robust"):
        fit_blur_quadrature(r, g, robust="yes")
