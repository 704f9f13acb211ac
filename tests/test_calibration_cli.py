"""blurlib calibrate / range / loom --calibration: the command line gives the library's numbers."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from blurlib import cli
from blurlib.analysis.calibrate import (
    CALIBRATION_VERSION, calibrate_lens, load_calibration, measure_frames, range_table)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "data" / "fpd-xp005" / "img" / "rep1"


def _frame_list(tmp, folder, name, zmin=-70):
    """A frame list (range_mm = Z + 106.1) of the sample's frames from Z = zmin down, nearest last."""
    rows = []
    for p in folder.glob("XP005_Z*.jpg"):
        z = float(p.name.split("Z")[1].split("X")[0])
        if z <= zmin:
            rows.append((z, p))
    rows.sort(key=lambda t: -t[0])
    path = tmp / name
    pd.DataFrame({"frame": [str(p) for _, p in rows], "range_mm": [z + 106.1 for z, _ in rows]}).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def lists(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cal")
    return tmp, _frame_list(tmp, SAMPLE / "img1", "cal.csv", zmin=-40), _frame_list(tmp, SAMPLE / "img2", "test.csv")


@pytest.fixture(scope="module")
def calibrated(lists):
    tmp, cal_csv, _ = lists
    assert cli.main(["calibrate", str(cal_csv), "--psf", "gaussian", "--out", str(tmp / "c.json")]) == 0
    return tmp / "c.json"


def test_calibrate_writes_a_versioned_file_the_library_reproduces(lists, calibrated, capsys):
    tmp, cal_csv, _ = lists
    d = json.loads(calibrated.read_text())
    assert d["format"] == "blurlib-calibration" and d["version"] == CALIBRATION_VERSION
    t = pd.read_csv(cal_csv)
    cal, _ = calibrate_lens(t["frame"].tolist(), t["range_mm"].to_numpy(), psf="gaussian")
    assert d["lens"]["slope_px_mm"] == pytest.approx(cal.lens.slope_px_mm, rel=1e-12)
    assert d["lens"]["floor_px"] == pytest.approx(cal.lens.floor_px, rel=1e-9, abs=1e-12)
    assert d["holdout"]["median_abs_rel_error"] == pytest.approx(cal.holdout["median_abs_rel_error"], rel=1e-12)
    assert d["holdout"]["n_frames"] > 3
    back = load_calibration(calibrated)
    assert back.lens.focus_mm == cal.lens.focus_mm and back.psf == "gaussian"


def test_range_csv_equals_the_library_route(lists, calibrated, capsys):
    tmp, _, test_csv = lists
    assert cli.main(["range", str(test_csv), "--calibration", str(calibrated), "--out", str(tmp / "r")]) == 0
    got = pd.read_csv(tmp / "r" / "range.csv")
    for col in ("frame", "blur_mean", "range_from_blur_mm", "reason"):
        assert col in got
    t = pd.read_csv(test_csv)
    cal = load_calibration(calibrated)
    ref = range_table(measure_frames(t["frame"].tolist(), cal.psf, rules=cal.rules), cal)
    np.testing.assert_allclose(got["blur_mean"], ref["blur_mean"], rtol=1e-8)
    np.testing.assert_allclose(got["range_from_blur_mm"], ref["range_from_blur_mm"], rtol=1e-8, equal_nan=True)
    e = (got["range_from_blur_mm"] - got["range_mm"]).abs() / got["range_mm"]
    assert e.median() < 0.1  # a real calibration, not noise
    assert "median |error|" in capsys.readouterr().out


def test_loom_with_the_calibration_uses_the_corrected_form_and_warms_up(lists, calibrated):
    tmp, _, test_csv = lists
    out = tmp / "l"
    assert cli.main(["loom", str(test_csv), "--speed", "2", "--r-min", "30", "--ma-window", "5",
                     "--calibration", str(calibrated), "--out", str(out)]) == 0
    t = pd.read_csv(out / "looming.csv")
    assert list(t["warming_up"][:5]) == [True] * 5 and not t["warming_up"][5:].any()
    assert not (t["warning"] & t["warming_up"]).any()
    cal = load_calibration(calibrated)
    c = np.sqrt(np.maximum(t["blur_mean"] ** 2 - cal.lens.floor_px**2, 0))
    raw = np.diff(c) / (c[:-1].to_numpy() + cal.lens.focus_offset_px)  # against the previous frame
    np.testing.assert_allclose(t["looming_raw"][1:], raw, rtol=1e-6, equal_nan=True)  # the CSV keeps 9 digits


def test_calibration_clashes_and_missing_ranges_are_errors(lists, calibrated, tmp_path, capsys):
    tmp, _, test_csv = lists
    assert cli.main(["loom", str(test_csv), "--speed", "2", "--r-min", "30", "--calibration", str(calibrated),
                     "--psf", "disc", "--out", str(tmp_path)]) == 1
    assert "--psf" in capsys.readouterr().err
    lst = tmp_path / "f.txt"
    lst.write_text(pd.read_csv(test_csv)["frame"].iloc[0] + "\n")
    assert cli.main(["calibrate", str(lst), "--out", str(tmp_path / "x.json")]) == 1
    assert "range_mm" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "blurlib-calibration", "version": 0}')
    assert cli.main(["range", str(test_csv), "--calibration", str(bad)]) == 1
