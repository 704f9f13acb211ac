"""calibrate_lens(fit=...): the lens fitted to the side of focus the camera inverts, or to both."""

import json
import warnings

import numpy as np
import pytest

from blurlib import cli
from blurlib.analysis.calibrate import (
    FIT_CHOICES, CalibrationWarning, LensCalibration, QuadratureCalibration, _fit_lens, calibrate_lens,
    load_calibration)
from blurlib.simulate.patterns import checkerboard

K_NEAR, K_FAR, FOCUS, FLOOR = 220.0, 150.0, 56.0, 0.7


def _asymmetric_blur(r):
    """A lens whose blur grows faster nearer than focus than beyond it (px; r in mm)."""
    k = np.where(r < FOCUS, K_NEAR, K_FAR)
    return np.sqrt(FLOOR**2 + (k * (1 / r - 1 / FOCUS)) ** 2)


@pytest.fixture(scope="module")
def asymmetric():
    # 40 frames from 22 to 120 mm with the blur of that lens (Gaussian checkerboards, seeds and
    # phases of their own); every second one is held out by calibrate_lens
    r = np.linspace(120.0, 22.0, 40)
    rng = np.random.default_rng(41)
    frames = [checkerboard(float(s), 64.0, (360, 480), phase=tuple(rng.uniform(0, 64, 2)), seed=500 + i)
              for i, s in enumerate(_asymmetric_blur(r))]
    return frames, r


def test_a_side_fit_follows_the_side_it_is_for(asymmetric):
    frames, r = asymmetric
    side, _ = calibrate_lens(frames, r, psf="gaussian")
    both, _ = calibrate_lens(frames, r, psf="gaussian", fit="both")
    assert side.fitted_on == "near" and both.fitted_on == "both"
    # the near side's slope: the side fit recovers it, the fit to both sides is pulled toward the far side's
    err_side = abs(side.lens.slope_px_mm / K_NEAR - 1)
    err_both = abs(both.lens.slope_px_mm / K_NEAR - 1)
    assert err_side < 0.05 and err_side < err_both
    # and range from blur on the held-out near frames follows
    assert side.holdout["n_frames"] >= 6
    assert side.holdout["median_abs_rel_error"] < both.holdout["median_abs_rel_error"]
    assert side.holdout["median_abs_rel_error"] < 0.03


def test_a_far_side_fit_uses_the_far_frames(asymmetric):
    frames, r = asymmetric
    far, _ = calibrate_lens(frames, r, psf="gaussian", side="far")
    assert far.fitted_on == "far"
    assert abs(far.lens.slope_px_mm / K_FAR - 1) < abs(far.lens.slope_px_mm / K_NEAR - 1)


def test_a_side_with_too_few_frames_falls_back_to_both_with_a_warning(asymmetric):
    frames, r = asymmetric
    keep = (r < 28) | (r > FOCUS)  # at most two near frames left among the calibration frames
    fr = [f for f, k in zip(frames, keep) if k]
    with pytest.warns(UserWarning, match="too few for a fit"):
        cal, _ = calibrate_lens(fr, r[keep], psf="gaussian")
    assert cal.fitted_on == "both"


def test_a_bad_fit_names_the_argument_and_the_choices():
    with pytest.raises(ValueError, match=r"fit must be one of \('side', 'both'\), got 'sideways'"):
        calibrate_lens([np.zeros((32, 32))], [50.0], psf="gaussian", fit="sideways")
    assert FIT_CHOICES == ("side", "both")


def test_the_file_keeps_the_side_and_an_older_file_reads_as_both(tmp_path):
    lens = QuadratureCalibration(200.0, 56.0, 0.7, True, 20, (), "ok")
    path = LensCalibration("gaussian", lens, fitted_on="near").save(tmp_path / "c.json")
    assert load_calibration(path).fitted_on == "near"
    d = json.loads(path.read_text())
    assert d["lens"]["fitted_on"] == "near"
    del d["lens"]["fitted_on"]
    d["version"] = 2
    path.write_text(json.dumps(d))
    assert load_calibration(path).fitted_on == "both"
    d["version"] = 3
    d["lens"]["fitted_on"] = "sideways"
    path.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="lens.fitted_on 'sideways'"):
        load_calibration(path)


