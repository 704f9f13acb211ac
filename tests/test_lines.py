"""The line model (blurlib.estimate.lines.model): bars and gratings get a blur, steps stay steps."""

import numpy as np
import pytest

import blurlib
from blurlib import BlockModel, BlockStatus
from blurlib.estimate.lines import model as L
from blurlib.simulate import patterns
from blurlib.simulate.patterns import bar, checkerboard, grating, step_edge
from scripts import studies


def _valid(bm, model):
    return bm.sigma[bm.valid & (bm.model == model)]


@pytest.mark.parametrize("sigma, width, theta", [(1.0, 4.0, 0.3), (2.0, 6.0, 1.1), (0.5, 3.0, 2.0)])
def test_bar_gets_a_line_estimate(sigma, width, theta):
    img = bar(sigma, width, (160, 160), theta=theta, offset=0.3, seed=3)
    assert (blurlib.blur_map(img).status != BlockStatus.VALID).all()  # default: no line model
    bm = blurlib.blur_map(img, lines=True)
    v = _valid(bm, BlockModel.LINE)
    assert v.size >= 5
    # measured: median within 2.5 % on these three
    assert abs(np.median(v) / sigma - 1) < 0.10
    assert set(np.unique(bm.model[bm.valid])) == {BlockModel.LINE}


@pytest.mark.parametrize("sigma, width", [(0.5, 8.0), (1.0, 8.0)])
def test_grating_gets_a_grating_estimate(sigma, width):
    bm = blurlib.blur_map(grating(sigma, width, (160, 160), theta=0.2, seed=4), lines=True)
    v = _valid(bm, BlockModel.GRATING)
    assert v.size >= 0.5 * bm.sigma.size
    assert abs(np.median(v) / sigma - 1) < 0.10  # measured 0.6 % and 3.9 %


@pytest.mark.parametrize("sigma", [0.1, 0.2, 0.6, 2.0])
def test_step_edge_stays_step_and_unchanged(sigma):
    # the line model (and its finer level) leaves a step's blocks exactly as they are, down to
    # blur below the finest default level (where that level weighs fully and says BELOW_RANGE)
    img = step_edge(sigma, (160, 160), theta=0.4, seed=5)
    on, off = blurlib.blur_map(img, lines=True), blurlib.blur_map(img)
    assert on.valid.any() or (off.status == BlockStatus.BELOW_RANGE).any()
    assert set(np.unique(on.model[on.valid])) <= {BlockModel.STEP}
    assert (on.model[~on.valid] == BlockModel.NONE).all()
    np.testing.assert_array_equal(on.sigma, off.sigma)
    np.testing.assert_array_equal(on.status, off.status)


def test_sharp_checkerboard_keeps_its_below_range_blocks_with_the_line_model():
    img = checkerboard(0.3, 24.0, (192, 192), seed=1)
    on, off = blurlib.blur_map(img, lines=True), blurlib.blur_map(img)
    assert (off.status == BlockStatus.BELOW_RANGE).any()
    np.testing.assert_array_equal(on.status, off.status)
    np.testing.assert_array_equal(on.sigma, off.sigma)


def test_finer_level_follows_the_approximate_inversions_presmoothing():
    # inversion="approx" means presmooth 0 (documented): the same map either way
    img = grating(1.0, 4.0, (160, 160), theta=0.3, seed=1)
    a = blurlib.blur_map(img, inversion="approx", lines=True)
    b = blurlib.blur_map(img, inversion="approx", presmooth=0.0, lines=True)
    np.testing.assert_array_equal(a.sigma, b.sigma)
    np.testing.assert_array_equal(a.status, b.status)


@pytest.mark.parametrize("sigma, width, theta", [(1.0, 4.0, 0.7), (0.5, 4.0, 2.2), (1.0, 6.0, 1.4)])
def test_finer_level_reads_gratings_the_default_levels_cannot(sigma, width, theta):
    # half-period 4-6 px under 0.5-1 px of blur: at the finest default level (2, 4) nearly a
    # sinusoid (NaN, or 12 % high); the line model's finer level (1, 2) reads them
    img = grating(sigma, width, (160, 160), theta=theta, offset=0.2, seed=8)
    bm = blurlib.blur_map(img, lines=True)
    assert bm.levels[0] == L.FINE_LEVEL and bm.levels[1:] == blurlib.estimate.DEFAULT_LEVELS
    v = _valid(bm, BlockModel.GRATING)
    assert v.size >= 0.8 * bm.sigma.size
    assert abs(np.median(v) / sigma - 1) < 0.05
    # only the Gaussian's default levels get it: given levels and the disc's stay as they are
    assert blurlib.blur_map(img, lines=True, sigma_a=2.0, sigma_b=4.0).levels == ((2.0, 4.0),)
    assert L.FINE_LEVEL not in blurlib.blur_map(img, lines=True, psf="disc").levels
    assert blurlib.blur_map(img).levels == blurlib.estimate.DEFAULT_LEVELS


