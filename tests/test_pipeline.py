"""End-to-end checks of the synthetic experiment: camera -> estimator -> looming tables."""

import warnings

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

import blurlib
from blurlib.simulate import camera, optics
from blurlib.analysis import experiment, report
from blurlib.io.datasets import load_synthetic

SMALL = experiment.ApproachConfig(lenses=("25mm",), tests=1, stop_mm=900.0, focus_settings=3)


@pytest.mark.parametrize("sigma", [0.7, 1.0, 2.0, 3.0, 4.5, 6.0])
def test_gaussian_render_recovers_sigma(sigma):
    """Issue check: a Gaussian-PSF render of known sigma is recovered within 5 %."""
    cam = optics.paper_camera("25mm")
    fr = camera.render(cam, camera.Checkerboard(square_mm=30.0), 600.0, psf="gaussian",
                       sigma_px=sigma, seed=3)
    est = blurlib.mean_blur(fr.image)
    assert est == pytest.approx(fr.sigma_total_px, rel=0.05)


def test_config_ranges_and_validation():
    assert experiment.PAPER.ranges_mm[0] == 1000.0
    assert experiment.PAPER.ranges_mm[-1] == 200.0
    assert np.allclose(np.diff(experiment.PAPER.ranges_mm), -20.0)
    with pytest.raises(ValueError, match="stop_mm"):
        experiment.ApproachConfig(start_mm=100.0, stop_mm=200.0)
    with pytest.raises(ValueError, match="lenses"):
        experiment.ApproachConfig(lenses=("85mm",))
    assert "50mm" in experiment.PAPER.lenses  # the paper's open question, run by make data
    with pytest.raises(ValueError, match="step_mm"):
        experiment.ApproachConfig(step_mm=0.0)


def test_run_seeds_are_distinct():
    seeds = {experiment.run_seed(experiment.PAPER, lens, t) for lens in optics.LENS_PRESETS for t in (1, 2)}
    assert len(seeds) == 8


@pytest.mark.slow  # make_data
def test_make_data_is_byte_reproducible(tmp_path):
    """Same config, same seed: byte-identical PNGs and identical measured tables."""
    a, b = tmp_path / "a", tmp_path / "b"
    experiment.make_data(a, SMALL, workers=1, verbose=False)
    experiment.make_data(b, SMALL, workers=1, verbose=False)
    fa = sorted((a / "25mm" / "test1").glob("*"))
    assert len(fa) >= 6
    for f in fa:
        assert f.read_bytes() == (b / "25mm" / "test1" / f.name).read_bytes(), f.name
    ra = experiment.summarise(experiment.paper_results(SMALL, a, cache=None, workers=1))
    rb = experiment.summarise(experiment.paper_results(SMALL, b, cache=None, workers=1))
    pd.testing.assert_frame_equal(ra, rb)
    # a different base seed gives different noise
    other = experiment.ApproachConfig(**{**SMALL.__dict__, "seed": SMALL.seed + 1})
    c = tmp_path / "c"
    experiment.make_data(c, other, workers=1, verbose=False)
    f0 = "frame_000.png"
    assert (a / "25mm/test1" / f0).read_bytes() != (c / "25mm/test1" / f0).read_bytes()


@pytest.mark.slow  # make_data
def test_sequence_blur_parallel_equals_serial(tmp_path):
    experiment.make_data(tmp_path, SMALL, workers=1, verbose=False)
    seq = load_synthetic(tmp_path, "25mm", 1)
    s1 = experiment.sequence_blur(seq, workers=1)
    s2 = experiment.sequence_blur(seq, workers=2)
    pd.testing.assert_frame_equal(s1, s2)
    assert list(s1.columns[:3]) == ["frame", "range_mm", "blur_mean"]
    assert len(s1) == len(SMALL.ranges_mm)


def test_sequence_blur_rejects_bad_input():
    with pytest.raises(TypeError, match="sequence"):
        experiment.sequence_blur([np.zeros((32, 32), np.uint8)])
    seq = blurlib.ImageSequence(frames=[np.zeros((32, 32), np.uint8)])
    with pytest.raises(ValueError, match="workers"):
        experiment.sequence_blur(seq, workers=0)


