"""The window statistic (``statistic="mean"`` or ``"median"``): the monitor, the offline
pipeline, the calibration file and the command line agree, and the mean stays the default."""

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from blurlib import cli
from blurlib.analysis import experiment
from blurlib.analysis.calibrate import (
    CALIBRATION_VERSION, FRAME_RULES, LensCalibration, QuadratureCalibration, blur_column, calibrate_lens,
    load_calibration, measure_frames, range_table)
from blurlib.collision.filters import kalman_filter, moving_average
from blurlib.collision.looming import collision_warning, looming
from blurlib.collision.monitor import STATISTICS, LoomingMonitor, warmed_up
from blurlib.estimate import mean_blur
from blurlib.io.datasets import ImageSequence, read_image

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "data" / "fpd-xp005" / "img" / "rep1"
OFFSET_MM = 106.1  # range = Z + 106.1 mm (data/README.md)


def _z(p):
    return float(p.name.split("Z")[1].split("X")[0])


def _near(folder, zmax=-50):
    """The sample's near-side frames of a folder (Z <= zmax), farthest first, and their ranges."""
    files = sorted((p for p in folder.glob("XP005_Z*.jpg") if _z(p) <= zmax), key=lambda p: -_z(p))
    return files, np.array([_z(p) + OFFSET_MM for p in files])


@pytest.fixture(scope="module")
def near():
    files, r = _near(SAMPLE / "img1")
    assert len(files) >= 15
    return files, r


@pytest.fixture(scope="module")
def offline(near):
    files, r = near
    seq = ImageSequence(frames=[str(f) for f in files], range_mm=r, name="img1-near")
    return experiment.sequence_blur(seq, window=0.5, progress=False)


# --- the monitor ---------------------------------------------------------------------------------
def test_mean_is_the_default_and_the_choice_is_kept():
    assert STATISTICS == ("mean", "median")
    assert LoomingMonitor(20.0, 400.0).statistic == "mean"
    assert LoomingMonitor(20.0, 400.0, statistic="median").statistic == "median"
    assert "statistic='median'" in repr(LoomingMonitor(20.0, 400.0, statistic="median"))
    assert FRAME_RULES["statistic"] == "mean"


@pytest.mark.parametrize("bad, exc", [("mode", ValueError), ("Median", ValueError), ("", ValueError),
                                      (1, TypeError), (None, TypeError)])
def test_a_bad_statistic_names_the_argument_the_value_and_the_choices(bad, exc):
    with pytest.raises(exc) as info:
        LoomingMonitor(20.0, 400.0, statistic=bad)
    msg = str(info.value)
    assert "statistic" in msg and "'mean'" in msg and "'median'" in msg
    assert repr(bad) in msg or type(bad).__name__ in msg


@pytest.mark.parametrize("statistic", STATISTICS)
def test_monitor_equals_the_offline_pipeline_for_either_statistic(near, offline, statistic):
    """blur: sequence_blur's blur_<statistic>; looming: looming_table(statistic=...) trailing."""
    files, _ = near
    col = f"blur_{statistic}"
    mon = LoomingMonitor(1.0, 30.0, ma_window=5, statistic=statistic, kalman=True, history=None)
    hist = mon.run([str(f) for f in files])
    np.testing.assert_array_equal(hist["blur"].to_numpy(float), offline[col].to_numpy(float))
    g = offline[col].to_numpy(float)
    raw = looming(g)
    ma = moving_average(raw, 5, mode="trailing")
    np.testing.assert_array_equal(hist["looming_raw"].to_numpy(float), raw)
    np.testing.assert_array_equal(hist["looming"].to_numpy(float), ma)
    np.testing.assert_array_equal(hist["looming_kalman"].to_numpy(float), kalman_filter(raw))
    np.testing.assert_array_equal(hist["warning"].to_numpy(bool),
                                  collision_warning(ma, 1.0, 30.0) & warmed_up(raw, 5))
    # with looming_table's rules: its trailing columns, from the column it is told to take
    tab = experiment.looming_table(offline, ma_window=5, ma_mode="trailing", statistic=statistic)
    ruled = LoomingMonitor(1.0, 30.0, ma_window=5, statistic=statistic, min_valid_blocks=3,
                           max_beyond_fraction=0.5, kalman=True, history=None).run([str(f) for f in files])
    np.testing.assert_array_equal(ruled["looming_raw"].to_numpy(float), tab["looming_raw"].to_numpy(float))
    np.testing.assert_array_equal(ruled["looming"].to_numpy(float), tab["looming_ma"].to_numpy(float))
    np.testing.assert_array_equal(ruled["looming_kalman"].to_numpy(float), tab["looming_kalman"].to_numpy(float))
    np.testing.assert_array_equal(ruled["blur"].notna().to_numpy(), tab["blur_valid"].to_numpy(bool))