def test_grating_finer_than_the_blur_stays_nan_with_a_reason():
    # half-period 4 px at sigma 1.5: the blurred square wave is nearly a sinusoid, whose
    # re-blur ratio no longer depends on the blur; no model may invent a number there
    bm = blurlib.blur_map(grating(1.5, 4.0, (160, 160), theta=0.2, seed=6), lines=True)
    assert not bm.valid.any()
    assert np.isnan(bm.sigma).all()
    reasons = set(bm.reasons())
    assert reasons <= {"AMBIGUOUS", "TOO_FINE"} and "TOO_FINE" in reasons


def test_noiseless_bar_round_trip_through_the_table():
    # the table is built by measuring; on a noiseless bar of a width and phase off its grid,
    # the same measurement must read the blur back
    from blurlib.estimate.derivatives import _kernels

    x = np.arange(400, dtype=float) - 200
    phases = np.array([0.07, 0.31, 0.58, 0.86])  # not the table's; a block sums over phases
    for s, w in ((0.8, 3.3), (1.7, 5.1), (1.4, 2.2), (2.9, 4.5), (2.0, 1.0)):
        prof = np.array([L._bar_profile(x - ph, s, w) for ph in phases])
        num, den, d = L._measure_profiles(prof, (1.0, 2.0, 4.0), 200 + phases - w / 2, _kernels, False)
        est, fine = L.invert_line(num.sum() / den.sum(), d.mean(), (1.0, 2.0, 4.0), L.BAR)
        assert not fine[0]
        assert abs(est[0] / s - 1) < 0.03, (s, w, est)


def test_lines_argument_checked():
    with pytest.raises(TypeError, match="lines"):
        blurlib.blur_map(step_edge(2.0, (64, 64), seed=0), lines="yes")


def test_shipped_disc_line_tables_are_what_the_measurement_makes():
    # the shipped file must be what build-tables measures now (a stale file fails). Not bit for
    # bit: the measurement sums profiles through NumPy and the compiled kernels, whose last bits
    # differ between CPUs (one value of 44 moved by 1.6e-16 on another machine); 1e-9 relative
    # is millions of times that and far below any change of the measurement itself.
    from blurlib.estimate.models import DISC

    profiles = L.model_profiles(DISC)
    for kind in (L.BAR, L.GRATING):
        shipped = L._shipped(DISC, (1.0, 2.0, 4.0), kind)
        assert shipped is not None
        for a, b in zip(shipped, L.build_line_table((1.0, 2.0, 4.0), kind, profiles[kind])):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=0, equal_nan=True)


def test_disc_line_tables_are_shipped_for_every_level_the_disc_uses():
    # psf="disc" runs the half-octave TABULATED_LEVELS: every plane's scales must find a
    # shipped table (else lines=True measures one at first use in every process)
    from blurlib.estimate.derivatives import _pyramid_depth
    from blurlib.estimate.models import DISC
    from blurlib.estimate.scales import _resolve_levels

    _, scales = _resolve_levels(None, None, None, True)
    planes = {tuple(t / 2.0 ** _pyramid_depth(sc) for t in sc) for sc in scales}
    assert len(planes) == 2  # (1, 2, 4) and sqrt(2) times that
    for scl in planes:
        for kind in (L.BAR, L.GRATING):
            assert L._shipped(DISC, scl, kind) is not None, (scl, kind)


