"""PSF models of the estimator: the defocus disc, user kernels, the misfit field, psf_fit.

The disc's inversion tables are built from the analytic disc edge-spread function integrated
over the pixel (blurlib.estimate.models); the images here come from another route, the
camera's optics (blurlib.simulate.patterns.disc_step_edge / disc_checkerboard: a sub-pixel disc
kernel, pixel-area integration), with 130 grey levels, noise std 1 and 8-bit rounding. The
true sigma is the moment-matched sigma, pixel area included. Every random draw is seeded.
See docs/psf-models.md.
"""

import math
import warnings

import numpy as np
import pytest

from blurlib import blur_map, mean_blur
from blurlib.estimate import DISC, GAUSSIAN, PSFFit, PSFModel, psf_fit
from blurlib.estimate import BlockStatus
from blurlib.estimate.models import disc_edge_spread, reblur_ratio
from blurlib.estimate.scales import TABULATED_LEVELS, ratio_limit
from blurlib.estimate.psf_tables import _build_level, level_table
from blurlib.simulate.patterns import checkerboard, disc_checkerboard, disc_step_edge


def _median_valid(bm) -> float:
    v = bm.sigma[bm.valid]
    return float(np.median(v)) if v.size else math.nan


def _median_rel_error(est, sigma):
    err = np.abs(np.asarray(est) / sigma - 1.0)
    return float(np.median(np.where(np.isfinite(err), err, np.inf)))


# --- accuracy on camera-rendered discs ----------------------------------------------------------
@pytest.mark.parametrize("sigma, side, texels, tol", [(1.0, 160, 4, 0.10), (3.0, 224, 4, 0.05),
                                                      (10.0, 448, 1, 0.05)])
def test_disc_accuracy_straight_edges(sigma, side, texels, tol):
    rng = np.random.default_rng(int(100 * sigma))
    est = []
    for _ in range(3):
        img = disc_step_edge(sigma, (side, side), theta=rng.uniform(0, 2 * np.pi),
                             offset=rng.uniform(-0.5, 0.5), seed=rng, texels_per_px=texels)
        est.append(_median_valid(blur_map(img, psf="disc")))
    err = _median_rel_error(est, sigma)
    assert err <= tol, f"disc edges, sigma={sigma} px: error {err:.3f}; estimates {est}"