def test_the_median_is_another_number_and_the_mean_is_mean_blur(near, offline):
    files, _ = near
    mean = LoomingMonitor(1.0, 30.0).measure(str(files[-1])).blur
    median = LoomingMonitor(1.0, 30.0, statistic="median").measure(str(files[-1])).blur
    assert mean == mean_blur(read_image(files[-1]), 0.5)  # the default is unchanged
    assert median == offline["blur_median"].iloc[-1] and median != mean


def test_looming_table_defaults_to_the_mean_and_checks_the_statistic(offline):
    a = experiment.looming_table(offline)
    b = experiment.looming_table(offline, statistic="mean")
    pd.testing.assert_frame_equal(a, b)
    with pytest.raises(ValueError, match=r"statistic must be one of \('mean', 'median'\), got 'mode'"):
        experiment.looming_table(offline, statistic="mode")
    with pytest.raises(ValueError, match="blur_median"):
        experiment.looming_table(offline.drop(columns="blur_median"), statistic="median")


# --- the calibration file --------------------------------------------------------------------------
def _calibration(statistic="mean"):
    lens = QuadratureCalibration(200.0, 58.0, 0.65, True, 20, (), "ok")
    return LensCalibration("gaussian", lens, dict(FRAME_RULES, statistic=statistic), {}, {"side": "near"}, "test")


@pytest.mark.parametrize("statistic", STATISTICS)
def test_calibration_file_round_trip_keeps_the_statistic(tmp_path, statistic):
    path = _calibration(statistic).save(tmp_path / "c.json")
    d = json.loads(path.read_text())
    assert d["version"] == CALIBRATION_VERSION == 3
    assert d["frame_rules"]["statistic"] == statistic and f"window's {statistic} blur" in d["model"]
    back = load_calibration(path)
    assert back.statistic == statistic and back.rules == dict(FRAME_RULES, statistic=statistic)
    assert back.monitor(1.0, 30.0).statistic == statistic
    assert back.monitor(1.0, 30.0, statistic="mean").statistic == "mean"  # a caller may override it


def test_an_old_calibration_file_without_a_statistic_reads_as_the_mean(tmp_path):
    d = _calibration().to_dict()
    d["version"] = 1
    del d["frame_rules"]["statistic"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(d))
    cal = load_calibration(old)
    assert cal.statistic == "mean" and cal.rules == FRAME_RULES
    assert cal.monitor(1.0, 30.0).statistic == "mean"
    # a version this blurlib does not know, and a statistic it does not know, are refused
    d["version"] = 4
    old.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="version 4; this blurlib reads versions 1, 2, 3"):
        load_calibration(old)
    d["version"] = 2
    d["frame_rules"]["statistic"] = "mode"
    old.write_text(json.dumps(d))
    with pytest.raises(ValueError, match=r"frame_rules.statistic 'mode'; expected one of \('mean', 'median'\)"):
        load_calibration(old)


def test_measure_frames_and_range_table_use_the_calibrations_column(near, offline):
    files, r = near
    assert blur_column() == "blur_mean" and blur_column({"statistic": "median"}) == "blur_median"
    cal = _calibration("median")
    tab = measure_frames([str(f) for f in files], "gaussian", rules=cal.rules)
    assert "blur_median" in tab and "blur_mean" not in tab
    np.testing.assert_array_equal(tab["blur_median"].to_numpy(float),
                                  offline["blur_median"].where(
                                      experiment.looming_table(offline)["blur_valid"]).to_numpy(float))
    rt = range_table(tab, cal)
    np.testing.assert_array_equal(rt["range_from_blur_mm"].to_numpy(float),
                                  cal.lens.range_from_blur(tab["blur_median"].to_numpy(float), "near", warn=False))
    with pytest.raises(ValueError, match="blur_median"):
        range_table(measure_frames([str(f) for f in files[:2]], "gaussian"), cal)  # a mean table


def test_calibrate_lens_fits_and_records_the_median(near):
    files, r = near
    rules = dict(FRAME_RULES, statistic="median")
    cal, table = calibrate_lens([str(f) for f in files], r, psf="gaussian", rules=rules)
    assert cal.statistic == "median" and "blur_median" in table
    mean_cal, _ = calibrate_lens([str(f) for f in files], r, psf="gaussian")
    assert mean_cal.statistic == "mean" and mean_cal.lens.slope_px_mm != cal.lens.slope_px_mm


