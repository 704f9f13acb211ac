"""The teaching helpers: the defocus explorer's numbers and figure, the approach movie and its GIF."""

import hashlib
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from PIL import Image, ImageSequence as PILSequence

from blurlib.simulate import optics
from blurlib import plotting, teaching
from blurlib.io.datasets import ImageSequence
from blurlib.collision.filters import moving_average
from blurlib.collision.looming import true_looming
from blurlib.simulate.patterns import checkerboard

SMALL = {"width_px": 96, "height_px": 64}  # renders in a fraction of a second


# --- explore: the numbers of one state ----------------------------------------------------------
def test_blur_circle_is_the_optics_one_and_the_ray_geometry_agrees():
    for f, n, sf, s in [(25.0, 2.8, 1000.0, 700.0), (8.0, 2.0, 1000.0, 400.0), (50.0, 8.0, 600.0, 2500.0)]:
        v = teaching.explore(focal_length_mm=f, f_number=n, focus_mm=sf, range_mm=s, **SMALL)
        cam = optics.Camera(optics.Lens(f, n), pixel_pitch_mm=optics.SENSOR_PITCH_MM, focus_mm=sf)
        o = v.optics
        assert o["blur_circle_px"] == pytest.approx(optics.blur_circle_px(cam, s), rel=1e-12)
        assert o["sigma_px"] == pytest.approx(optics.blur_sigma_px(cam, s), rel=1e-12)
        # the ray picture: c = A |v - v_f| / v (similar triangles behind the lens)
        ray_c = o["aperture_mm"] * abs(o["image_mm"] - o["sensor_mm"]) / o["image_mm"]
        assert ray_c == pytest.approx(o["blur_circle_mm"], rel=1e-9)
        assert o["side"] == ("near" if s < sf else "far")
        assert v.frame.blur_circle_px == pytest.approx(o["blur_circle_px"], rel=1e-12)


def test_hand_worked_numbers_25mm():
    # f = 25, N = 2.8: A = 8.929 mm; focus 1000 mm: v_f = 25000/975 = 25.641 mm;
    # target 700 mm: v = 17500/675 = 25.926 mm; c = A |v - v_f| / v = 0.0981 mm = 13.26 px.
    o = teaching.explore(**SMALL).optics
    assert o["sensor_mm"] == pytest.approx(25.641026, abs=1e-6)
    assert o["image_mm"] == pytest.approx(25.925926, abs=1e-6)
    assert o["blur_circle_px"] == pytest.approx(13.2589, abs=1e-4)
    assert o["blur_at_infinity_px"] == pytest.approx(8.928571 * 25 / 975 / 0.0074, rel=1e-6)


def test_finite_focus_looming_is_exact_on_both_sides_and_the_paper_form_overestimates():
    v = teaching.explore(focal_length_mm=25.0, f_number=2.8, focus_mm=1000.0, range_mm=700.0, **SMALL)
    c = v.curves
    np.testing.assert_allclose(c["looming_finite"], c["looming_true"], rtol=1e-9, atol=0)
    assert v.optics["looming_finite"] == pytest.approx(20.0 / 700.0, rel=1e-12)
    near = c[(c["range_mm"] < 1000.0 - 40) & (c["range_mm"] > 150.0)]
    assert (near["looming_paper"] > near["looming_true"]).all()
    # the continuous overestimate factor s_f / (s_f - s), approached with a small step
    w = teaching.explore(range_mm=500.0, speed_mm=0.5, **SMALL)
    ratio = w.optics["looming_paper"] / w.optics["looming_true"]
    assert ratio == pytest.approx(1000.0 / (1000.0 - 500.0), rel=2e-3)


def test_at_focus_the_paper_form_has_no_looming():
    o = teaching.explore(range_mm=1000.0, **SMALL).optics
    assert o["blur_circle_px"] == 0.0 and o["side"] == "focus"
    assert math.isnan(o["looming_paper"])  # c = 0: a power-law cue of zero has no looming
    assert o["looming_finite"] == pytest.approx(0.02, rel=1e-12)


