"""The texture model (blurlib/estimate/texture/model.py, docs/lines_and_texture.md "The texture model").

Properties: power-law random textures of several spectral slopes read within a tolerance at
several blurs; disc-blurred ones read with the Gaussian model keep growing past 4 px (the
finest level's fold veto); a step edge and a thin line fit the same energy form; the measured table hardly
depends on the slope; the step model's blocks are untouched; a flat image stays NaN with a
reason; a bad ``texture=`` is a TypeError naming it; a window equals the whole map's stats.
"""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np
import pytest
from scipy.special import erf

from blurlib import blur_map, mean_blur
from blurlib.simulate.patterns import random_phase_texture
from blurlib.io.datasets import load_fpd_xp005
from blurlib.estimate import GAUSSIAN, BlockModel, BlockStatus
from blurlib.estimate.texture import model as tx

LEVELS = tx.default_levels(GAUSSIAN)


def _q_of_image(img: np.ndarray) -> float:
    """The texture model's ratio q of a whole noiseless image at the finest level."""
    scl, d = LEVELS[0]
    n = img.shape[0] // 16
    sums, _ = tx._block_energies(img.astype(np.float32), scl, 1, 16, (0, n, 0, img.shape[1] // 16))
    return float(tx._q(sums.sum(axis=1)[:, None])[0])


def test_continuous_ratio_does_not_depend_on_the_slope():
    # E(t) = C (s + t^2)^-gamma for any C, gamma gives the same q: the model's premise
    ts = (1.0, 2.0, 4.0)
    for sigma in (0.5, 1.0, 3.0):
        s = sigma * sigma
        for gamma, c in ((0.5, 1.0), (1.25, 7.0), (1.5, 0.01)):
            e = [c * (s + t * t) ** -gamma for t in ts]
            q = math.log(e[0] / e[1]) / math.log(e[1] / e[2])
            assert q == pytest.approx(float(tx.energy_ratio(sigma, ts)), rel=1e-12)
    q = tx.energy_ratio(np.array([0.0, 1e6]), ts)
    assert q[0] == pytest.approx(1.0) and q[1] == pytest.approx(0.25, rel=1e-3)


def test_measured_table_hardly_depends_on_the_slope():
    tab = tx.texture_tables(GAUSSIAN, LEVELS)[0]
    dep = tab.beta_dependence()
    sel = (tab.sigma >= 0.5) & (tab.sigma <= 6.0)
    assert np.all(np.abs(dep[:, sel] - 1.0) < 0.05), dep[:, sel]
    # and it is close to the continuous formula (sampling and pixel area aside)
    assert np.allclose(tab.q[sel], tx.energy_ratio(tab.sigma[sel], tab.scales), atol=0.02)


@pytest.mark.parametrize("beta", [1.0, 2.0, 3.0])
def test_power_law_textures_read_their_blur(beta):
    for sigma in (1.0, 2.0, 4.0):
        img = random_phase_texture(beta, sigma, (320, 320), seed=7)
        bm = blur_map(img, texture=True)
        tex = bm.model == BlockModel.TEXTURE
        assert tex.sum() >= 10, (beta, sigma, bm.reasons())
        assert np.all(bm.status[tex] == BlockStatus.VALID)
        assert np.median(bm.sigma[tex]) == pytest.approx(sigma, rel=0.15), (beta, sigma)


@pytest.mark.parametrize("sigma", [1.0, 2.5])
def test_a_step_and_a_thin_line_fit_the_same_form(sigma):
    tab = tx.texture_tables(GAUSSIAN, LEVELS)[0]
    y, x = np.mgrid[0:192, 0:192].astype(float)
    d = (x - 95.3) * math.cos(0.4) + (y - 96.0) * math.sin(0.4)
    step = 0.5 * (1.0 + erf(d / (math.sqrt(2.0) * sigma)))
    line = np.exp(-d * d / (2.0 * sigma * sigma))  # a line far thinner than the blur
    for img in (step, line):
        est = tab.invert(np.array([_q_of_image(img)]))[0][0]
        assert est == pytest.approx(sigma, rel=0.08)


def test_step_model_blocks_are_untouched():
    img = random_phase_texture(2.0, 2.0, (256, 256), seed=3)
    off, on = blur_map(img), blur_map(img, texture=True)
    v = off.valid
    assert v.any() and np.array_equal(off.sigma[v], on.sigma[v])
    assert np.all(on.model[v] == off.model[v])
    assert np.all(np.isin(off.status[on.model == BlockModel.TEXTURE],
                          [int(s) for s in tx.APPLIES_TO]))


def test_flat_image_is_nan_with_a_reason():
    rng = np.random.default_rng(0)
    img = np.clip(np.round(120 + rng.normal(0, 1.0, (128, 128))), 0, 255).astype(np.uint8)
    bm = blur_map(img, texture=True)
    assert not bm.valid.any()
    assert np.all(bm.model == BlockModel.NONE)
    assert set(bm.reasons()) <= {"NO_EDGE", "AMBIGUOUS", "UNSTABLE"}


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_bad_texture_argument_is_a_type_error(bad):
    img = random_phase_texture(2.0, 1.0, (64, 64), seed=0)
    with pytest.raises(TypeError, match="texture"):
        blur_map(img, texture=bad)
    with pytest.raises(TypeError, match="texture"):
        mean_blur(img, texture=bad)


def test_mean_blur_window_equals_the_whole_map_with_texture():
    seq = load_fpd_xp005()
    real = np.asarray(seq.frames[len(seq.frames) // 2])
    n_tex = 0
    for img in (random_phase_texture(1.5, 2.0, (333, 517), seed=4), real):
        H, W = img.shape[:2]
        whole = blur_map(img, texture=True)
        n_tex += int((whole.model == BlockModel.TEXTURE).sum())
        for window in (None, 0.2, (0, 0, 160, 160), (W - 100, H - 90, W, H), (5, 7, W // 3, H - 3),
                       (W - 17, 3, W, 20)):
            st = whole.stats(window)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                got = mean_blur(img, window, texture=True)
            assert got == st.mean or (np.isnan(got) and np.isnan(st.mean)), (window, got, st.mean)
    assert n_tex > 0


def test_disc_blurred_textures_read_with_the_disc_tables():
    # the tables of a tabulated model are measured with its PSF: a disc-blurred power-law
    # texture read with psf="disc" gives the disc's moment-matched sigma
    from blurlib.estimate import DISC
    from blurlib.estimate.models import _disc_radius

    rng = np.random.default_rng(0)
    for sigma in (1.0, 2.0):
        t = tx.power_law_texture(2.0, _disc_radius(sigma), (320, 320), psf=DISC, seed=5)
        img = np.clip(np.round(125 + 30 * t / t.std() + rng.normal(0, 1, t.shape)), 0, 255).astype(np.uint8)
        bm = blur_map(img, texture=True, psf="disc")
        tex = bm.model == BlockModel.TEXTURE
        assert tex.sum() >= 10
        assert np.median(bm.sigma[tex]) == pytest.approx(sigma, rel=0.15)


@pytest.mark.parametrize("beta", [1.5, 2.0, 2.5])
def test_disc_blurred_textures_read_with_the_gaussian_do_not_fold_at_4_px(beta, monkeypatch):
    # under a disc the finest level's scales see the disc's side lobes past about 3 px: its
    # reading stops growing (a fold); its gamma, below the next level's, vetoes it
    # (FOLD_GAMMA_RATIO), and the reading keeps growing with the blur
    from blurlib.estimate import DISC
    from blurlib.estimate.models import _disc_radius

    def readings():
        rng = np.random.default_rng(0)
        out = []
        for sigma in (2.0, 3.0, 4.0, 6.0):
            t = tx.power_law_texture(beta, _disc_radius(sigma), (384, 384), psf=DISC, seed=11)
            img = np.clip(np.round(125 + 30 * t / t.std() + rng.normal(0, 1, t.shape)), 0, 255).astype(np.uint8)
            bm = blur_map(img, texture=True)
            tex = (bm.model == BlockModel.TEXTURE) & bm.valid
            assert tex.sum() >= 10, sigma
            out.append(float(np.median(bm.sigma[tex])))
        return np.array(out)

    got = readings()
    assert np.all(np.diff(got) > 0), got
    assert got[-1] >= 0.8 * 6.0, got
    monkeypatch.setattr(tx, "FOLD_GAMMA_RATIO", 0.0)
    assert readings()[-1] < 0.7 * 6.0  # the fold the rule removes


def test_numpy_bool_texture_gives_the_whole_maps_window():
    # texture=np.True_ is accepted like True, so the window must get the texture's margin too:
    # a texture beside a checkerboard, a window at their border
    from blurlib.simulate.patterns import checkerboard

    left = random_phase_texture(2.0, 1.5, (240, 160), seed=2)
    board = checkerboard(1.5, 24, (240, 160), seed=2)
    img = np.hstack([left, np.clip(np.round(np.asarray(board, float)), 0, 255).astype(left.dtype)])
    window = (144, 80, 176, 160)
    whole = blur_map(img, texture=np.True_).stats(window).mean
    got = mean_blur(img, window, texture=np.True_)
    assert got == whole or (np.isnan(got) and np.isnan(whole))
    assert got == mean_blur(img, window, texture=True)


def test_psf_fit_leaves_texture_blocks_out():
    # the texture model's spread between its levels is not the edge levels' misfit: psf_fit's
    # verdict with texture=True is the one without it (the edge blocks are untouched)
    from blurlib import psf_fit

    img = random_phase_texture(2.0, 2.0, (192, 192), seed=7)
    a, b = psf_fit([img]), psf_fit([img], texture=True)
    assert a.best == b.best and a.n_blocks == b.n_blocks
    for x, y in zip(a.misfit, b.misfit):
        assert x == y or (np.isnan(x) and np.isnan(y)), (a.misfit, b.misfit)


@pytest.mark.slow  # a table rebuild
def test_monitor_with_texture_equals_mean_blur_and_builds_its_tables_when_made():
    from blurlib import LoomingMonitor

    img = random_phase_texture(2.0, 2.0, (240, 320), seed=1)
    tx.texture_tables.cache_clear()  # as in a fresh process (costs one Gaussian build, ~3 s)
    monitor = LoomingMonitor(speed=1.0, r_min=100.0, texture=True)
    before = tx.texture_tables.cache_info()
    assert before.misses >= 1  # built when the monitor was made
    state = monitor.update(img)
    after = tx.texture_tables.cache_info()
    assert after.misses == before.misses  # no table built at the first frame
    assert state.blur == mean_blur(img, texture=True)
    assert state.blur != mean_blur(img)


def test_scene_floor_takes_out_a_quadrature_floor_measured_on_the_other_rows():
    import pandas as pd

    from blurlib.analysis.coverage import scene_floor

    rng = np.random.default_rng(4)
    truths = np.array([0.7, 1.1, 1.6, 2.1, 3.0, 4.0])
    rows = []
    for patch, f in enumerate((0.0, 0.4, 0.9, 1.3)):
        for t in truths:
            est = math.sqrt(t * t + f * f) * (1.0 + rng.normal(0.0, 0.01))
            rows.append({"texture": "t", "psf": "gaussian", "patch": patch, "sigma": t, "truth": t, "est": est})
    # a patch with too few other rows, and a NaN row that is left out
    rows += [{"texture": "t", "psf": "gaussian", "patch": 9, "sigma": t, "truth": t, "est": 2.0 * t}
             for t in truths[:3]]
    rows.append({"texture": "t", "psf": "gaussian", "patch": 0, "sigma": 5.0, "truth": 5.0, "est": np.nan})
    out = scene_floor(pd.DataFrame(rows))
    assert len(out) == 4 * truths.size + 3  # the NaN row is dropped
    for patch, f in enumerate((0.0, 0.4, 0.9, 1.3)):
        g = out[out["patch"] == patch]
        assert np.allclose(g["floor"], f, atol=0.08), (patch, g["floor"].to_numpy())
        assert np.allclose(g["est_corrected"] / g["truth"], 1.0, atol=0.06), (patch, g["est_corrected"].to_numpy())
    assert out[out["patch"] == 9]["floor"].isna().all()
    with pytest.raises(ValueError, match="min_others"):
        scene_floor(pd.DataFrame(rows), min_others=0)


def test_lines_and_texture_together_fill_what_the_line_model_leaves():
    # the line model's map, and where it has no value the texture model's reading of the
    # step-model-only map: every block either of them reads is exactly its own
    from blurlib.simulate.patterns import bar

    tex = random_phase_texture(2.0, 1.5, (256, 256), seed=11)
    thin = bar(2.0, 3.0, (256, 256), theta=0.5, offset=0.2, seed=3)
    for img in (tex, thin, np.clip(tex.astype(float) * 0.5 + thin * 0.5, 0, 255).astype(np.uint8)):
        both = blur_map(img, lines=True, texture=True)
        lines = blur_map(img, lines=True)
        alone = blur_map(img, texture=True)
        kept = lines.valid
        assert np.array_equal(both.sigma[kept], lines.sigma[kept])
        assert np.array_equal(both.model[kept], lines.model[kept])
        filled = both.valid & ~kept
        assert np.all(both.model[filled] == BlockModel.TEXTURE)
        assert np.array_equal(both.sigma[filled], alone.sigma[filled])
        assert np.all(alone.model[filled] == BlockModel.TEXTURE)
        # a block neither reads keeps the line model's reason
        rest = ~both.valid
        assert np.array_equal(both.status[rest], lines.status[rest])
        # and every texture reading of the step-model-only map that the line model leaves is taken
        assert np.array_equal(filled, alone.valid & (alone.model == BlockModel.TEXTURE) & ~kept)
    assert (blur_map(tex, lines=True, texture=True).valid.sum() > blur_map(tex, lines=True).valid.sum())


@pytest.mark.slow  # three approaches rendered and measured: over 5 s
def test_texture_approach_is_reproducible_and_the_texture_model_reads_more_frames():
    import pandas as pd

    from blurlib.analysis.coverage import texture_approach, texture_approach_summary
    from blurlib.plotting import plot_texture_approach

    kw = dict(start_mm=1000.0, stop_mm=700.0, step_mm=50.0, seed=2)
    a = texture_approach("grass", "8mm", **kw)
    b = texture_approach("grass", "8mm", **kw)
    pd.testing.assert_frame_equal(a, b)
    assert len(a) == 7 * 4 and set(a["setting"]) == {"edges", "texture", "texture, disc", "texture, tracked"}
    assert np.all(np.diff(a[a["setting"] == "edges"]["sigma_total_px"]) > 0)  # closer: more blur
    s = texture_approach_summary(a, ma_window=3).set_index("setting")
    assert s.loc["texture", "valid_frames"] == 1.0
    assert s.loc["texture", "valid_frames"] > s.loc["edges", "valid_frames"]
    assert s.loc["texture", "blur_rho"] > 0.9  # the blur grows with the approach
    # (the tracked reading's order over this short stretch, 0.49-0.6 px, is the scene floor's
    # noise: tests/test_texture_window.py tracks a growing blur)
    assert s.loc["texture, tracked", "valid_frames"] == 1.0
    assert np.all(np.isfinite(s[["cue_mae_raw", "cue_mae_ma"]].to_numpy()))
    assert len(texture_approach("grass", "8mm", tracked=False, **kw)) == 7 * 3
    fig, data = plot_texture_approach([a], ma_window=3)
    assert len(data) == len(a) and {"looming_ma", "looming_true"} <= set(data.columns)
    assert np.all(np.isfinite(data["looming_true_blur_ma"]))
    with pytest.raises(ValueError, match="start_mm"):
        texture_approach("grass", "8mm", start_mm=500.0, stop_mm=700.0)
    from blurlib.analysis.coverage import approach_frames

    with pytest.raises(ValueError, match="step_mm"):  # at the call, not at the first frame
        approach_frames("grass", "8mm", step_mm=0.0)
    frames = list(approach_frames("grass", "8mm", **kw))  # what texture_approach measured
    assert [r for r, _ in frames] == list(a[a["setting"] == "edges"]["range_mm"])
    assert [f.sigma_total_px for _, f in frames] == list(a[a["setting"] == "edges"]["sigma_total_px"])


def test_jpeg_stand_in_stores_each_render_as_a_jpeg():
    """coverage.texture_rows(jpeg=Q) measures each render after a JPEG round trip (the
    stand-in for a phone's frames, texture_table.py --jpeg): near-lossless at 100, coarse at
    10, and the patch estimates move with it."""
    from blurlib.analysis import coverage as cov

    img = cov.render_texture(cov.load_texture("camera"), 2.0, "gaussian", seed=0).image
    assert np.abs(cov.jpeg_round_trip(img, 100).astype(int) - img).max() <= 2
    assert np.abs(cov.jpeg_round_trip(img, 10).astype(int) - img).mean() > 1.0
    for bad in (0, 101, 2.5, True):
        with pytest.raises(ValueError, match="jpeg quality must be an integer 1-100"):
            cov.jpeg_round_trip(img, bad)
    kw = dict(names=("camera",), sigmas=(2.0,), psfs=("gaussian",), lines=False, texture=True)
    raw, coarse = cov.texture_rows(**kw), cov.texture_rows(**kw, jpeg=10)
    assert np.array_equal(raw["structured"], coarse["structured"])
    assert not np.allclose(raw["est"], coarse["est"], equal_nan=True)


def test_sharpening_stand_in_makes_blur_read_smaller():
    """coverage.unsharp_mask (a phone's sharpening, texture_table.py --sharpen): amount 0 is
    the identity, more sharpening more fine-scale contrast, and the texture reads less blur."""
    from blurlib.analysis import coverage as cov

    img = cov.render_texture(cov.load_texture("gravel"), 2.0, "gaussian", seed=0).image
    assert np.array_equal(cov.unsharp_mask(img, 0.0, 1.0), img)
    lap = [np.abs(cv2.Laplacian(cov.unsharp_mask(img, a, 1.0).astype(float), cv2.CV_64F)).mean() for a in (0, 0.5, 1)]
    assert lap[0] < lap[1] < lap[2]
    for bad in ((-1.0, 1.0), (1.0, 0.0), (float("nan"), 1.0)):
        with pytest.raises(ValueError, match="sharpen"):
            cov.unsharp_mask(img, *bad)
    # at 1 px blur amount 1 takes 12-13 % (seeds 0 and 3); 2 px, 5 %; 4 px, about 1 %
    kw = dict(names=("gravel",), sigmas=(1.0,), psfs=("gaussian",), lines=False, texture=True)
    raw, sharp = cov.texture_rows(**kw), cov.texture_rows(**kw, sharpen=(1.0, 1.0))
    assert np.nanmedian(sharp["est"]) < 0.95 * np.nanmedian(raw["est"])