def test_looming_table_treats_invalid_frames_as_dropped():
    n = 20
    rng = np.linspace(1000, 620, n)
    blur = pd.DataFrame({
        "range_mm": rng, "blur_mean": 1000.0 / rng, "n_valid_blocks": 10, "n_window_blocks": 10,
        "n_beyond_range": 0,
    })
    blur.loc[7, "n_valid_blocks"] = 0  # a frame with no valid block
    tab = experiment.looming_table(blur, ma_window=5)
    assert not tab.loc[7, "blur_valid"]
    assert np.isnan(tab.loc[7, "looming_raw"]) and np.isnan(tab.loc[8, "looming_raw"])
    ok = tab["looming_raw"].notna()
    # blur proportional to 1/R: looming equals the true looming exactly where defined
    np.testing.assert_allclose(tab.loc[ok, "looming_raw"], tab.loc[ok, "looming_true"], rtol=1e-12)
    assert np.isfinite(tab.loc[7, "looming_ma"])  # the moving average bridges the gap


def test_generated_25mm_blur_rises_with_approach(synthetic_data):
    """Issue check on the real `make data` sequences (the session's, tests/conftest.py)."""
    res = experiment.paper_results(experiment.PAPER, synthetic_data)
    for test, g in res[res.lens == "25mm"].groupby("test"):
        v = g[g.blur_valid]
        rho = spearmanr(v.blur_mean, 1.0 / v.range_mm).statistic
        assert rho >= 0.95, (test, rho)
        # measured with the camera's own PSF model (disc), the estimator's coarse levels measure
        # the 25 mm lens to 250 mm or nearer (issue 11) and read the rendered blur
        assert v.range_mm.min() <= 250.0
        assert (v.blur_mean / v.sigma_true_px - 1).abs().median() < 0.05  # measured 0.4 %


def test_looming_table_and_paper_results_reject_bad_input():
    with pytest.raises(TypeError, match="blur must be a pandas DataFrame"):
        experiment.looming_table([1.0, 2.0])
    with pytest.raises(ValueError, match="missing the columns"):
        experiment.looming_table(pd.DataFrame({"range_mm": [1000.0], "blur_mean": [1.0]}))
    ok = pd.DataFrame({"range_mm": [1000.0, 980.0], "blur_mean": [1.0, 1.1], "n_valid_blocks": [5, 5],
                       "n_window_blocks": [9, 9], "n_beyond_range": [0, 0]})
    with pytest.raises(ValueError, match="min_valid_blocks"):
        experiment.looming_table(ok, min_valid_blocks=0)
    with pytest.raises(ValueError, match="max_beyond_fraction"):
        experiment.looming_table(ok, max_beyond_fraction=1.5)
    with pytest.raises(TypeError, match="config must be an ApproachConfig"):
        experiment.paper_results({"lenses": ("25mm",)})


def test_sequence_blur_checks_window_before_processing():
    seq = blurlib.ImageSequence(frames=[np.zeros((64, 64), np.uint8)] * 3)
    with pytest.raises(ValueError, match="window"):
        experiment.sequence_blur(seq, window=(0, 0, 500, 500))
    with pytest.raises(TypeError, match="settings"):
        experiment.sequence_blur(seq, settings=[("block", 8)])


def test_summary_cli_writes_every_looming_form(tmp_path, synthetic_data):
    from blurlib import cli

    assert cli.main(["dev", "summary", "--data", str(synthetic_data), "--figures", str(tmp_path)]) == 0
    summ = pd.read_csv(tmp_path / "summary.csv")
    assert list(summ.columns) == ["estimator", "method", "truth", "lens", "test", "focus_mm", "filter",
                                  "mean_abs_error", "max_abs_error", "mean_error", "min_range_mm",
                                  "max_range_mm", "n_frames"]
    assert set(summ["method"]) == {"paper", "finite_focus", "corrected"}
    assert set(summ["estimator"]) == {"hu2006", "exact"} and set(summ["truth"]) == {"object", "focus"}
    # blurlib's estimator in three forms, the paper's in the paper's form; x truths, lenses, tests, filters
    assert len(summ) == (3 + 1) * 2 * 4 * 2 * 3
    assert set(summ.loc[summ["estimator"] == "hu2006", "method"]) == {"paper"}
    assert set(summ["lens"]) == {"25mm", "8mm", "4.3mm", "50mm"}
    for key, g in summ.groupby(["estimator", "method", "truth"]):  # every lens, test and filter, once
        assert len(g.drop_duplicates(["lens", "test", "filter"])) == len(g) == 24, key
    # the focus-referenced truth starts 20 % inside focus: 800 mm for the paper's approach
    assert summ.loc[summ["truth"] == "focus", "max_range_mm"].max() <= 800.0
    assert summ["mean_abs_error"].notna().all() and (summ["n_frames"] > 0).all()