@pytest.mark.parametrize("sigma, shape", [(2.0, (240, 320)), (6.0, (240, 320)), (30.0, (768, 1024))])
def test_disc_accuracy_checkerboards(sigma, shape):
    rng = np.random.default_rng(int(10 * sigma))
    sq = max(16.0, 8.0 * sigma + 4.0)
    est = []
    for _ in range(2):
        img = disc_checkerboard(sigma, sq, shape, phase=tuple(rng.uniform(0, 2 * sq, 2)), seed=rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            est.append(mean_blur(img, window=1.0, psf="disc"))
    err = _median_rel_error(est, sigma)
    assert err <= 0.05, f"disc boards, sigma={sigma} px: error {err:.3f}; estimates {est}"


@pytest.mark.parametrize("sigma, shape", [(3.0, (240, 320)), (8.0, (480, 640))])
def test_disc_checkerboards_with_squares_of_8_sigma(sigma, shape):
    # the tightest boards of the target: the next edge is within reach of the level that
    # would take over where the finer one's ratio reaches its large-blur limit (the
    # half-octave levels of TABULATED_LEVELS are there for them)
    rng = np.random.default_rng(int(10 * sigma) + 1)
    img = disc_checkerboard(sigma, 8.0 * sigma, shape, phase=tuple(rng.uniform(0, 16 * sigma, 2)), seed=rng)
    est = mean_blur(img, window=1.0, psf="disc")
    assert abs(est / sigma - 1.0) <= 0.05, f"sigma={sigma} px, squares {8 * sigma} px: read {est:.3f} px"


def test_disc_beyond_the_coarsest_level_is_beyond_range_and_just_inside_is_measured():
    # the coarsest level's table ends at 48 px (DISC's largest size). A disc of 50 px gives
    # ratios near the large-blur limit at every level; where the coarsest level cannot see
    # an edge (here: within its border margin) a finer one's ratio, past its fold, used to
    # read as about 21 px and VALID
    for phase in ((0.0, 0.0), (300.0, 260.0)):
        beyond = disc_checkerboard(50.0, 400.0, (480, 640), phase=phase, seed=2)
        bm = blur_map(beyond, psf="disc")
        assert not bm.valid.any(), f"valid blocks read {np.round(bm.sigma[bm.valid], 1)} px for 50 px"
        assert (bm.status == BlockStatus.BEYOND_RANGE).any()
    rng = np.random.default_rng(40)
    inside = disc_checkerboard(40.0, 320.0, (480, 640), phase=(100.0, 60.0), seed=rng)
    est = mean_blur(inside, window=1.0, psf="disc")
    assert est == pytest.approx(40.0, rel=0.05)


def test_a_disc_well_inside_the_range_has_no_beyond_range_block():
    # finer levels are past their range on a 20 px disc; only the coarsest level may call a
    # block BEYOND_RANGE (frames with many such blocks are dropped from the looming)
    img = disc_checkerboard(20.0, 164.0, (480, 640), phase=(30.0, 50.0), seed=3)
    bm = blur_map(img, psf="disc")
    assert bm.valid.sum() >= 10
    assert not (bm.status == BlockStatus.BEYOND_RANGE).any(), bm.reasons


def test_ratio_limit_is_the_large_blur_limit_and_the_disc_dips_below_it():
    scl = (2.0, 4.0, 8.0)
    assert ratio_limit(scl) == pytest.approx(0.25)
    # the Gaussian's closed form tends to it from above
    assert reblur_ratio(1e5, scl) == pytest.approx(ratio_limit(scl), rel=1e-6)
    assert np.all(reblur_ratio(np.geomspace(1, 1e3, 50), scl) > ratio_limit(scl))
    # the disc's measured ratio falls below it (and rises back: a fold), so the table's own
    # range would alias a larger blur onto a smaller one without the limit
    t = level_table(DISC, (4.0, 8.0))
    assert np.nanmin(t.ratio) < ratio_limit(scl) - 0.02


def test_gaussian_reads_a_disc_high_and_the_disc_model_does_not():
    # the finding: a disc of sigma 4 read as a Gaussian is 15-80 % too large
    img = disc_checkerboard(4.0, 36.0, (240, 320), seed=3)
    g = mean_blur(img, window=1.0)
    d = mean_blur(img, window=1.0, psf="disc")
    assert g > 1.1 * 4.0
    assert d == pytest.approx(4.0, rel=0.05)


# --- the misfit field and psf_fit -------------------------------------------------------------
def test_misfit_small_for_the_right_model_large_for_the_wrong_one():
    # squares of 16 sigma + 8 px, so that three levels see the edges
    img = disc_checkerboard(3.0, 56.0, (240, 320), seed=5)
    bd, bg = blur_map(img, psf="disc"), blur_map(img, psf="gaussian")
    assert bd.psf == "disc" and bg.psf == "gaussian"
    for bm in (bd, bg):
        assert bm.misfit.shape == bm.sigma.shape
        assert np.all(np.isnan(bm.misfit[~bm.valid]))  # NaN where there is no estimate
        assert np.isfinite(bm.misfit).sum() >= 10
    md, mg = np.nanmedian(bd.misfit), np.nanmedian(bg.misfit)
    assert md < 0.03, md
    assert mg > 3 * md, (mg, md)


def test_misfit_is_nan_with_one_level():
    img = disc_checkerboard(2.0, 20.0, (128, 128), seed=1)
    bm = blur_map(img, sigma_a=2.0, sigma_b=4.0, psf="disc")
    assert bm.valid.any()
    assert np.all(np.isnan(bm.misfit))


def test_psf_fit_picks_the_disc_on_disc_frames_and_the_gaussian_on_gaussian_frames():
    # squares of 16 sigma + 8 px: several levels see each edge (with squares of 8 sigma the
    # opposite edges leave one level, and no evidence)
    disc = [disc_checkerboard(s, 16 * s + 8, (240, 320), seed=i) for i, s in enumerate((2.0, 3.0))]
    gauss = [checkerboard(s, 16 * s + 8, (240, 320), seed=i) for i, s in enumerate((2.0, 3.0))]
    fd, fg = psf_fit(disc), psf_fit(gauss)
    assert isinstance(fd, PSFFit)
    assert fd.models == ("gaussian", "disc")
    assert fd.best == "disc", fd.table()
    assert fg.best == "gaussian", fg.table()
    assert fd.misfit[1] < fd.misfit[0] and fg.misfit[0] < fg.misfit[1]
    assert all(n > 0 for n in fd.n_blocks + fg.n_blocks)
    assert "<- best" in str(fd)


def test_psf_fit_on_in_focus_frames_has_no_best():
    # no block is measured by two levels at 0.3 px: no evidence, no made-up answer
    img = checkerboard(0.3, 16.0, (96, 96), seed=2)
    fit = psf_fit(img, models=("gaussian",))
    if fit.n_blocks[0] == 0:
        assert fit.best is None and math.isnan(fit.misfit[0])
    else:
        assert fit.best == "gaussian"


# --- user models ------------------------------------------------------------------------------
def _coverage_disc(radius: float, sub: int = 16) -> np.ndarray:
    """A disc of ``radius`` px integrated over each pixel (``sub``^2 samples), normalised."""
    n = int(math.ceil(radius + 0.5))
    u = (np.arange(-n * sub, (n + 1) * sub) + 0.5) / sub - 0.5
    inside = (u[:, None] ** 2 + u[None, :] ** 2 <= radius * radius).astype(float)
    k = inside.reshape(2 * n + 1, sub, 2 * n + 1, sub).mean(axis=(1, 3))
    return k / k.sum()


def test_user_kernel_model_equals_the_built_in_disc():
    radii = [2.0 * math.sqrt(s * s - 1.0 / 12.0) for s in np.geomspace(0.5, 3.5, 18)]
    user = PSFModel.from_kernel(_coverage_disc, sizes=radii, name="my-disc")
    # the pixel-sampled kernel's moment is that of the disc through the pixel, up to the
    # sampling of a kernel a pixel or two wide (up to 8 % below 1 px, under 2 % above)
    want = np.geomspace(0.5, 3.5, 18)
    np.testing.assert_allclose(user.sigmas()[want >= 1], want[want >= 1], rtol=0.02)
    for sigma in (1.2, 2.0):
        img = disc_step_edge(sigma, (128, 128), theta=0.35, offset=0.2, seed=7)
        a = _median_valid(blur_map(img, sigma_a=2.0, sigma_b=4.0, psf=user))
        b = _median_valid(blur_map(img, sigma_a=2.0, sigma_b=4.0, psf="disc"))
        assert a == pytest.approx(b, rel=0.02), (sigma, a, b)
        assert a == pytest.approx(sigma, rel=0.05)


def test_sampled_family_model():
    ks = [_coverage_disc(r) for r in (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)]
    m = PSFModel.from_kernels(ks, name="family")
    assert m.sizes == (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0)
    assert np.all(np.diff(m.sigmas()) > 0)
    # the kernel's moment: a disc of radius 2 through the pixel, sqrt(4/4 + 1/12)
    assert m.sigmas()[2] == pytest.approx(math.sqrt(1.0 + 1.0 / 12.0), rel=0.02)  # sampled: 1.7 %


# --- the tables ----------------------------------------------------------------------------------
def test_disc_edge_spread_by_hand():
    # half the disc on each side at 0; at x = r/2 the cap beyond is (pi/3 - sqrt(3)/4)/pi
    assert disc_edge_spread(0.0, 3.0) == pytest.approx(0.5)
    assert disc_edge_spread(1.5, 3.0) == pytest.approx(1.0 - (math.pi / 3 - math.sqrt(3) / 4) / math.pi)
    assert disc_edge_spread(-3.0, 3.0) == 0.0 and disc_edge_spread(5.0, 3.0) == 1.0


@pytest.mark.slow  # a table rebuild
@pytest.mark.parametrize("pair", [(4.0, 8.0), TABULATED_LEVELS[1]])
def test_shipped_disc_table_matches_a_rebuild(pair):
    shipped = level_table(DISC, pair)
    sizes = DISC.sizes[20:23]
    fresh = _build_level(DISC, pair, None, "exact", True, sizes=sizes)
    i = np.searchsorted(shipped.sigma, fresh.sigma)
    np.testing.assert_allclose(shipped.sigma[i], fresh.sigma, rtol=1e-12)
    np.testing.assert_allclose(shipped.ratio[:, i], fresh.ratio, rtol=1e-9, equal_nan=True)


def test_table_inversion_returns_the_nodes():
    t = level_table(DISC, (2.0, 4.0))
    j = 3  # an oblique orientation
    ok = np.isfinite(t.ratio[j])
    c2 = np.full(ok.sum(), math.cos(t.thetas[j]) ** 2)
    s, lo, hi = t.invert(t.ratio[j, ok], c2)
    np.testing.assert_allclose(s, t.sigma[ok], rtol=1e-9)
    assert not lo.any() and not hi.any()
    s, lo, hi = t.invert(np.array([10.0, -1.0]))  # far above / below the tabulated ratios
    assert np.all(np.isnan(s)) and lo[0] and hi[1]


def test_gaussian_model_is_the_default():
    img = checkerboard(2.5, 24.0, (128, 128), seed=4)
    a, b = blur_map(img), blur_map(img, psf=GAUSSIAN)
    np.testing.assert_array_equal(a.sigma, b.sigma)
    assert a.psf == "gaussian"


# --- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize("psf, exc, match", [("Disc", ValueError, r"psf.*'Disc'"),
                                             ("", ValueError, r"psf.*''"),
                                             (None, TypeError, r"psf.*None"),
                                             (2.0, TypeError, r"psf.*2\.0")])
