"""Closed loop: deterministic for a seed, stops before the wall, absurd R_min stops at once."""

import numpy as np
import pytest

from blurlib.analysis import avoidance
from blurlib.simulate.optics import paper_camera

CAM = paper_camera("4.3mm")
FAST = dict(start_mm=600.0, speed_mm=20.0, r_min_mm=300.0, max_frames=30)


@pytest.mark.slow  # over 5 s
def test_deterministic_for_a_seed():
    a = avoidance.closed_loop_cues(CAM, ("blur", "scale"), seed=5, **FAST)
    b = avoidance.closed_loop_cues(CAM, ("blur", "scale"), seed=5, **FAST)
    for c in a:
        assert a[c] == b[c]
        assert a[c].log.equals(b[c].log)


def test_stops_before_the_wall_and_logs():
    r = avoidance.closed_loop(CAM, "scale", seed=1, **FAST)
    assert r.stopped and not r.crashed
    assert 100.0 <= r.stop_range_mm < 600.0
    assert r.log["warning"].iloc[-1] and not r.log["warning"].iloc[:-1].any()
    assert r.log["looming_ma"].iloc[-1] > r.threshold == pytest.approx(20.0 / 300.0)
    assert r.n_frames == r.stop_frame + 1 == len(r.log)
    np.testing.assert_allclose(r.log["range_mm"], 600.0 - 20.0 * np.arange(r.n_frames))


@pytest.mark.slow  # over 5 s
def test_one_drive_equals_separate_runs():
    both = avoidance.closed_loop_cues(CAM, ("blur", "blur_finite"), offset_px=0.3, seed=2, **FAST)
    one = avoidance.closed_loop(CAM, "blur_finite", offset_px=0.3, seed=2, **FAST)
    assert both["blur_finite"] == one


@pytest.mark.parametrize("cue", avoidance.CUES)
def test_absurd_r_min_stops_as_soon_as_the_filter_is_warm(cue):
    # the monitor warns only once its trailing average holds ma_window looming values (frames
    # 1 .. ma_window: frame 0 has none); an absurd R_min then stops the robot at that frame
    r = avoidance.closed_loop(CAM, cue, offset_px=0.3, seed=3, start_mm=600.0, r_min_mm=1e6, ma_window=5)
    assert r.stopped and r.stop_frame == 5 and r.stop_range_mm == 500.0


def test_never_fires_crashes_at_bumper():
    r = avoidance.closed_loop(CAM, "scale", seed=3, start_mm=300.0, r_min_mm=1.0, bumper_mm=200.0)
    assert not r.stopped and r.crashed and np.isnan(r.stop_range_mm) and r.stop_frame == -1
    assert r.log["range_mm"].iloc[-1] == 200.0


@pytest.mark.parametrize("kw,exc,word", [
    (dict(cues=("sonar",)), ValueError, "cues"), (dict(cues=()), ValueError, "cues"),
    (dict(cues="blur"), TypeError, "cues"), (dict(cues=("blur", "blur")), ValueError, "repeat"),
    (dict(speed_mm=0.0), ValueError, "speed_mm"), (dict(r_min_mm=-1.0), ValueError, "r_min_mm"),
    (dict(offset_px=float("inf")), ValueError, "offset_px"), (dict(offset_px="x"), TypeError, "offset_px"),
    (dict(start_mm=90.0), ValueError, "start_mm"), (dict(bumper_mm=2.0), ValueError, "bumper_mm"),
    (dict(ma_window=0), ValueError, "ma_window"), (dict(max_frames=1.5), TypeError, "max_frames"),
    (dict(seed=-1), TypeError, "seed")])
def test_input_validation(kw, exc, word):
    with pytest.raises(exc, match=word):
        avoidance.closed_loop_cues(CAM, **kw)


def test_bad_camera_and_cue():
    with pytest.raises(TypeError, match="camera"):
        avoidance.closed_loop("4.3mm")
    with pytest.raises(TypeError, match="cue"):
        avoidance.closed_loop(CAM, 3)
