"""The estimator on the real fixed-focus approach (fpd-xp005 rep 1).

The frames are the repository's sample (img1 at even Z, img2 at odd Z), or the fuller copy
``BLURLIB_FPD_XP005`` points to (img1-img3 at every Z). The targets, on each frame folder,
with one fixed set of settings (the library defaults, window 0.5): Spearman rho between the window's mean blur and the defocus
|1/R - 1/R_f| of at least 0.95 on the near side and on the far side. Before the estimator
recognised thin lines (an opposite edge within reach of the coarse scale), the far side read
about 0.0-0.07: the grid's 3-4 px dark lines gave large-blur outliers near focus.
"""

import numpy as np
import pytest

import blurlib
from scipy.stats import spearmanr

from blurlib.io.datasets import fpd_xp005_frames, load_fpd_xp005
from blurlib.analysis.experiment import sequence_blur

FRAMES = fpd_xp005_frames()  # [1, 2] for the sample, [1, 2, 3] for the full set

R_FOCUS_MM = 56.0
#: every test measures a real frame folder whole (over 5 s each)
pytestmark = pytest.mark.slow


def _measure(frame):
    seq = load_fpd_xp005(frame=frame)
    df = sequence_blur(seq, window=0.5, progress=False, workers=2)
    df["z_mm"] = np.asarray(seq.z_mm, float)
    return seq, df


@pytest.fixture(scope="module")
def img1():
    return _measure(1)


@pytest.fixture(scope="module", params=FRAMES, ids=[f"img{n}" for n in FRAMES])
def each_frame(request):
    return _measure(request.param)


def _around(df, z, col="blur_median", half=2):
    m = (df["z_mm"] >= z - half) & (df["z_mm"] <= z + half)
    return float(np.nanmedian(df.loc[m, col]))


def test_one_row_per_frame_finite(img1):
    seq, df = img1
    assert len(df) == len(seq.frames) >= 58
    assert np.array_equal(df["frame"], np.arange(len(df)))
    assert np.allclose(df["range_mm"], df["z_mm"] + 106.1)
    # measured: every usable frame has a finite mean and at least 13 valid blocks of 169
    assert np.isfinite(df["blur_mean"]).all()
    assert (df["n_valid_blocks"] >= 10).all()


def test_thin_lines_are_ambiguous_not_large_blur(img1):
    """Near focus the grid lines must not read as large blur (they did, up to 28 blocks)."""
    seq, _ = img1
    z = list(seq.z_mm)
    for Z in (-30, -50, -60):  # even Z: in the sample's img1
        bm = blurlib.blur_map(seq.frames[z.index(Z)])
        m = bm.block_mask(0.5)
        assert np.nanmax(bm.sigma[m & bm.valid]) < 2.0, Z  # measured at most 1.3 px
        assert (bm.status[m] == blurlib.BlockStatus.AMBIGUOUS).sum() > 50, Z  # measured 90-122


@pytest.mark.parametrize("side, zlim", [("near", (-95, -52)), ("far", (-48, 20))])
def test_blur_follows_defocus_on_both_sides(each_frame, side, zlim):
    _, df = each_frame
    sel = (df["z_mm"] >= zlim[0]) & (df["z_mm"] <= zlim[1])
    d = np.abs(1 / df["range_mm"][sel] - 1 / R_FOCUS_MM)
    # measured rho (mean): near 0.999-1.000, far 0.994-0.995 on img1-img3 of the full set
    assert spearmanr(df["blur_mean"][sel], d).statistic >= 0.95


def test_focus_crossing_in_median_blur(img1):
    _, df = img1
    at_focus = _around(df, -50)  # measured about 1.3 px
    assert _around(df, 19) > at_focus + 0.15  # far end, measured about 1.6 px
    assert _around(df, -90) > 3 * at_focus  # near end, measured about 8 px


def test_near_side_blur_grows_with_defocus(img1):
    _, df = img1
    near = (df["z_mm"] <= -52) & (df["z_mm"] >= -95)
    d = np.abs(1 / df["range_mm"][near] - 1 / R_FOCUS_MM)
    # measured rho 0.978 (mean) and 0.996 (median) on img1; 0.976-0.998 on img2/img3
    assert spearmanr(df["blur_mean"][near], d).statistic > 0.9
    assert spearmanr(df["blur_median"][near], d).statistic > 0.9


def test_far_side_median_follows_defocus(img1):
    _, df = img1
    far = (df["z_mm"] >= -48) & (df["z_mm"] <= 20)
    d = np.abs(1 / df["range_mm"][far] - 1 / R_FOCUS_MM)
    # measured rho 0.966-0.979 (window 0.5) on img1-img3 (0.95-0.96 before thin lines)
    assert spearmanr(df["blur_median"][far], d).statistic > 0.8


@pytest.fixture(scope="module")
def img2():
    return _measure(2)


def test_range_from_blur_calibrated_on_one_set_tested_on_another(img1, img2):
    """Issue 11: calibrate on img1 at even Z, test on img2 at odd Z, near side, floor in quadrature.

    Measured (window 0.5, window median, library defaults, estimator of d0ef910): median
    |relative range error| 1.3 %, 90th percentile 2.8 % (scripts/real_frames_report.py prints
    them); the straight line on the same split 1.6 % and 3.8 %.
    """
    import pandas as pd

    from blurlib.analysis import calibrate

    both = pd.concat([img1[1].assign(sequence="img1"), img2[1].assign(sequence="img2")], ignore_index=True)
    near = calibrate.select_side(both, "near", near=(-95.0, -52.0), far=(-48.0, 20.0))
    cal_set = calibrate.frame_set(near, sequence="img1", parity="even")
    test_set = calibrate.frame_set(near, sequence="img2", parity="odd")
    assert len(cal_set) == len(test_set) == 22
    quad, ranges = calibrate.range_from_blur_test(cal_set, test_set, stat="blur_median")
    assert quad.status == "ok" and 40.0 < quad.focus_mm < 70.0 and 0.0 < quad.floor_px < 1.5
    e = ranges["rel_error"].abs()
    assert e.notna().sum() >= 18  # only frames at the floor, next to focus, are not inverted
    assert set(ranges.loc[e.isna(), "reason"]) <= {"at_floor"}
    assert e.median() < 0.02 and e.quantile(0.9) < 0.06
    line = calibrate.fit_blur_vs_inverse_range(cal_set["range_mm"], cal_set["blur_median"])
    e_line = np.abs(line.relative_range_error(test_set["range_mm"], test_set["blur_median"]))
    assert e.quantile(0.9) <= np.nanquantile(e_line, 0.9)  # the quadrature model fits better