def test_bad_psf(psf, exc, match):
    img = checkerboard(2.0, 24.0, (64, 64), seed=0)
    with pytest.raises(exc, match=match):
        blur_map(img, psf=psf)
    with pytest.raises(exc, match=match):
        mean_blur(img, psf=psf)
    with pytest.raises(exc, match=match):
        psf_fit(img, models=(psf,))


def test_bad_user_models():
    with pytest.raises(TypeError, match="kernel.*callable"):
        PSFModel.from_kernel("disc", sizes=(1, 2, 3, 4))
    with pytest.raises(ValueError, match=r"odd sides.*\(4, 4\)"):
        PSFModel.from_kernel(lambda s: np.full((4, 4), 1 / 16), sizes=(1, 2, 3, 4))
    with pytest.raises(ValueError, match="normalised"):
        PSFModel.from_kernel(lambda s: np.ones((3, 3)), sizes=(1, 2, 3, 4))
    with pytest.raises(ValueError, match="sizes.*at least 4"):
        PSFModel.from_kernel(_coverage_disc, sizes=(1.0, 2.0))
    with pytest.raises(ValueError, match="increase"):
        PSFModel.from_kernel(_coverage_disc, sizes=(3.0, 2.0, 1.0, 0.5))
    with pytest.raises(TypeError, match="models="):
        psf_fit(checkerboard(2.0, 24.0, (64, 64), seed=0), psf="disc")
    with pytest.raises(ValueError, match="models"):
        psf_fit(checkerboard(2.0, 24.0, (64, 64), seed=0), models=())