def test_disc_table_reads_a_noiseless_disc_bar_or_refuses_at_a_fold():
    # a disc-blurred bar read through the disc's table: back within 3 %, or NaN where the
    # (spacing, ratio) pair fits a wide sharp bar and a thin blurred line alike (a fold)
    from blurlib.estimate.derivatives import _kernels
    from blurlib.estimate.models import DISC

    bar_p, _ = L.model_profiles(DISC)
    x = np.arange(400, dtype=float) - 200
    ph = np.array([0.07, 0.31, 0.58, 0.86])
    read = {}
    for s, w in ((0.5, 8.0), (1.0, 8.0), (1.0, 4.0), (1.7, 3.0), (2.0, 4.0)):
        prof = np.array([bar_p(x - p, s, w) for p in ph])
        num, den, d = L._measure_profiles(prof, (1.0, 2.0, 4.0), 200 + ph - w / 2, _kernels, False)
        est, _ = L.invert_line(num.sum() / den.sum(), d.mean(), (1.0, 2.0, 4.0), L.BAR, bar_p)
        read[(s, w)] = est[0]
        assert np.isnan(est[0]) or abs(est[0] / s - 1) < 0.03, (s, w, est)
    assert np.isfinite(read[(0.5, 8.0)])
    assert np.isnan(read[(2.0, 4.0)])  # the Gaussian-style first crossing would say 1.30


def test_coverage_scores_bars_and_names_its_textures():
    from blurlib.analysis import coverage

    df = coverage.bar_grating_rows((1.0,), (4.0,), repeats=1, kinds=("bar",))
    s = studies.summarise_bars(df)
    assert len(s) == 1 and s["n"].iloc[0] == len(df) > 0
    assert set(df["model"]) <= {"NONE", "LINE", "STEP", "GRATING"}
    assert s["finite"].iloc[0] >= 0.8 and s["err"].iloc[0] < 0.10
    with pytest.raises(FileNotFoundError, match="must be a bundled image"):
        coverage.load_texture("lena")  # neither bundled nor a file
    fr = coverage.render_texture(coverage.load_texture("camera"), 1.0, "disc", seed=0)
    assert fr.image.shape == (256, 256) and fr.psf == "disc"
    assert abs(fr.sigma_total_px - np.sqrt(1.0 + 0.4**2 + 1 / 12)) < 1e-9


def test_disc_line_model_runs_with_psf_disc_and_refuses_disc_side_lobes():
    from blurlib.analysis import coverage

    img = coverage.disc_structure("bar", 0.5, 8.0, (160, 160), theta=0.4, offset=0.2, seed=7)
    bm = blurlib.blur_map(img, psf="disc", lines=True)
    v = _valid(bm, BlockModel.LINE)
    assert v.size >= 5 and abs(np.median(v) / 0.5 - 1) < 0.10  # measured 100 % finite, 8 % err
    # a disc-blurred grating of half-period 8 at sigma 4: its ratio is reached again at the
    # disc's side lobes; it read 72 % low before the fold test, now it must not read at all
    img = coverage.disc_structure("grating", 4.0, 8.0, (160, 160), theta=0.4, seed=8)
    bm = blurlib.blur_map(img, psf="disc", lines=True)
    assert not (bm.valid & (bm.model == BlockModel.GRATING)).any()


def test_bar_solutions_find_the_bar_and_the_disc_fold():
    sig, wid = np.geomspace(0.5, 3.0, 36), np.geomspace(0.5, 10.0, 60)
    d, r = L.bar_reading(1.5, 4.0)
    sols = L.bar_solutions(r, d, sigmas=sig, widths=wid)
    assert len(sols) == 1 and abs(sols[0][0] / 1.5 - 1) < 0.03 and abs(sols[0][1] / 4.0 - 1) < 0.05
    from blurlib.estimate.models import DISC

    bar_p, _ = L.model_profiles(DISC)
    d, r = L.bar_reading(1.7, 3.0, profile=bar_p)
    sols = L.bar_solutions(r, d, profile=bar_p, sigmas=sig, widths=wid)
    assert len(sols) == 2  # a wide sharp bar and the thin blurred line
    assert min(abs(s / 1.7 - 1) for s, _ in sols) < 0.03


def test_grating_bound_and_random_texture_slope():
    from blurlib.analysis import coverage

    g = coverage.grating_bound().set_index(["sigma", "width"])["crb"]
    assert g[(0.5, 4.0)] < 0.01 and g[(1.0, 8.0)] < 0.01
    assert np.isinf(g[(1.0, 3.0)]) and np.isinf(g[(0.5, 2.0)])  # one harmonic below Nyquist
    assert g[(2.0, 4.0)] > 1.0 and g[(3.0, 8.0)] > 0.1
    for beta in (1.5, 2.5):
        img = patterns.random_phase_texture(beta, 0.5, (256, 256), seed=1)
        assert abs(coverage.spectral_slope(img) - beta) < 0.3