def test_f_number_sets_the_depth_of_field():
    dofs = []
    for n in (1.4, 2.8, 5.6, 11.0):
        o = teaching.explore(f_number=n, **SMALL).optics
        dofs.append(o["dof_far_mm"] - o["dof_near_mm"])
    assert all(a < b for a, b in zip(dofs, dofs[1:]))


def test_measured_blur_grows_away_from_focus():
    near = teaching.explore(focal_length_mm=8.0, f_number=2.0, range_mm=350.0, width_px=160, height_px=120)
    mid = teaching.explore(focal_length_mm=8.0, f_number=2.0, range_mm=700.0, width_px=160, height_px=120)
    assert mid.measured.n_valid > 0 and near.measured.n_valid > 0
    assert near.measured.mean > mid.measured.mean


def test_bad_states_name_the_argument():
    with pytest.raises(ValueError, match="range_mm"):
        teaching.DefocusState(range_mm=20.0)  # nearer than f = 25 mm
    with pytest.raises(ValueError, match="focus_mm"):
        teaching.DefocusState(focal_length_mm=50.0, focus_mm=40.0)
    with pytest.raises(TypeError, match="f_number"):
        teaching.DefocusState(f_number="2.8")
    with pytest.raises(ValueError, match="width_px"):
        teaching.DefocusState(width_px=8)
    with pytest.raises(TypeError, match="unknown fields"):
        teaching.explore(focal_mm=25.0)
    with pytest.raises(TypeError, match="state"):
        teaching.explore("25mm")


# --- the explorer figure -------------------------------------------------------------------------
@pytest.mark.parametrize("sliders", [
    {},
    {"focal_length_mm": 4.3, "f_number": 2.0, "range_mm": 300.0},
    {"focal_length_mm": 50.0, "f_number": 16.0, "focus_mm": 500.0, "range_mm": 2000.0},
    {"range_mm": 1000.0},
    {"range_mm": 250.0},  # blur beyond the estimator's range: no valid block
])
def test_explorer_figure_draws_every_panel_for_several_states(sliders, tmp_path):
    fig, data = plotting.defocus_explorer(**sliders, **SMALL)
    try:
        titled = [a for a in fig.axes if a.get_title()]
        assert len(titled) == 6  # ray diagram, blur circle, frame, blur map, blur vs range, looming
        cur = data[data["current"]]
        assert len(cur) == 1
        st = teaching.DefocusState(**{**sliders, **SMALL})
        assert cur["range_mm"].iloc[0] == st.range_mm
        assert cur["blur_circle_px"].iloc[0] == pytest.approx(optics.blur_circle_px(st.camera, st.range_mm),
                                                              rel=1e-12)
        assert len(data) == len(st.approach_mm) + 1
        if not sliders:  # writing the PNG is the slow part: once is enough
            png, csv = plotting.save_figure(fig, data, "fig20_defocus_explorer", tmp_path)
            assert png.stat().st_size > 10_000
            back = pd.read_csv(csv)
            assert list(back.columns) == list(data.columns)
    finally:
        plt.close(fig)


# --- the approach movie ----------------------------------------------------------------------------
def _law_sequence(n=12, shape=(48, 64), square_px=12.0):
    """Frames and an exact finite-focus blur law: sigma = K / R - c_f nearer than focus."""
    R = 600.0 - 20.0 * np.arange(n)
    K, c_f = 1200.0, 1.0
    sigma = K / R - c_f
    frames = [checkerboard(float(s), square_px, shape, seed=i) for i, s in enumerate(sigma)]
    seq = ImageSequence(frames=frames, range_mm=R, name="law")
    blur = pd.DataFrame({"frame": np.arange(n), "range_mm": R, "blur_mean": sigma, "blur_std": 0.01,
                         "blur_median": sigma, "n_valid_blocks": 10, "n_window_blocks": 12,
                         "n_beyond_range": 0})
    return seq, blur, R, c_f


