"""The texture model over a window, tracked (blurlib/estimate/texture/window.py; docs/lines_and_texture.md,
"Tracking a texture's blur").

Properties: one frame of a Gaussian-blurred power-law texture reads its blur at 1-12 px (the
finest level's reading under a large blur, where its energies are little more than the
noise's, is not trusted); growing blurs (a disc that folds one frame's reading, and a
Gaussian) are followed in order by the tracker; a sharp, flat or clipped window and a frame
without levels give NaN with a reason, and the tracker keeps its blur; a frame sharing no
level with the last is read alone; the window holds mean_blur's blocks; bad arguments are
errors naming them, when the tracker is made; ``track_texture`` is the tracker frame by
frame; the noise energy's allowance covers the noise estimate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from blurlib import TextureTracker, track_texture, window_texture
from blurlib.estimate import DISC
from blurlib.estimate.models import _disc_radius
from blurlib.estimate.texture.model import power_law_texture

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
        # measured 0.78-1.12 over these slopes and blurs
        assert 0.75 < r.sigma / sigma < 1.2, (beta, sigma, r)
        assert math.isclose(sum(r.weights), 1.0)


def test_a_noisy_frame_reads_its_blur_with_the_noise_in_the_precision():
    # 20 grey levels of texture under noise std 2-8: the fine scales of a large blur hold
    # little more than the noise's energy. Measured 0.69-1.26; with NOISE_ENERGY_ERROR = 0
    # one of these frames read 0.07 of its 16 px and another none
    for noise in (2.0, 4.0, 8.0):
        for beta in (1.5, 2.5):
            rng = np.random.default_rng(11)
            for sigma in (4.0, 8.0, 12.0, 16.0):
                tex = power_law_texture(beta, sigma, (SIZE, SIZE), seed=11)
                img = np.clip(np.round(128 + 20 * tex / tex.std() + rng.normal(0, noise, tex.shape)), 0, 255)
                r = window_texture(img.astype(np.uint8), 0.5)
                assert 0.6 < r.sigma / sigma < 1.35, (noise, beta, sigma, r)


@pytest.mark.parametrize("psf,beta", [("disc", 1.5), ("disc", 2.0), ("disc", 2.5), ("gaussian", 2.0)])
def test_the_tracker_follows_a_growing_blur_in_order(psf, beta):
    # a power-law texture under a growing blur, 2 -> 12 px in 6 % steps (an approach): read
    # frame by frame, the slope-1.5 texture's finest level folds under the disc and takes
    # the reading to 0.1-0.3 of the truth past 8 px; tracked, each frame's levels are those
    # matched to the last blur, and the blur keeps growing with the truth
    rng = np.random.default_rng(11)
    sigmas = 2.0 * 1.06 ** np.arange(32)
    tr = TextureTracker(0.5)
    tracked, single = [], []
    for s in sigmas:
        if psf == "disc":
            tex = power_law_texture(beta, _disc_radius(s), (SIZE, SIZE), psf=DISC, seed=11)
        else:
            tex = power_law_texture(beta, s, (SIZE, SIZE), seed=11)
        img = _frame(tex, rng)
        tracked.append(tr.update(img).sigma)
        single.append(window_texture(img, 0.5).sigma)
    tracked, single = np.array(tracked), np.array(single)
    ratio = tracked / sigmas
    assert np.all(np.isfinite(tracked)) and tr.n_frames == sigmas.size
    assert spearmanr(tracked, sigmas).statistic > 0.98, ratio
    assert 0.5 < ratio.min() and ratio.max() < 1.4, ratio
    # the first frame is read alone; the others carry the levels' change
    assert math.isfinite(tr.last.change) and abs(tr.last.change) < 0.2
    if (psf, beta) == ("disc", 1.5):
        assert np.nanmin(single / sigmas) < 0.3  # the fold the tracker avoids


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


def test_a_sharp_or_flat_or_clipped_window_is_nan_with_its_reason():
    sharp = power_law_texture(2.0, 0.0, (256, 256), seed=1)
    img = np.clip(np.round(128 + 30 * sharp / sharp.std()), 0, 255).astype(np.uint8)
    for window in (0.5, 1.0):  # the coarse levels' floors (about 4 px) are not a reading
        r = window_texture(img, window)
        assert math.isnan(r.sigma) and ("below level 0" in r.reason or "precisely enough" in r.reason), r
    # a noisy frame's finer levels drowned in the noise do not make it "sharper than the levels"
    rng = np.random.default_rng(0)
    for sigma in (2.0, 4.0, 16.0):
        tex = power_law_texture(2.0, sigma, (SIZE, SIZE), seed=1)
        noisy = np.clip(np.round(128 + 5 * tex / tex.std() + rng.normal(0, 8, tex.shape)), 0, 255)
        r = window_texture(noisy.astype(np.uint8), 0.5)
        assert "sharper" not in r.reason and (math.isnan(r.sigma) or 0.6 < r.sigma / sigma < 1.35), (sigma, r)
    r = window_texture(np.full((256, 256), 0.5), 0.5)  # a noiseless flat float image
    assert math.isnan(r.sigma) and "noise floor" in r.reason
    rng = np.random.default_rng(2)
    tex = power_law_texture(2.0, 3.0, (256, 256), seed=2)
    clipped = np.clip(np.round(128 + 30 * tex / tex.std() + rng.normal(0, 1, tex.shape)), 0, 255).astype(np.uint8)
    clipped[::8, ::8] = 255  # a clipped pixel in every 16 px block
    r = window_texture(clipped, 0.5)
    assert math.isnan(r.sigma) and "clipped" in r.reason


def test_the_window_holds_the_blocks_mean_blur_counts():
    from blurlib import blur_map

    img = np.random.default_rng(0).integers(0, 255, (200, 328)).astype(np.uint8)
    bm = blur_map(img)
    for window in (None, 0.5, 0.3, 1.0, (10, 20, 150, 130), (0, 0, 328, 200), (40, 40, 56, 56)):
        assert window_texture(img, window).n_blocks == int(bm.block_mask(window).sum()), window


def test_the_tracker_checks_its_settings_when_made_and_resets_to_its_prior():
    with pytest.raises(ValueError, match="window"):
        TextureTracker(window=1.5)
    with pytest.raises(TypeError, match="window"):
        TextureTracker(window="centre")
    with pytest.raises(ValueError, match="block"):
        TextureTracker(block=0)
    tr = TextureTracker(0.5, prior=2.0)
    rng = np.random.default_rng(4)
    tr.update(_frame(power_law_texture(2.0, 2.0, (256, 256), seed=4), rng))
    assert tr.n_frames == 1 and tr.prior != 2.0
    tr.reset()
    assert tr.prior == 2.0 and tr.n_frames == 0 and tr.last is None


def test_a_frame_sharing_no_level_with_the_last_is_read_alone(monkeypatch):
    from blurlib.estimate.texture import window as tw

    def reading(levels, eps):  # a window_texture result with these level readings
        levels, eps = np.array(levels, float), np.array(eps, float)
        ok = np.isfinite(levels)
        sigma = float(np.exp(np.mean(np.log(levels[ok]))))
        return tw.WindowTexture(sigma, 0.1, sigma, math.nan, tuple(levels), tuple(eps), tuple(ok / ok.sum()),
                                (1.5, 3.0, 6.0, 12.0), 4)

    frames = iter([reading([2.0, 2.2, np.nan, np.nan], [0.1, 0.1, np.inf, np.inf]),
                   reading([2.1, 2.4, np.nan, np.nan], [0.1, 0.1, np.inf, np.inf]),
                   reading([np.nan, np.nan, 9.0, np.nan], [np.inf, np.inf, 0.2, np.inf])])
    monkeypatch.setattr(tw, "window_texture", lambda *a, **k: next(frames))
    tr = tw.TextureTracker(0.5)
    first = tr.update(None)
    second = tr.update(None)
    third = tr.update(None)
    assert math.isnan(first.change) and math.isfinite(second.change) and second.sigma > first.sigma
    # no level of the third frame read the second: its own reading, not a lost step
    assert math.isnan(third.change) and math.isclose(third.sigma, 9.0) and tr.prior == third.sigma


def test_the_noise_energy_error_covers_the_noise_estimate_on_blurred_textures():
    # NOISE_ENERGY_ERROR is how far the square of the estimated noise std may be off where
    # it matters (blurred texture): measured 0.85-0.99 of the true std (quantisation
    # included) on 8-bit power-law textures blurred 2-12 px with noise std 0.5-4
    from blurlib.estimate.texture import window as tw
    from blurlib.estimate.frame import _prepare, prepare_frame
    from blurlib.estimate.settings import EstimatorSettings

    rng = np.random.default_rng(3)
    for sigma in (2.0, 8.0):
        for noise in (0.5, 1.0, 4.0):
            tex = power_law_texture(2.0, sigma, (256, 256), seed=3)
            img = np.clip(np.round(128 + 30 * tex / tex.std() + rng.normal(0, noise, tex.shape)), 0, 255)
            est = _prepare(prepare_frame(img.astype(np.uint8)), EstimatorSettings()).noise * 255
            energy = (est / math.sqrt(noise**2 + 1 / 12)) ** 2
            assert abs(energy - 1.0) <= tw.NOISE_ENERGY_ERROR, (sigma, noise, energy)
