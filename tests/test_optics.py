"""blurlib.simulate.optics: the lens presets against thin-lens numbers worked by hand."""

import math

import pytest

from blurlib.simulate import optics


def test_50mm_preset_hand_worked_thin_lens():
    """50 mm f/2.8 focused at 1 m on 7.4 um pixels.

    A = 50 / 2.8 = 17.857 mm; K = A f s_f / (s_f - f) = 17.857 x 50 x 1000 / 950 = 939.85 mm^2;
    at 800 mm c = 939.85 x (1/800 - 1/1000) = 0.23496 mm = 31.75 px; sigma = 0.5 c / 2 = 7.94 px;
    c_f = K / s_f = 0.93985 mm = 127.0 px.
    """
    assert optics.LENS_50MM.focal_length_mm == 50.0 and optics.LENS_50MM.f_number == 2.8
    assert optics.LENS_PRESETS["50mm"] is optics.LENS_50MM
    cam = optics.paper_camera("50mm", 1000.0)
    assert cam.pixel_pitch_mm == optics.SENSOR_PITCH_MM
    assert optics.aperture_mm(cam.lens) == pytest.approx(17.857, abs=1e-3)
    assert optics.blur_constant_mm2(cam) == pytest.approx(939.85, abs=0.01)
    assert optics.blur_circle_mm(cam, 800.0) == pytest.approx(0.23496, abs=1e-5)
    assert optics.blur_circle_px(cam, 800.0) == pytest.approx(31.75, abs=0.01)
    assert optics.blur_sigma_px(cam, 800.0, include_floor=False) == pytest.approx(7.94, abs=0.01)
    assert optics.blur_sigma_px(cam, 800.0) == pytest.approx(math.hypot(7.938, 0.4), abs=1e-3)
    assert optics.blur_at_infinity_mm(cam) / cam.pixel_pitch_mm == pytest.approx(127.0, abs=0.05)


def test_longer_lens_blur_scales_as_focal_length_squared():
    # same f-number and focus: K = f^2 s_f / (N (s_f - f)), so 50 mm / 25 mm = 4 x 975 / 950
    k25 = optics.blur_constant_mm2(optics.paper_camera("25mm"))
    k50 = optics.blur_constant_mm2(optics.paper_camera("50mm"))
    assert k50 / k25 == pytest.approx(4 * 975 / 950, rel=1e-12)


def test_presets_keep_the_paper_lenses_and_reject_unknown_names():
    assert set(optics.PAPER_LENSES) == {"25mm", "8mm", "4.3mm"}
    assert set(optics.LENS_PRESETS) == {"25mm", "8mm", "4.3mm", "50mm"}
    with pytest.raises(ValueError, match="lens must be one of"):
        optics.paper_camera("85mm")
    with pytest.raises(TypeError, match="lens"):
        optics.paper_camera(50.0)
