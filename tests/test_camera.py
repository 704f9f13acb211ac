"""Tests of blurlib.simulate.camera: geometry, pixel integration, PSF bookkeeping, sensor noise."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import blurlib.simulate.camera as bc
from blurlib.simulate.camera import Checkerboard, Frame, TextureTarget, optical_image, render
from blurlib.simulate.optics import (
    LENS_25MM,
    Camera,
    blur_circle_px,
    blur_sigma_px,
    magnification,
    paper_camera,
)


# --- helpers --------------------------------------------------------------------------------
def _edge_camera(sigma0=0.4, width=200):
    """A narrow camera for edge profiles (25 mm lens at 1000 mm: 0.289 mm per pixel)."""
    return Camera(LENS_25MM, width_px=width, height_px=8, sigma0_px=sigma0)


def _edge_board(cam, phase_px):
    """One vertical dark|light edge at ``phase_px`` right of the optical axis, nothing else
    in view (squares of 5 m; the horizontal edge is 2 m below the axis)."""
    mm_per_px = cam.pixel_pitch_mm / magnification(cam.lens, 1000.0)
    return Checkerboard(square_mm=5000.0, n_cols=2, n_rows=2, offset_mm=(phase_px * mm_per_px, 2000.0))


def _edge_row(cam, phase_px, *, separable=True, psf="disc", c=None, sigma=None):
    """Noiseless centre row across the edge and the pixel positions relative to the edge."""
    board = _edge_board(cam, phase_px)
    if sigma is not None:
        c, sd = 2 * sigma / cam.psf_factor, sigma
    else:
        sd = cam.psf_factor * c / 2
    img, _ = bc._optical(cam, board, 1000.0, psf, 4, c, sd, separable=separable)
    x = np.arange(cam.width_px) - (cam.width_px - 1) / 2 - phase_px
    return x, img[cam.height_px // 2], board


def _esf_variance(row):
    """Per-axis variance (px^2) of the blur seen in an edge profile sampled at pixel centres.

    The first differences of the profile are the line-spread function integrated over unit
    bins, which adds 1/12 px^2 (Sheppard's correction, removed here); what remains is the
    variance of the system's line-spread function, pixel aperture included.
    """
    e = (row - row[0]) / (row[-1] - row[0])
    d = np.diff(e)
    x = np.arange(d.size) + 0.5
    mu = np.sum(d * x) / np.sum(d)
    return np.sum(d * (x - mu) ** 2) / np.sum(d) - 1.0 / 12.0


def _reference_esf(x, *, c=0.0, sigma=0.0, sigma0=0.4, delta=2e-3):
    """Independent 1-D reference: the pixel-integrated edge profile at ``x`` (px from the edge).

    On a fine grid of bins (width ``delta`` px, centred on t = k delta): the line-spread
    function of a uniform disc of radius r, the semicircle 2 sqrt(r^2 - t^2) / (pi r^2),
    integrated exactly over each bin; convolved with the Gaussian (sigma, sigma0 in
    quadrature) and with the unit pixel box (trapezoid ends); accumulated to the edge profile,
    whose values belong to the bins' right-hand edges.
    """
    s = math.hypot(sigma, sigma0)
    kmax = int(math.ceil((c / 2 + 7 * s + 2) / delta))
    t = np.arange(-kmax, kmax + 1) * delta
    r = c / 2
    if r > 0:
        def antiderivative(u):
            u = np.clip(u, -r, r)
            return (u * np.sqrt(r * r - u * u) + r * r * np.arcsin(u / r)) / (np.pi * r * r)

        lsf = antiderivative(t + delta / 2) - antiderivative(t - delta / 2)
    else:
        lsf = (np.abs(t) < delta / 2).astype(float)
    if s > 0:
        j = np.arange(-int(math.ceil(6 * s / delta)), int(math.ceil(6 * s / delta)) + 1) * delta
        g = np.exp(-0.5 * (j / s) ** 2)
        lsf = np.convolve(lsf, g / g.sum(), mode="same")
    nb = int(round(0.5 / delta))
    box = np.ones(2 * nb + 1)
    box[[0, -1]] = 0.5
    lsf = np.convolve(lsf, box / box.sum(), mode="same")
    return np.interp(x, t + delta / 2, np.cumsum(lsf) / lsf.sum(), left=0.0, right=1.0)


# --- geometry -------------------------------------------------------------------------------
@pytest.mark.parametrize("distance_mm", [1000.0, 600.0, 300.0])
def test_square_size_in_pixels_matches_magnification(distance_mm):
    cam = paper_camera("8mm", sigma0_px=0.0)
    board = Checkerboard(n_cols=40, n_rows=30)  # fills the frame at every range here
    fr = render(cam, board, distance_mm, noise=False, blur_circle_px=0.0)
    row = fr.image[cam.height_px // 2].astype(float)
    level = 0.5 * (board.dark + board.light) * cam.exposure * 255
    i = np.nonzero((row[:-1] - level) * (row[1:] - level) < 0)[0]
    crossings = i + (level - row[i]) / (row[i + 1] - row[i])
    assert crossings.size >= 5
    slope = np.polyfit(np.arange(crossings.size), crossings, 1)[0]
    m = magnification(cam.lens, distance_mm)
    expected = board.square_mm * m / cam.pixel_pitch_mm
    assert fr.magnification == pytest.approx(m, rel=1e-12)
    assert slope == pytest.approx(expected, rel=0.01)


def test_texture_width_in_pixels_matches_magnification():
    cam = paper_camera("8mm", sigma0_px=0.0)
    tex = TextureTarget(np.full((20, 30), 0.9), width_mm=300.0, background=0.1)
    img = optical_image(cam, tex, 1000.0, blur_circle_px=0.0)
    width_px = np.sum((img[cam.height_px // 2] - 0.1) / 0.8)
    expected = 300.0 * magnification(cam.lens, 1000.0) / cam.pixel_pitch_mm
    assert width_px == pytest.approx(expected, abs=0.3)
    # blur moves light around but keeps its total: the printed width survives any blur
    img = optical_image(cam, tex, 1000.0, blur_circle_px=12.0)
    assert np.sum((img[cam.height_px // 2] - 0.1) / 0.8) == pytest.approx(expected, abs=0.3)


@pytest.mark.parametrize(
    "lens, distance_mm, fills",
    [("25mm", 1000.0, True), ("25mm", 200.0, True), ("4.3mm", 1000.0, False),
     ("4.3mm", 400.0, True), ("8mm", 1000.0, False), ("8mm", 700.0, True)],
)
def test_default_board_fills_the_frame_as_the_geometry_says(lens, distance_mm, fills):
    cam = paper_camera(lens)
    board = dataclasses.replace(Checkerboard(), background=1.0)  # wall brighter than any square
    img = render(cam, board, distance_mm, noise=False).image
    wall = round(1.0 * cam.exposure * 255)
    light = round(board.light * cam.exposure * 255)
    border = np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]])
    if fills:
        assert img.max() <= light
    else:
        assert np.all(border == wall), "the wall should frame the board"
        assert img[img.shape[0] // 2, img.shape[1] // 2] <= light


@pytest.mark.parametrize("shape", [(48, 64), (47, 63), (48, 63)])
@pytest.mark.parametrize("separable", [True, False], ids=["svd", "2d"])
def test_optical_axis_is_the_image_centre(shape, separable):
    """A target centred on the axis renders mirror-symmetric, for even and odd sizes."""
    cam = dataclasses.replace(paper_camera("25mm"), height_px=shape[0], width_px=shape[1])
    patch = Checkerboard(square_mm=6.0, n_cols=1, n_rows=1, dark=0.9, light=0.9,
                         background=0.1, offset_mm=(0.0, 0.0))
    c = 3.0
    img, _ = bc._optical(cam, patch, 1000.0, "disc", 4, c, c / 4, separable=separable)
    assert np.allclose(img, img[::-1, ::-1], atol=1e-6)
    assert img[0, 0] == pytest.approx(0.1) and img.max() > 0.85


def test_large_blur_sees_past_the_frame_edge():
    """With a 130 px disc the border pixels mix in scene from outside the field of view, as
    a camera's would: the image equals the centre crop of a render on a larger sensor."""
    cam = paper_camera("25mm")
    big = dataclasses.replace(cam, width_px=cam.width_px + 200, height_px=cam.height_px + 200)
    fr = render(cam, Checkerboard(), 200.0, noise=False)
    assert fr.blur_circle_px > 120
    ref = render(big, Checkerboard(), 200.0, noise=False).image[100:-100, 100:-100]
    assert np.abs(fr.image.astype(int) - ref).max() <= 1


def test_frame_ground_truth_matches_optics():
    cam = paper_camera("25mm")
    fr = render(cam, Checkerboard(), 750.0, seed=3)
    assert isinstance(fr, Frame)
    assert fr.image.shape == (480, 640) and fr.image.dtype == np.uint8
    assert fr.blur_circle_px == pytest.approx(blur_circle_px(cam, 750.0), rel=1e-12)
    assert fr.sigma_px == pytest.approx(blur_sigma_px(cam, 750.0), rel=1e-12)
    assert fr.sigma_total_px == pytest.approx(math.sqrt(fr.sigma_px**2 + 1 / 12), rel=1e-12)
    assert (fr.distance_mm, fr.focus_mm, fr.psf, fr.seed) == (750.0, 1000.0, "disc", 3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fr.seed = 4


def test_overrides_set_the_blur_and_keep_the_geometry():
    cam = paper_camera("25mm")
    a = render(cam, Checkerboard(), 900.0, noise=False, sigma_px=2.0)
    b = render(cam, Checkerboard(), 900.0, noise=False, blur_circle_px=8.0)
    assert a.blur_circle_px == pytest.approx(8.0) and b.sigma_px == pytest.approx(a.sigma_px)
    assert a.sigma_px == pytest.approx(math.hypot(2.0, cam.sigma0_px))
    assert a.magnification == b.magnification == pytest.approx(magnification(cam.lens, 900.0))
    assert np.array_equal(a.image, b.image)


def test_noiseless_render_is_the_rounded_optical_image():
    cam = paper_camera("4.3mm")
    fr = render(cam, Checkerboard(), 500.0, noise=False)
    refl = optical_image(cam, Checkerboard(), 500.0)
    assert np.array_equal(fr.image, np.rint(refl * cam.exposure * 255).astype(np.uint8))


# --- the two implementations of the blur ----------------------------------------------------
@pytest.mark.parametrize("lens, distance_mm", [("25mm", 990.0), ("25mm", 500.0), ("8mm", 400.0),
                                               ("4.3mm", 300.0)])
@pytest.mark.parametrize("psf", ["disc", "gaussian"])
def test_separable_and_2d_paths_agree(lens, distance_mm, psf):
    """The SVD path for the checkerboard against a plain 2-D filter2D of the same cells."""
    cam = dataclasses.replace(paper_camera(lens), width_px=160, height_px=120)
    c = blur_circle_px(cam, distance_mm)
    sd = cam.psf_factor * c / 2
    for cells in (1, 2, 4):
        a, _ = bc._optical(cam, Checkerboard(), distance_mm, psf, 4, c, sd, cells=cells, separable=True)
        b, _ = bc._optical(cam, Checkerboard(), distance_mm, psf, 4, c, sd, cells=cells, separable=False)
        assert np.abs(a - b).max() < 2e-6  # float32 in the 2-D path


@pytest.mark.parametrize("c", [0.0, 0.3, 0.8, 1.0, 2.5, 7.0, 31.0])
@pytest.mark.parametrize("sigma0", [0.0, 0.05, 0.4])
@pytest.mark.parametrize("step", [1.0, 0.5, 0.125])
def test_discrete_kernel_is_moment_matched(c, sigma0, step):
    kern = bc._design_kernel("disc", c, 0.25 * c, sigma0, step)
    assert kern.variance_px2() == pytest.approx(c * c / 16 + sigma0**2, rel=1e-9, abs=1e-12)
    kern = bc._design_kernel("gaussian", c, 0.25 * c, sigma0, step)
    assert kern.variance_px2() == pytest.approx(c * c / 16 + sigma0**2, rel=1e-9, abs=1e-12)
    k2 = kern.full_2d() if kern.disc is not None else None
    if k2 is not None:
        assert k2.sum() == pytest.approx(1.0)


# --- the effective blur: the pixel box is counted once --------------------------------------
@pytest.mark.parametrize("separable", [True, False], ids=["svd", "2d"])
@pytest.mark.parametrize(
    "psf, size", [("disc", c) for c in (1, 2, 3, 5, 8, 12, 20, 30)]
    + [("gaussian", s) for s in (0.5, 1, 2, 4, 8)],
)
def test_edge_second_moment_is_psf_plus_floor_plus_pixel_box(psf, size, separable):
    cam = _edge_camera(width=200)
    if psf == "disc":
        expected = (size / 2) ** 2 / 4 + cam.sigma0_px**2 + 1 / 12
        kw = dict(c=size)
    else:
        expected = size**2 + cam.sigma0_px**2 + 1 / 12
        kw = dict(sigma=size)
    for phase in (0.0, 0.37, 0.5):
        _, row, _ = _edge_row(cam, phase, separable=separable, psf=psf, **kw)
        measured = _esf_variance(row)
        # Counting the pixel box twice would add 1/12 px^2: +27 % for the 1 px disc. The 2-D
        # path (grid capped at 4 cells per pixel) has a phase-dependent error of a few 0.01 px^2.
        assert measured == pytest.approx(expected, rel=0.015 if separable else 0.05)


def test_frame_sigma_total_is_what_an_edge_shows():
    cam = _edge_camera(width=200)
    fr = render(cam, _edge_board(cam, 0.37), 1000.0, noise=False, psf="gaussian", sigma_px=1.5)
    _, row, _ = _edge_row(cam, 0.37, psf="gaussian", sigma=1.5)
    assert _esf_variance(row) == pytest.approx(fr.sigma_total_px**2, rel=0.01)


def test_edge_moments_fit_one_pixel_box_on_both_paths():
    """What the edge second moments say about the pixel box, as one number per render path:
    the mean of (measured - sigma_psf^2 - sigma0^2) over the small blurs, where 1/12 px^2 is
    no small part of the moment, is nearer one box (1/12) than none (0) or two (2/12).
    (The rows are printed, with -s, as a table.)"""
    cam = _edge_camera(width=200)
    rows, box = [], {}
    for separable in (True, False):
        path = "svd" if separable else "2d"
        excess = []
        for psf, size in [("disc", 1), ("disc", 2), ("disc", 3), ("gaussian", 0.5), ("gaussian", 1)]:
            psf_var, kw = ((size / 2) ** 2 / 4, dict(c=size)) if psf == "disc" else (size**2, dict(sigma=size))
            for phase in (0.0, 0.37, 0.5):
                _, row, _ = _edge_row(cam, phase, separable=separable, psf=psf, **kw)
                measured = _esf_variance(row)
                excess.append(measured - psf_var - cam.sigma0_px**2)
                rows.append(f"{psf:8s} {size:5.1f} {path:3s} phase {phase:.2f}: measured {measured:8.4f}  "
                            f"sigma_psf^2 + sigma0^2 {psf_var + cam.sigma0_px**2:8.4f}  box {excess[-1]:+.4f}")
        box[path] = float(np.mean(excess))
    print("\nedge second moment (px^2) against sigma_psf^2 + sigma0^2 (+ 1/12 = 0.0833 for the pixel box):")
    print("\n".join(rows))
    print("mean pixel box (px^2):", {k: round(v, 4) for k, v in box.items()})
    for path, b in box.items():
        assert abs(b - 1 / 12) < min(abs(b), abs(b - 2 / 12)), (path, b)


@pytest.mark.parametrize("c", [0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 16.0, 30.0])
def test_small_disc_edge_profile_matches_independent_reference(c):
    """The sub-pixel grid claim: the whole profile, not only its moment, is right."""
    cam = _edge_camera(width=120)
    worst = {True: 0.0, False: 0.0}
    for separable in (True, False):
        for phase in (0.0, 0.25, 0.37, 0.5):
            x, row, board = _edge_row(cam, phase, separable=separable, c=c)
            e = (row - board.dark) / (board.light - board.dark)
            worst[separable] = max(worst[separable], np.abs(e - _reference_esf(x, c=c)).max())
    print(f"\ndisc {c:4.1f} px: max profile error {worst[True]:.2e} (svd), {worst[False]:.2e} (2d)")
    assert worst[True] < 1e-3  # fraction of the step: 0.16 DN of a 157 DN edge
    assert worst[False] < 6e-3  # the 2-D path's grid is capped at 4 cells per pixel


@pytest.mark.parametrize("sigma", [0.3, 0.7, 1.5])
def test_small_gaussian_edge_profile_matches_independent_reference(sigma):
    cam = _edge_camera(width=120)
    x, row, board = _edge_row(cam, 0.37, psf="gaussian", sigma=sigma)
    e = (row - board.dark) / (board.light - board.dark)
    assert np.abs(e - _reference_esf(x, sigma=sigma)).max() < 1.5e-3


def test_no_blur_is_exact_area_integration():
    cam = _edge_camera(sigma0=0.0, width=40)
    x, row, board = _edge_row(cam, 0.37, c=0.0)
    e = (row - board.dark) / (board.light - board.dark)
    assert np.allclose(e, np.clip(x + 0.5, 0, 1), atol=1e-9)


# --- noise ----------------------------------------------------------------------------------
def test_same_seed_gives_identical_bytes_and_other_seeds_differ():
    cam = paper_camera("8mm")
    a = render(cam, Checkerboard(), 600.0, seed=7).image
    b = render(cam, Checkerboard(), 600.0, seed=7).image
    c = render(cam, Checkerboard(), 600.0, seed=8).image
    assert a.tobytes() == b.tobytes()
    assert np.mean(a != c) > 0.3
    g1 = render(cam, Checkerboard(), 600.0, seed=np.random.default_rng(7))
    assert g1.seed is None and g1.image.tobytes() == a.tobytes()
    n1 = render(cam, Checkerboard(), 600.0, noise=False, seed=1).image
    n2 = render(cam, Checkerboard(), 600.0, noise=False, seed=2).image
    assert n1.tobytes() == n2.tobytes()
    assert np.abs(a.astype(int) - n1).mean() < 2  # noise around the noiseless image


def test_noise_false_draws_nothing_from_a_generator():
    rng = np.random.default_rng(5)
    render(paper_camera("8mm"), Checkerboard(), 600.0, noise=False, seed=rng)
    assert rng.random() == np.random.default_rng(5).random()


@pytest.mark.parametrize(
    "noise_fields",
    [{}, {"read_noise_e": 400.0}, {"full_well_e": 2000.0, "read_noise_e": 5.0},
     {"exposure": 0.2, "read_noise_e": 40.0}],
)
def test_noise_std_matches_shot_and_read_noise(noise_fields):
    cam = paper_camera("8mm", **noise_fields)
    flat = Checkerboard(dark=0.45, light=0.45, background=0.45)
    img = render(cam, flat, 800.0, seed=11).image.astype(float)
    e = 0.45 * cam.exposure * cam.full_well_e
    std_dn = math.sqrt(e + cam.read_noise_e**2) * 255 / cam.full_well_e
    expected = math.sqrt(std_dn**2 + 1 / 12)  # plus rounding to whole DN
    assert img.std() == pytest.approx(expected, rel=0.10)
    assert img.mean() == pytest.approx(0.45 * cam.exposure * 255, abs=0.1)


# --- inputs ---------------------------------------------------------------------------------
_CAM = paper_camera("25mm")
_B = Checkerboard()


@pytest.mark.parametrize(
    "call, exc, words",
    [
        (lambda: render(_CAM, _B, 20.0), ValueError, ["distance_mm", "20.0", "focal length"]),
        (lambda: render(_CAM, _B, 25.0), ValueError, ["distance_mm"]),
        (lambda: render(_CAM, _B, float("nan")), ValueError, ["distance_mm", "nan"]),
        (lambda: render(_CAM, _B, float("inf")), ValueError, ["distance_mm", "inf"]),
        (lambda: render(_CAM, _B, "1000"), TypeError, ["distance_mm", "'1000'"]),
        (lambda: render(_CAM, _B, 900.0, psf="box"), ValueError, ["psf", "'box'", "disc"]),
        (lambda: render(_CAM, _B, 900.0, psf=1), TypeError, ["psf"]),
        (lambda: render(_CAM, _B, 900.0, supersample=0), ValueError, ["supersample", "0"]),
        (lambda: render(_CAM, _B, 900.0, supersample=17), ValueError, ["supersample", "17"]),
        (lambda: render(_CAM, _B, 900.0, supersample=2.5), TypeError, ["supersample", "2.5"]),
        (lambda: render("25mm", _B, 900.0), TypeError, ["camera", "str"]),
        (lambda: render(_CAM, None, 900.0), TypeError, ["target", "NoneType"]),
        (lambda: render(_CAM, _B, 900.0, seed="a"), TypeError, ["seed", "'a'"]),
        (lambda: render(_CAM, _B, 900.0, seed=1.5), TypeError, ["seed", "1.5"]),
        (lambda: render(_CAM, _B, 900.0, seed=-1), ValueError, ["seed", "-1"]),
        (lambda: render(_CAM, _B, 900.0, noise="yes"), TypeError, ["noise", "'yes'"]),
        (lambda: render(_CAM, _B, 900.0, sigma_px=-1.0), ValueError, ["sigma_px", "-1.0"]),
        (lambda: render(_CAM, _B, 900.0, blur_circle_px=float("nan")), ValueError,
         ["blur_circle_px", "nan"]),
        (lambda: render(_CAM, _B, 900.0, blur_circle_px="3"), TypeError, ["blur_circle_px"]),
        (lambda: render(_CAM, _B, 900.0, sigma_px=1.0, blur_circle_px=2.0), ValueError,
         ["sigma_px", "blur_circle_px"]),
        (lambda: optical_image(_CAM, _B, 10.0), ValueError, ["distance_mm"]),
        (lambda: Checkerboard(square_mm=0.0), ValueError, ["square_mm", "0.0"]),
        (lambda: Checkerboard(square_mm=float("nan")), ValueError, ["square_mm", "nan"]),
        (lambda: Checkerboard(n_cols=0), ValueError, ["n_cols", "0"]),
        (lambda: Checkerboard(n_rows=2.5), TypeError, ["n_rows", "2.5"]),
        (lambda: Checkerboard(dark=1.5), ValueError, ["dark", "1.5", "[0, 1]"]),
        (lambda: Checkerboard(background=-0.1), ValueError, ["background", "-0.1"]),
        (lambda: Checkerboard(offset_mm=(1.0,)), TypeError, ["offset_mm", "(1.0,)"]),
        (lambda: Checkerboard(offset_mm=(float("nan"), 0.0)), ValueError, ["offset_mm[0]", "nan"]),
        (lambda: TextureTarget(np.zeros(5), 100.0), ValueError, ["image", "2-D", "(5,)"]),
        (lambda: TextureTarget(np.zeros((4, 4, 3)), 100.0), ValueError, ["image", "2-D"]),
        (lambda: TextureTarget(np.zeros((0, 4)), 100.0), ValueError, ["image", "(0, 4)"]),
        (lambda: TextureTarget(np.full((2, 2), 2.0), 100.0), ValueError, ["image", "[0, 1]", "2.0"]),
        (lambda: TextureTarget(np.full((2, 2), np.nan), 100.0), ValueError, ["image", "NaN"]),
        (lambda: TextureTarget(np.ones((2, 2), bool), 100.0), TypeError, ["image", "bool"]),
        (lambda: TextureTarget("texture", 100.0), TypeError, ["image", "str"]),
        (lambda: TextureTarget(np.ones((2, 2)), 0.0), ValueError, ["width_mm", "0.0"]),
        (lambda: TextureTarget(np.ones((2, 2)), 100.0, background=2.0), ValueError,
         ["background", "2.0"]),
    ],
)
def test_bad_inputs_raise_naming_the_argument(call, exc, words):
    with pytest.raises(exc) as info:
        call()
    for w in words:
        assert w in str(info.value), f"{w!r} not in {str(info.value)!r}"


def test_texture_accepts_uint8_and_floats_alike():
    rng = np.random.default_rng(2)
    u8 = rng.integers(0, 256, (30, 40), dtype=np.uint8)
    cam = dataclasses.replace(paper_camera("8mm"), width_px=64, height_px=48)
    a = optical_image(cam, TextureTarget(u8, 60.0), 700.0)
    b = optical_image(cam, TextureTarget(u8 / 255.0, 60.0), 700.0)
    assert np.allclose(a, b, atol=1e-6)
    t = TextureTarget(u8, 60.0)
    assert not t.image.flags.writeable and t.height_mm == pytest.approx(45.0)


def test_texture_reflectance_is_bilinear_and_background_outside():
    tex = TextureTarget(np.array([[0.0, 1.0], [0.5, 0.5]]), width_mm=2.0, background=0.3)
    # texel centres at X = -0.5, 0.5 and Y = -0.5, 0.5 (mm)
    assert tex.reflectance(0.0, -0.5) == pytest.approx(0.5)
    assert tex.reflectance(0.25, -0.5) == pytest.approx(0.75)
    assert tex.reflectance(-0.9, -0.9) == pytest.approx(0.0)  # edge texel replicated
    assert tex.reflectance(0.0, 0.0) == pytest.approx(0.5)
    assert tex.reflectance(1.2, 0.0) == pytest.approx(0.3)


def test_checkerboard_reflectance_top_left_dark_and_alternating():
    b = Checkerboard(offset_mm=(0.0, 0.0))
    x0, y0 = -b.width_mm / 2 + 1, -b.height_mm / 2 + 1
    assert b.reflectance(x0, y0) == pytest.approx(b.dark)
    assert b.reflectance(x0 + b.square_mm, y0) == pytest.approx(b.light)
    assert b.reflectance(x0 + b.square_mm, y0 + b.square_mm) == pytest.approx(b.dark)
    assert b.reflectance(b.width_mm, 0.0) == pytest.approx(b.background)
