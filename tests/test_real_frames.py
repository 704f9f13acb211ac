"""The estimator on the real fixed-focus approach (fpd-xp005 rep 1, img1, ../shared copy).

Asserts only what was measured to hold with margin on img1, img2 and img3 (see
scripts/real_frames_report.py): one finite row per frame, and the focus crossing, read with
the window *median* (the window mean on the far side is dominated by a few coarse-level
outlier blocks near focus and does not follow the defocus; see notebooks/07_real_camera).
"""

import numpy as np
import pytest
from scipy.stats import spearmanr

from blurlib.datasets import fpd_xp005_root, load_fpd_xp005
from blurlib.experiment import sequence_blur

try:
    fpd_xp005_root()
    HAVE = True
except FileNotFoundError:
    HAVE = False

pytestmark = pytest.mark.skipif(not HAVE, reason="fpd-xp005 frames not present")

R_FOCUS_MM = 56.0


@pytest.fixture(scope="module")
def img1():
    seq = load_fpd_xp005(frame=1)
    df = sequence_blur(seq, window=0.5, progress=False)
    df["z_mm"] = np.asarray(seq.z_mm, float)
    return seq, df


def _around(df, z, col="blur_median", half=2):
    m = (df["z_mm"] >= z - half) & (df["z_mm"] <= z + half)
    return float(np.nanmedian(df.loc[m, col]))


def test_one_row_per_frame_finite(img1):
    seq, df = img1
    assert len(df) == len(seq.frames) == 116
    assert np.array_equal(df["frame"], np.arange(len(df)))
    assert np.allclose(df["range_mm"], df["z_mm"] + 106.1)
    # measured: every usable frame has a finite mean and > 80 valid blocks of 169
    assert np.isfinite(df["blur_mean"]).mean() >= 0.95
    assert (df["n_valid_blocks"] >= 20).mean() >= 0.95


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
    # measured rho 0.95-0.96 (window 0.5) on img1-img3; the mean gives about 0 (not asserted)
    assert spearmanr(df["blur_median"][far], d).statistic > 0.8
