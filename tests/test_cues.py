"""Projected-scale cue: matches X m / p on rendered checkerboards, gives looming, refuses bad input."""

import numpy as np
import pandas as pd
import pytest

from blurlib.collision import cues
from blurlib.simulate.camera import Checkerboard, render
from blurlib.collision.looming import looming, true_looming
from blurlib.simulate.optics import magnification, paper_camera


def _expected_px(cam, s):
    return 30.0 * magnification(cam.lens, s) / cam.pixel_pitch_mm


@pytest.mark.parametrize("lens,s", [("25mm", 1000.0), ("25mm", 800.0), ("8mm", 900.0),
                                    ("8mm", 350.0), ("4.3mm", 1000.0), ("4.3mm", 220.0)])
def test_scale_matches_magnification_within_1_percent(lens, s):
    cam = paper_camera(lens)
    img = render(cam, Checkerboard(), s, seed=11).image
    got = cues.projected_scale(img)
    assert abs(got / _expected_px(cam, s) - 1) < 0.01


def test_scale_hand_number_and_whole_frame():
    # 4.3 mm at 1000 mm: m = 4.3 / 995.7, square 30 mm -> 30 * 0.0043186 / 0.0074 = 17.51 px
    cam = paper_camera("4.3mm")
    img = render(cam, Checkerboard(), 1000.0, seed=2).image
    assert cues.projected_scale(img, 1.0) == pytest.approx(17.508, rel=0.01)


def test_scale_nan_when_texture_coarser_than_window():
    cam = paper_camera("25mm")  # square 368 px at 300 mm: one edge line per axis
    img = render(cam, Checkerboard(), 300.0, seed=3).image
    assert np.isnan(cues.projected_scale(img))
    assert np.isnan(cues.projected_scale(np.full((100, 100), 128, np.uint8)))


def test_scale_rgb_equals_grey():
    cam = paper_camera("8mm")
    img = render(cam, Checkerboard(), 600.0, seed=4).image
    rgb = np.repeat(img[..., None], 3, axis=2)
    assert cues.projected_scale(rgb) == pytest.approx(cues.projected_scale(img), abs=1e-12)


def test_looming_from_scale_tracks_true_looming_on_an_approach():
    cam = paper_camera("4.3mm")
    R = np.arange(1000.0, 199.0, -40.0)
    frames = [render(cam, Checkerboard(), float(s), seed=100 + i).image for i, s in enumerate(R)]
    tab = cues.cue_looming_table(cues.sequence_cues(frames, 0.5).assign(range_mm=R), ma_window=1)
    L = tab["looming_scale_raw"].to_numpy()[1:]
    f = cam.lens.focal_length_mm
    exact = true_looming(R - f)[1:]  # the cue is exact for the range from the focal point
    assert np.all(np.isfinite(L))
    assert np.max(np.abs(L / exact - 1)) < 0.05
    assert np.max(np.abs(L - true_looming(R)[1:])) < 0.01
    # area cue, exact discrete form, equals the scale form
    La = looming(tab["area_px2"].to_numpy(), power=2)[1:]
    np.testing.assert_allclose(La, L, rtol=1e-9)


def test_edge_line_positions_subpixel():
    x = np.arange(200.0)
    prof = sum(np.exp(-0.5 * ((x - c) / 2.0) ** 2) for c in (40.3, 90.3, 140.3))
    pos = cues.edge_line_positions(prof)
    np.testing.assert_allclose(pos, [40.3, 90.3, 140.3], atol=0.05)  # centroid of samples: < 0.05 px
    np.testing.assert_allclose(np.diff(pos), 50.0, atol=1e-9)  # same phase, same bias: exact spacing


@pytest.mark.parametrize("bad,exc", [(None, TypeError), ("img", TypeError), (np.zeros(10), ValueError),
                                     (np.zeros((4, 4)), ValueError),
                                     (np.array([["a"] * 9] * 9), TypeError)])
def test_bad_images(bad, exc):
    with pytest.raises(exc, match="image"):
        cues.projected_scale(bad)