def test_a_bad_fit_on_the_command_line_is_one_line(tmp_path, capsys):
    assert cli.main(["calibrate", str(tmp_path / "none.csv"), "--fit", "sideways"]) == 2
    err = capsys.readouterr().err
    assert "--fit" in err and "'sideways'" in err and "'side', 'both'" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_a_side_that_does_not_follow_the_thin_lens_falls_back_to_both():
    # the near side's blur grows as the square root of the defocus (a model reading large blur
    # low): fitted alone it sends the focus past far-side frames well outside its depth of
    # field, so the lens is fitted to both sides, with a warning that says why
    from blurlib.analysis.calibrate import CalibrationWarning, _fit_lens

    r = np.linspace(120.0, 15.0, 43)
    c = 200.0 * np.abs(1 / r - 1 / 56.0)
    g = np.sqrt(0.7**2 + np.where(r < 56.0, 3 * np.sqrt(c), c) ** 2)
    with pytest.warns(CalibrationWarning, match="moves the focus to .* past calibration frames outside its depth"):
        lens, fitted_on, used = _fit_lens(r, g, "near", "side")
    assert fitted_on == "both" and used.all() and lens.n_frames == r.size
    # where the side follows the model, no warning and the side's frames only
    ok = np.sqrt(0.7**2 + c**2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lens, fitted_on, used = _fit_lens(r, ok, "near", "side")
    assert fitted_on == "near" and not used[r > 60].any() and lens.focus_mm == pytest.approx(56.0, rel=1e-6)


def test_only_the_kept_models_fallback_is_reported(monkeypatch):
    # psf="auto" fits every candidate model; a candidate that is not kept must not warn about
    # its own fit. Here the measured model (stood in by a name) reads a near side that does
    # not follow the thin lens, the Gaussian one that does: the Gaussian is kept, no warning.
    import pandas as pd

    from blurlib.analysis import calibrate

    r = np.linspace(120.0, 15.0, 86)
    c = 200.0 * np.abs(1 / r - 1 / 56.0)
    series = {"disc": np.sqrt(0.7**2 + np.where(r < 56.0, 3 * np.sqrt(c), c) ** 2),
              "gaussian": np.sqrt(0.7**2 + c**2)}

    def frames_table(frames, psf, **kw):
        return pd.DataFrame({"frame": range(r.size), "file": [str(i) for i in range(r.size)],
                             "blur_mean": series[psf], "reason": ""})

    monkeypatch.setattr(calibrate, "measure_psf", lambda frames, **kw: "disc")
    monkeypatch.setattr(calibrate, "measure_frames", frames_table)
    frames = [np.zeros((8, 8))] * r.size
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal, _ = calibrate.calibrate_lens(frames, r, psf="auto")
    assert cal.psf == "gaussian" and cal.fitted_on == "near"
    # kept anyway (the only candidate): its fallback is the user's to know
    with pytest.warns(calibrate.CalibrationWarning, match="fitted to both sides"):
        cal, _ = calibrate.calibrate_lens(frames, r, psf="disc")
    assert cal.fitted_on == "both"


def test_a_side_without_defocus_falls_back_and_says_why():
    # the near side has enough frames, but its blur shrinks toward the camera: no fit alone
    r = np.linspace(120.0, 15.0, 86)
    g = np.sqrt(0.7**2 + (200.0 * np.abs(1 / r - 1 / 56.0)) ** 2)
    near = r < 56.0
    g[near] = np.sqrt(30.0 - 4000.0 / r[near] ** 2)
    with pytest.warns(CalibrationWarning, match=r"near side .* gives no fit alone \(status 'no defocus'\)"):
        lens, fitted_on, _ = _fit_lens(r, g, "near", "side")
    assert fitted_on == "both" and lens.status == "ok"


def _blur_table(monkeypatch, r, series):
    """Stand the frames' measurement in by the given blur per PSF model name."""
    import pandas as pd

    from blurlib.analysis import calibrate

    def frames_table(frames, psf, **kw):
        return pd.DataFrame({"frame": range(r.size), "file": [str(i) for i in range(r.size)],
                             "blur_mean": series[psf], "reason": ""})

    monkeypatch.setattr(calibrate, "measure_psf", lambda frames, **kw: "disc")
    monkeypatch.setattr(calibrate, "measure_frames", frames_table)
    return [np.zeros((8, 8))] * r.size


def test_a_model_whose_fit_fails_is_not_kept_and_none_fitting_is_said(monkeypatch, tmp_path, capsys):
    # the first candidate's blur does not grow with the defocus (no K, R_f, sigma0): it is
    # scored as the worst, the next one is kept; with no candidate that fits, the calibration
    # carries the status and the command line says so in one line
    r = np.linspace(120.0, 15.0, 40)
    fails = np.sqrt(30.0 - 4000.0 / r**2)
    series = {"disc": fails, "gaussian": np.sqrt(0.7**2 + (200.0 * np.abs(1 / r - 1 / 56.0)) ** 2)}
    frames = _blur_table(monkeypatch, r, series)
    cal, _ = calibrate_lens(frames, r, psf="auto")
    assert cal.psf == "gaussian" and cal.lens.status == "ok"
    assert cal.holdout["psf_choice"]["disc"] == np.inf
    bad, _ = calibrate_lens(frames, r, psf="disc")
    assert bad.lens.status == "no defocus" and np.isnan(bad.lens.slope_px_mm)
    assert bad.holdout["n_inverted"] == 0 and np.isnan(bad.holdout["median_abs_rel_error"])
    import cv2

    rows = ["file,range_mm"]
    for i, ri in enumerate(r):
        cv2.imwrite(str(tmp_path / f"f{i:02d}.png"), np.full((32, 32), 128, np.uint8))
        rows.append(f"f{i:02d}.png,{ri}")
    (tmp_path / "frames.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "cal.json"
    assert cli.main(["calibrate", str(tmp_path / "frames.csv"), "--psf", "disc", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "could not be fitted against range: no defocus" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1 and not out.exists()
