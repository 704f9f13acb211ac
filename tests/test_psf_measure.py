"""measure_psf: the generalized-Gaussian ESF, edge fits on drawn edges, the model and its file."""

import math

import numpy as np
import pytest

import blurlib
from blurlib.estimate.psf_measure import (
    MeasuredPSF, _fit_patch, _model, fit_edges, generalized_gaussian_esf, load_psf, measure_psf, save_psf)


def test_esf_is_a_step_of_the_right_moment():
    d = np.linspace(-40, 40, 8001)
    for beta in (1.0, 2.0, 6.0):
        e = generalized_gaussian_esf(d, 3.0, beta)
        assert e[0] < 1e-6 and e[-1] > 1 - 1e-6 and abs(np.interp(0.0, d, e) - 0.5) < 1e-3
        lsf = np.gradient(e, d)
        var = np.sum(lsf * d * d) / np.sum(lsf)
        assert var == pytest.approx(9.0, rel=0.01)  # per-axis variance = sigma^2, pixel included


def test_beta_two_is_the_gaussian():
    from scipy.special import erf

    d = np.linspace(-10, 10, 201)
    sp = math.sqrt(2.0**2 - 1 / 12)
    ref = 0.5 * (1 + erf(d / (math.sqrt(2) * 2.0)))  # the pixel's box ~ a Gaussian of var 1/12
    assert np.max(np.abs(generalized_gaussian_esf(d, 2.0, 2.0) - ref)) < 2e-3
    assert sp < 2.0


@pytest.mark.parametrize("sigma, beta", [(2.0, 1.5), (4.0, 4.0), (3.0, 2.0)])
def test_an_edge_drawn_with_the_family_is_fitted_back(sigma, beta):
    model = _model("t", [1.0, 10.0], [beta, beta], 20.0, {})
    img = 0.2 + 0.6 * model.edge_image(sigma, (96, 96), theta=0.3, offset=0.4)
    img = img + np.random.default_rng(1).normal(0, 0.002, img.shape)
    fit = _fit_patch(img.astype(np.float32), 48, 48, sigma)
    assert fit.sigma == pytest.approx(sigma, rel=0.03)
    assert fit.beta == pytest.approx(beta, rel=0.15)
    assert fit.contrast == pytest.approx(0.6, rel=0.02)


def test_measure_psf_on_frames_of_one_shape_and_its_file(tmp_path):
    truth = _model("t", [1.0, 10.0], [3.0, 3.0], 20.0, {})
    rng = np.random.default_rng(0)
    frames = []
    for s in (1.5, 2.5, 4.0):
        img = np.full((128, 128), 0.25)
        img[:, :] += 0.5 * truth.edge_image(s, (128, 128), theta=0.1)
        frames.append(np.clip(img + rng.normal(0, 0.003, img.shape), 0, 1))
    m = measure_psf(frames)
    assert isinstance(m, MeasuredPSF) and m.name.startswith("measured-")
    assert m.info["n_frames_used"] == 3
    assert np.all(np.abs(np.asarray(m.beta_nodes) - 3.0) < 0.6)
    got = [p["sigma_px"] for p in m.info["per_frame"]]
    np.testing.assert_allclose(got, [1.5, 2.5, 4.0], rtol=0.05)
    back = load_psf(save_psf(m, tmp_path / "psf.json"))
    assert back.name == m.name and back.sigma_nodes == m.sigma_nodes and back.beta_nodes == m.beta_nodes
    assert back.sizes == m.sizes
    d = np.linspace(-8, 8, 33)
    np.testing.assert_array_equal(back.profile(3.0, 0.2)(d), m.profile(3.0, 0.2)(d))


def test_flat_frames_are_refused_and_files_checked(tmp_path):
    with pytest.raises(ValueError, match="straight step edges"):
        measure_psf([np.full((64, 64), 0.5)] * 3)
    with pytest.raises(ValueError, match="min_edges"):
        measure_psf([np.zeros((8, 8))], min_edges=0)
    (tmp_path / "x.json").write_text('{"format": "blurlib-measured-psf", "version": 99}')
    with pytest.raises(ValueError, match="version 99"):
        load_psf(tmp_path / "x.json")
    with pytest.raises(FileNotFoundError):
        load_psf(tmp_path / "missing.json")
    with pytest.raises(TypeError, match="psf"):
        fit_edges(np.zeros((32, 32)), psf="disc")


def test_the_face_exports_it():
    assert blurlib.measure_psf is measure_psf and blurlib.estimate.measure_psf is measure_psf


@pytest.mark.slow
def test_its_tables_read_its_own_wide_edges_at_any_offset_to_the_block_grid():
    # the measured model's tables at large blur (issue 28: the window of the real frames read
    # 5-10 px edges low under it): on straight edges the model draws, 8-bit with noise, at four
    # offsets to the 16 px block grid, the window's mean reads the model's sigma
    model = _model("wide", [1.0, 3.0, 9.0], [1.2, 2.5, 4.2], 20.0, {})
    rng = np.random.default_rng(3)
    for s in (6.0, 9.0):
        for off in (0.3, 4.3, 8.3, 12.3):
            e = model.edge_image(s, (256, 256), theta=0.02, offset=off)
            img = np.clip(np.round(255 * (0.3 + 0.43 * e) + rng.normal(0, 1.0, e.shape)), 0, 255).astype(np.uint8)
            bm = blurlib.blur_map(img, psf=model)
            v = bm.sigma[bm.block_mask(0.5) & bm.valid]
            assert v.size >= 4
            assert np.mean(v) == pytest.approx(s, rel=0.02), (s, off)