# --- the command line ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lists(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stat")
    out = []
    for name in ("img1", "img2"):
        files, r = _near(SAMPLE / name, zmax=-40)
        path = tmp / f"{name}.csv"
        pd.DataFrame({"frame": [str(f) for f in files], "range_mm": r}).to_csv(path, index=False)
        out.append(path)
    return tmp, *out


def _one_line_error(capsys, rc, *fragments):
    out, err = capsys.readouterr()
    assert rc == 2 and out == "" and "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("blurlib: error: "), err
    for f in fragments:
        assert f in lines[0], lines[0]


@pytest.mark.parametrize("command", ["loom", "calibrate"])
def test_a_bad_statistic_on_the_command_line_is_one_line(lists, command, capsys):
    tmp, cal_csv, _ = lists
    extra = ["--speed", "1", "--r-min", "30"] if command == "loom" else []
    rc = cli.main([command, str(cal_csv), *extra, "--statistic", "mode", "--out", str(tmp / "bad")])
    _one_line_error(capsys, rc, "--statistic", "mean, median", "'mode'")


def test_loom_statistic_median_writes_the_monitors_median(lists, capsys):
    tmp, _, test_csv = lists
    out = tmp / "loom_median"
    assert cli.main(["loom", str(test_csv), "--speed", "1", "--r-min", "30", "--ma-window", "5",
                     "--statistic", "median", "--out", str(out)]) == 0
    assert "window statistic: median" in capsys.readouterr().out
    t = pd.read_csv(out / "looming.csv")
    assert "blur_median" in t and "blur_mean" not in t
    files = pd.read_csv(test_csv)["frame"].tolist()
    ref = LoomingMonitor(1.0, 30.0, ma_window=5, statistic="median", min_valid_blocks=3,
                         max_beyond_fraction=0.5, history=None).run(files)
    np.testing.assert_allclose(t["blur_median"], ref["blur"], rtol=1e-8, equal_nan=True)
    np.testing.assert_allclose(t["looming_ma"], ref["looming"], rtol=1e-8, equal_nan=True)
    # without the option: the mean, as before
    assert cli.main(["loom", str(test_csv), "--speed", "1", "--r-min", "30", "--out", str(tmp / "loom_mean")]) == 0
    assert "window statistic" not in capsys.readouterr().out
    assert "blur_mean" in pd.read_csv(tmp / "loom_mean" / "looming.csv")


def test_calibrate_records_the_statistic_and_loom_and_range_use_it(lists, capsys):
    tmp, cal_csv, test_csv = lists
    path = tmp / "median.json"
    assert cli.main(["calibrate", str(cal_csv), "--psf", "gaussian", "--statistic", "median",
                     "--out", str(path)]) == 0
    assert "window statistic median" in capsys.readouterr().out
    assert json.loads(path.read_text())["frame_rules"]["statistic"] == "median"
    cal = load_calibration(path)
    # loom --calibration: the file's statistic ...
    assert cli.main(["loom", str(test_csv), "--speed", "1", "--r-min", "30", "--ma-window", "5",
                     "--calibration", str(path), "--out", str(tmp / "lc")]) == 0
    t = pd.read_csv(tmp / "lc" / "looming.csv")
    files = pd.read_csv(test_csv)["frame"].tolist()
    ref = cal.monitor(1.0, 30.0, ma_window=5, history=None).run(files)
    np.testing.assert_allclose(t["blur_median"], ref["blur"], rtol=1e-8, equal_nan=True)
    np.testing.assert_allclose(t["looming_ma"], ref["looming"], rtol=1e-8, equal_nan=True)
    # ... unless --statistic is given
    assert cli.main(["loom", str(test_csv), "--speed", "1", "--r-min", "30", "--ma-window", "5",
                     "--calibration", str(path), "--statistic", "mean", "--out", str(tmp / "lm")]) == 0
    assert "blur_mean" in pd.read_csv(tmp / "lm" / "looming.csv")
    # range: always the calibration's
    capsys.readouterr()
    assert cli.main(["range", str(test_csv), "--calibration", str(path), "--out", str(tmp / "r")]) == 0
    assert "window statistic median (the calibration's)" in capsys.readouterr().out
    got = pd.read_csv(tmp / "r" / "range.csv")
    ref = range_table(measure_frames(files, cal.psf, rules=cal.rules), cal)
    np.testing.assert_allclose(got["blur_median"], ref["blur_median"], rtol=1e-8)
    np.testing.assert_allclose(got["range_from_blur_mm"], ref["range_from_blur_mm"], rtol=1e-8, equal_nan=True)
    assert math.isfinite(got["range_from_blur_mm"].median())
