"""The texture model over a window, tracked (blurlib/estimate/texture_window.py; docs/lines_and_texture.md,
"Tracking a texture's blur").

Properties: one frame of a Gaussian-blurred power-law texture reads its blur at 1-12 px (the
finest level's reading under a large blur, where its energies are little more than the
noise's, is not trusted); a disc-blurred approach that folds one frame's reading is followed
in order by the tracker; a flat frame gives NaN with a reason and the tracker keeps its
blur; bad arguments are errors naming them; ``track_texture`` is the tracker frame by frame;
the textured approach carries the tracked setting.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from blurlib import TextureTracker, track_texture, window_texture
from blurlib.estimate import DISC
from blurlib.estimate.models import _disc_radius
from blurlib.estimate.texture import power_law_texture

SIZE = 384


def _frame(texture: np.ndarray, rng) -> np.ndarray:
    """An 8-bit frame of a texture: 30 grey levels of std, sensor noise std 1."""
    img = 128.0 + 30.0 * texture / texture.std() + rng.normal(0.0, 1.0, texture.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("beta", [1.5, 2.0, 2.5])
def test_one_frame_of_a_gaussian_blurred_texture_reads_its_blur(beta):
    rng = np.random.default_rng(11)
    for sigma in (1.0, 2.0, 4.0, 8.0, 12.0):
        r = window_texture(_frame(power_law_texture(beta, sigma, (SIZE, SIZE), seed=11), rng), 0.5)
        assert r.reason == "" and math.isfinite(r.eps)
        # measured 0.78-1.12 over these slopes, blurs and two seeds; at 12 px the finest
        # level alone (its energies little above the noise's) read 0.35
        assert 0.75 < r.sigma / sigma < 1.33, (beta, sigma, r)
        assert math.isclose(sum(r.weights), 1.0)


def test_the_tracker_follows_a_disc_blur_that_folds_one_frames_reading():
    # a power-law texture of slope 1.5 under a growing disc, 2 -> 12 px in 6 % steps: read
    # frame by frame, the finest level's fold takes the reading to 0.1-0.3 of the truth past
    # 8 px; tracked, each frame's levels are those matched to the last blur, and the blur
    # keeps growing with the truth
    rng = np.random.default_rng(11)
    sigmas = 2.0 * 1.06 ** np.arange(32)
    tr = TextureTracker(0.5)
    tracked, single = [], []
    for s in sigmas:
        img = _frame(power_law_texture(1.5, _disc_radius(s), (SIZE, SIZE), psf=DISC, seed=11), rng)
        tracked.append(tr.update(img).sigma)
        single.append(window_texture(img, 0.5).sigma)
    tracked, single = np.array(tracked), np.array(single)
    assert np.all(np.isfinite(tracked)) and tr.n_frames == sigmas.size
    assert spearmanr(tracked, sigmas).statistic > 0.98  # measured 0.988
    assert np.min(tracked / sigmas) > 0.5  # measured 0.54 (12 px); 1.07 at the start
    assert np.nanmin(single / sigmas) < 0.3  # measured 0.12: the fold the tracker avoids
    # the first frame is read alone; the others carry the levels' change
    assert math.isfinite(tr.last.change) and abs(tr.last.change) < 0.2


def test_a_flat_frame_is_nan_with_a_reason_and_the_tracker_keeps_its_blur():
    rng = np.random.default_rng(3)
    tex = power_law_texture(2.0, 2.0, (SIZE, SIZE), seed=3)
    flat = np.full((SIZE, SIZE), 128, np.uint8)
    r = window_texture(flat, 0.5)
    assert math.isnan(r.sigma) and "noise floor" in r.reason
    tr = TextureTracker(0.5)
    first = tr.update(_frame(tex, rng))
    assert math.isfinite(first.sigma) and math.isnan(first.change)
    blank = tr.update(flat)
    assert math.isnan(blank.sigma) and blank.reason and tr.prior == first.sigma
    again = tr.update(_frame(tex, rng))  # compared with the last frame that had levels
    assert math.isfinite(again.sigma) and abs(again.sigma / first.sigma - 1.0) < 0.1
    tr.reset()
    assert tr.n_frames == 0 and tr.last is None and math.isnan(tr.prior)


def test_bad_arguments_are_errors_naming_them():
    img = np.zeros((64, 64), np.uint8)
    with pytest.raises(ValueError, match="prior"):
        window_texture(img, prior=-1.0)
    with pytest.raises(ValueError, match="prior"):
        TextureTracker(prior=math.nan)
    with pytest.raises(TypeError, match="prior"):
        window_texture(img, prior="2 px")
    with pytest.raises(TypeError, match="prior"):
        window_texture(img, prior=True)
    with pytest.raises(ValueError, match="psf"):
        TextureTracker(psf="cone")
    with pytest.raises(ValueError, match="window"):
        window_texture(img, (0, 0, 100, 10))
    with pytest.raises(ValueError, match="block"):
        window_texture(img, block=0)
    with pytest.raises(TypeError, match="block"):
        window_texture(img, block=16.0)


def test_track_texture_is_the_tracker_frame_by_frame():
    rng = np.random.default_rng(5)
    frames = [_frame(power_law_texture(2.0, s, (256, 256), seed=5), rng) for s in (1.5, 1.6, 1.7)]
    df = track_texture(frames, 0.5, prior=1.4)
    tr = TextureTracker(0.5, prior=1.4)
    rows = [tr.update(f) for f in frames]
    assert list(df.columns) == ["frame", "blur", "change", "eps", "reference", "reason"]
    assert np.array_equal(df["blur"].to_numpy(), np.array([r.sigma for r in rows]))
    # with a prior, the first frame is read about it, alone
    assert math.isnan(df["change"].iloc[0]) and np.all(np.isfinite(df["change"].iloc[1:]))
    assert np.all(np.diff(df["blur"]) > 0)