def test_approach_movie_warns_where_the_trailing_average_of_the_true_looming_does():
    seq, blur, R, c_f = _law_sequence()
    m = teaching.approach_movie(seq, r_min_mm=450.0, offset_px=c_f, ma_window=3, every=4, blur=blur)
    np.testing.assert_allclose(m.table["looming_raw"], true_looming(R), rtol=1e-9)
    expect = moving_average(true_looming(R), 3, mode="trailing") > 20.0 / 450.0
    assert m.table["warning"].tolist() == expect.tolist()
    assert m.first_warning == int(np.flatnonzero(expect)[0])
    assert m.threshold == pytest.approx(20.0 / 450.0)
    assert m.speed_mm == 20.0
    # every 4th, the last and the first warning; one image and one blur map each
    assert set(m.shown) == set(range(0, len(R), 4)) | {len(R) - 1, m.first_warning}
    assert len(m.images) == len(m.bmaps) == len(m.shown) == int(m.table["shown"].sum())


def test_approach_movie_paper_form_warns_earlier_than_finite_focus_form():
    seq, blur, R, c_f = _law_sequence()
    paper = teaching.approach_movie(seq, r_min_mm=450.0, offset_px=0.0, ma_window=3, blur=blur)
    finite = teaching.approach_movie(seq, r_min_mm=450.0, offset_px=c_f, ma_window=3, blur=blur)
    assert 0 <= paper.first_warning < finite.first_warning


def test_approach_movie_measures_the_frames_when_no_table_is_given():
    seq, blur, R, c_f = _law_sequence(n=5, shape=(128, 160), square_px=24.0)
    m = teaching.approach_movie(seq, r_min_mm=300.0, every=2)
    np.testing.assert_allclose(m.table["blur_mean"], blur["blur_mean"], rtol=0.05)
    assert m.table["blur_valid"].all()


def test_approach_movie_refuses_bad_input():
    seq, blur, R, c_f = _law_sequence(n=4)
    with pytest.raises(TypeError, match="sequence"):
        teaching.approach_movie(list(seq.frames))
    with pytest.raises(ValueError, match="constant step"):
        teaching.approach_movie(ImageSequence(frames=list(seq.frames), range_mm=[600, 580, 570, 550]),
                                blur=blur)
    with pytest.raises(ValueError, match="range_mm"):
        teaching.approach_movie(ImageSequence(frames=list(seq.frames)), blur=blur)
    with pytest.raises(ValueError, match="one row per frame"):
        teaching.approach_movie(seq, blur=blur.iloc[:3])
    with pytest.raises(ValueError, match="every"):
        teaching.approach_movie(seq, blur=blur, every=0)
    with pytest.raises(ValueError, match="r_min_mm"):
        teaching.approach_movie(seq, blur=blur, r_min_mm=-1.0)


def test_animation_gif_is_byte_identical_across_runs(tmp_path):
    seq, blur, R, c_f = _law_sequence(n=6)
    m = teaching.approach_movie(seq, r_min_mm=500.0, offset_px=c_f, ma_window=2, every=2, blur=blur)
    a = plotting.approach_animation(m, tmp_path / "a.gif", dpi=30, fps=5.0, hold_last_s=1.5)
    b = plotting.approach_animation(m, tmp_path / "b.gif", dpi=30, fps=5.0, hold_last_s=1.5)
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    with Image.open(a) as im:
        frames = list(PILSequence.Iterator(im))
        assert len(frames) == len(m.shown)
        assert im.size == (240, 144)  # 8 x 4.8 in at 30 dpi
        durations = [f.info["duration"] for f in PILSequence.Iterator(im)]
    assert durations[0] == 200 and durations[-1] == 1500


def test_animation_refuses_bad_arguments(tmp_path):
    seq, blur, R, c_f = _law_sequence(n=4)
    m = teaching.approach_movie(seq, blur=blur)
    with pytest.raises(ValueError, match="out_path"):
        plotting.approach_animation(m, tmp_path / "a.mp4")
    with pytest.raises(ValueError, match="colors"):
        plotting.approach_animation(m, tmp_path / "a.gif", colors=1)
    with pytest.raises(ValueError, match="fps"):
        plotting.approach_animation(m, tmp_path / "a.gif", fps=0)