def test_bad_arguments():
    img = np.zeros((64, 64))
    with pytest.raises(ValueError, match="window"):
        cues.projected_scale(img, 1.5)
    with pytest.raises(ValueError, match="window"):
        cues.projected_scale(img, (0, 0, 100, 100))
    with pytest.raises(TypeError, match="window"):
        cues.projected_scale(img, "half")
    with pytest.raises(ValueError, match="min_lines"):
        cues.projected_scale(img, min_lines=1)
    with pytest.raises(TypeError, match="min_lines"):
        cues.projected_scale(img, min_lines=2.0)
    with pytest.raises(ValueError, match="rel_threshold"):
        cues.edge_line_positions(np.ones(10), 1.5)
    with pytest.raises(TypeError, match="sequence"):
        cues.sequence_cues("frames")
    with pytest.raises(ValueError, match="scale_px"):
        cues.cue_looming_table(pd.DataFrame({"range_mm": [1.0]}))
    with pytest.raises(TypeError, match="cues"):
        cues.cue_looming_table([1, 2])


def _tables():
    import pandas as pd
    keys = {"lens": ["25mm"] * 3, "test": [1] * 3, "frame": [0, 1, 2]}
    results = pd.DataFrame({**keys, "range_mm": [1000.0, 980.0, 960.0], "blur_valid": [True, False, True],
                            "looming_true": [np.nan, 20 / 980, 20 / 960], "looming_ma": [np.nan, 0.03, 0.04]})
    finite = pd.DataFrame({**keys, "looming_ma": [np.nan, 0.021, 0.022]})
    scale = pd.DataFrame({**keys, "scale_px": [100.0, np.nan, 104.0], "looming_scale_ma": [np.nan, 0.02, 0.021],
                          "looming_area_ma": [np.nan, 0.02, 0.021]})
    return results, finite, scale


def test_compare_cues_masks_each_form_where_its_cue_was_missing():
    from blurlib.collision.cues import compare_cues, cue_errors
    table = compare_cues(*_tables())
    assert list(table["frame"]) == [0, 1, 2]
    # frame 1: blur not valid -> both blur forms NaN; no scale -> scale and area NaN
    assert table.loc[1, ["blur_paper", "blur_finite", "scale", "area"]].isna().all()
    assert table.loc[2, "blur_paper"] == 0.04 and table.loc[2, "scale"] == 0.021
    err = cue_errors(table)
    assert err.loc[("25mm", "scale"), "mae"] == pytest.approx(abs(0.021 - 20 / 960))
    assert err.loc[("25mm", "blur_paper"), "coverage"] == pytest.approx(1 / 3)


def test_compare_cues_rejects_bad_tables():
    from blurlib.collision.cues import compare_cues
    results, finite, scale = _tables()
    with pytest.raises(TypeError, match="finite must be a pandas DataFrame"):
        compare_cues(results, [1], scale)
    with pytest.raises(ValueError, match="scale is missing the columns"):
        compare_cues(results, finite, scale.drop(columns="scale_px"))


def test_fig16_and_fig17_draw_and_return_their_data():
    import pandas as pd
    from blurlib import plotting
    from blurlib.collision.cues import compare_cues
    fig, data = plotting.fig16_looming_cues(compare_cues(*_tables()), ["25mm"], 1)
    assert len(fig.axes) == 1 and len(data) == 3
    logs = pd.DataFrame({"lens": ["8mm"] * 4, "ma_window": [5] * 4, "cue": ["blur"] * 2 + ["scale"] * 2,
                         "range_mm": [1000.0, 980.0] * 2, "looming_true": [0.02, 0.0204] * 2,
                         "looming_ma": [0.02, 0.07, 0.02, 0.03]})
    stops = pd.DataFrame({"lens": ["8mm"] * 2, "ma_window": [5] * 2, "cue": ["blur", "scale"],
                          "stopped": [True, False], "stop_range_mm": [980.0, np.nan]})
    fig, data = plotting.fig17_closed_loop(logs, stops, ["8mm"], 5, 20.0, 300.0)
    assert len(fig.axes) == 1 and len(data) == 4