def test_run_seed_hand_focus_and_summarise_reject_bad_input():
    with pytest.raises(ValueError, match="lens must be one of"):
        experiment.run_seed(experiment.PAPER, "85mm", 1)
    with pytest.raises(ValueError, match="test must be a positive integer"):
        experiment.run_seed(experiment.PAPER, "25mm", 0)
    cam = optics.paper_camera("25mm")
    with pytest.raises(ValueError, match="settings"):
        experiment.hand_focus(cam, camera.Checkerboard(), 1000.0, settings=1)
    with pytest.raises(ValueError, match="near_mm"):
        experiment.hand_focus(cam, camera.Checkerboard(), 1000.0, near_mm=2000.0, far_mm=1000.0)
    with pytest.raises(ValueError, match="jnd must be a relative decrease"):
        experiment.hand_focus(cam, camera.Checkerboard(), 1000.0, jnd=1.5)
    with pytest.raises(TypeError, match="results must be a pandas DataFrame"):
        experiment.summarise([1, 2])
    with pytest.raises(ValueError, match="missing the columns"):
        experiment.summarise(pd.DataFrame({"lens": ["25mm"]}))


@pytest.mark.slow  # make_data
def test_paper_results_measures_with_the_rendering_psf(tmp_path):
    """The experiment measures what its camera makes: frames rendered with a disc are measured
    with the disc model (issue 11, item 4), not the estimator's Gaussian default."""
    # frames 80 mm apart from the hand focus at 1 m: blur of 1-5 px, where the two models differ
    wide = experiment.ApproachConfig(**{**SMALL.__dict__, "step_mm": 80.0, "stop_mm": 600.0})
    assert wide.psf == "disc"
    experiment.make_data(tmp_path, wide, workers=1, verbose=False)
    res = experiment.paper_results(wide, tmp_path, cache=None, workers=1)
    seq = load_synthetic(tmp_path, "25mm", 1)
    disc = experiment.sequence_blur(seq, settings={"psf": "disc"})
    gauss = experiment.sequence_blur(seq, settings={"psf": "gaussian"})  # the sequence's own is the disc
    np.testing.assert_allclose(res["blur_mean"], disc["blur_mean"], rtol=1e-12)
    assert not np.allclose(res["blur_mean"], gauss["blur_mean"], rtol=1e-3)
    with pytest.raises(ValueError, match="rendered with psf"):
        experiment.paper_results(experiment.ApproachConfig(**{**wide.__dict__, "psf": "gaussian"}), tmp_path,
                                 cache=None)


def _focus(lens, seed, **kw):
    cam = optics.paper_camera(lens)
    return experiment.hand_focus(cam, camera.Checkerboard(), 1000.0, seed=seed, **kw)


def test_hand_focus_turns_a_continuous_ring_until_the_blur_stops_visibly_falling():
    f, sweep = _focus("25mm", 11)
    assert list(sweep.columns) == ["focus_mm", "blur_mean", "kept"] and 2 <= len(sweep) <= 25
    kept = sweep[sweep["kept"]]["blur_mean"].to_numpy()
    # each kept turn lowered the returned blur by more than the JND; the focus is the last kept
    assert np.all(kept[1:] < kept[:-1] * (1 - experiment.FOCUS_JND))
    assert f == pytest.approx(sweep[sweep["kept"]]["focus_mm"].iloc[-1])
    assert _focus("25mm", 11)[0] == f  # seeded: the same hand twice
    assert _focus("25mm", 12)[0] != f  # another test, another hand
    # a long lens is focused near the target; its blur there is within a JND-ish of the floor
    assert abs(1 / f - 1 / 1000.0) < 0.15 * abs(1 / 600.0 - 1 / 2500.0)
    assert len(_focus("25mm", 11, settings=3)[1]) == 3  # at most `settings` readings


def test_a_short_lens_is_left_visibly_off_focus_by_some_hand():
    # the 4.3 mm lens's blur barely changes with focus (its floor hides the defocus), so the
    # operator stops where turns no longer show: over a few hands, the focus spreads far wider
    # than the 25 mm lens's (in 1/s_f, the ring's scale)
    spread = {lens: np.ptp([1 / _focus(lens, s)[0] for s in range(20, 26)]) for lens in ("25mm", "4.3mm")}
    assert spread["4.3mm"] > 3 * spread["25mm"]
