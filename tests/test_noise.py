"""The camera's noise given instead of estimated: measure_noise, jpeg_steps, noise= and the CLI.

docs/own-camera.md, "JPEG frames", says why: a JPEG frame's own noise estimate reads far too
low, and large blurs from texture read low with it.
"""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import blurlib
from blurlib import cli
from blurlib.analysis import coverage as cov
from blurlib.analysis.experiment import ImageSequence, sequence_blur
from blurlib.estimate import _window
from blurlib.estimate.texture.model import power_law_texture

SHAPE = (256, 256)
PROPS = settings(max_examples=15, deadline=None, derandomize=True)


def _frame(sigma, seed, noise_seed, noise=1.5, shape=SHAPE, shift=0):
    """A slope-2 texture (std 30 about grey 128) blurred by ``sigma`` px plus white noise of
    std ``noise``; ``shift`` cuts it further right (the scene moving)."""
    t = power_law_texture(2.0, sigma, (shape[0], shape[1] + 64), seed=seed)[:, shift:shift + shape[1]]
    img = 128 + 30 * t / t.std() + np.random.default_rng(noise_seed).normal(0, noise, shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _still(sigma, seed, n=5, quality=None, noise=1.5):
    frames = [_frame(sigma, seed, 100 + k, noise=noise) for k in range(n)]
    return frames if quality is None else [cov.jpeg_round_trip(f, quality) for f in frames]


# --- measure_noise -------------------------------------------------------------------------------
@PROPS
@given(noise=st.floats(0.7, 6.0), sigma=st.sampled_from([1.0, 2.0, 4.0]), seed=st.integers(0, 50))
def test_measured_noise_is_the_white_noise_std_whatever_the_scene(noise, sigma, seed):
    # the scene cancels in the frame-to-frame difference; rounding to whole grey levels adds
    # 1/12 of a level squared
    got = blurlib.measure_noise(_still(sigma, seed, n=4, noise=noise))
    assert got == pytest.approx(math.sqrt(noise**2 + 1.0 / 12.0), rel=0.04)


def test_measured_noise_is_in_the_frames_grey_levels_whatever_the_dtype():
    rng = np.random.default_rng(3)
    scene = np.tile(np.linspace(0.2, 0.8, 200), (150, 1))
    frames = [scene + rng.normal(0, 0.01, scene.shape) for _ in range(4)]
    base = blurlib.measure_noise(frames)
    assert base == pytest.approx(0.01, rel=0.04)
    # a float image far outside FLOAT_SAFE is rescaled inside the estimator by a power of two:
    # the noise comes back in the frames' own units
    assert blurlib.measure_noise([f * 2.0**40 for f in frames]) == pytest.approx(base * 2.0**40, rel=1e-6)
    assert blurlib.measure_noise([f * 1e-9 for f in frames]) == pytest.approx(base * 1e-9, rel=1e-6)
    u16 = [np.clip(np.round(f * 65535), 0, 65535).astype(np.uint16) for f in frames]
    assert blurlib.measure_noise(u16) == pytest.approx(0.01 * 65535, rel=0.04)
    rgb = [np.dstack([f] * 3) for f in _still(2.0, 4, n=3)]
    assert blurlib.measure_noise(rgb) == pytest.approx(blurlib.measure_noise(_still(2.0, 4, n=3)), rel=1e-6)


def test_jpeg_frames_hide_their_noise_from_the_frame_but_not_from_measure_noise():
    for q in (90, 75):
        frames = _still(4.0, 1, quality=q)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", blurlib.JPEGWarning)
            own = blurlib.blur_map(frames[0]).noise_sigma * 255
        measured = blurlib.measure_noise(frames)
        # the compression leaves errors at least as large as the sensor's noise (1.5 + rounding)
        assert measured > 1.5 and own < measured / 3


def test_a_moving_scene_or_too_few_frames_is_said():
    for shift in (1, 6):  # a shift of a pixel or more follows the scene's gradient everywhere
        moving = [_frame(2.0, 5, 200 + k, shift=shift * k) for k in range(4)]
        with pytest.warns(RuntimeWarning, match="3 of 3 pairs of frames moved as a whole"):
            assert math.isnan(blurlib.measure_noise(moving))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # still frames, JPEG or not: no warning
        for q in (None, 90, 50):
            blurlib.measure_noise(_still(4.0, 3, n=3, quality=q))
    # something moving in one corner only
    part = _still(2.0, 5, n=3)
    for k, f in enumerate(part):
        f[:40, :40] = _frame(2.0, 9, 300 + k, shift=8 * k)[:40, :40]
    with pytest.warns(RuntimeWarning, match=r"% changed far more than the rest: left out"):
        # the corner is left out: the rest's noise
        assert blurlib.measure_noise(part) == pytest.approx(blurlib.measure_noise(_still(2.0, 5, n=3)), rel=0.05)
    with pytest.raises(ValueError, match="at least two frames"):
        blurlib.measure_noise([moving[0]])
    with pytest.raises(TypeError, match="got one image of shape"):
        blurlib.measure_noise(moving[0])
    with pytest.raises(TypeError, match="the path"):
        blurlib.measure_noise("frames/")
    with pytest.raises(ValueError, match=r"frames\[1\] is 100 x 256"):
        blurlib.measure_noise([moving[0], moving[1][:100]])
    with pytest.raises(TypeError, match=r"frames\[1\]"):
        blurlib.measure_noise([moving[0], "b.png"])
    with pytest.raises(ValueError, match="scale must be a positive finite number"):
        blurlib.measure_noise(moving, scale=0)
    with pytest.raises(ValueError, match="larger than 10 x 10"):
        blurlib.measure_noise([np.zeros((10, 10), np.uint8)] * 2)
    with pytest.raises(ValueError, match=r"frames\[1\] is 256 x 256 px grey uint16"):
        blurlib.measure_noise([moving[0], moving[1].astype(np.uint16)])
    with pytest.raises(ValueError, match=r"frames\[1\] is 256 x 256 px colour uint8"):
        blurlib.measure_noise([moving[0], np.dstack([moving[1]] * 3)])


def test_clipped_frames_give_nan_and_say_why_and_partly_clipped_ones_a_value():
    white = [np.full((64, 64), 255, np.uint8)] * 3
    with pytest.warns(RuntimeWarning, match="without a pixel far enough from a clipped one"):
        assert math.isnan(blurlib.measure_noise(white))
    frames = _still(2.0, 8, n=4)
    for f in frames:
        f[:, :100] = 255  # a blown-out third of the frame
    assert blurlib.measure_noise(frames) == pytest.approx(math.sqrt(1.5**2 + 1 / 12), rel=0.05)
    with pytest.warns(RuntimeWarning, match="the frames are identical"):
        assert blurlib.measure_noise([frames[0]] * 3) == 0.0
    # grey levels of 1e300 do not overflow (the energies are taken in luminance units)
    huge = [f.astype(np.float64) * 1e300 for f in _still(2.0, 8, n=3)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert blurlib.measure_noise(huge) == pytest.approx(blurlib.measure_noise(_still(2.0, 8, n=3)) * 1e300,
                                                            rel=1e-6)


def test_jpeg_stills_with_unchanging_blocks_do_not_collapse():
    # strongly compressed frames of a blurred scene: most blocks do not change at all from one
    # frame to the next, and the measured noise is still the compression's and the sensor's
    tex = cov.load_texture("rocket")
    raw = [cov.render_texture(tex, 4.0, "gaussian", seed=k).image for k in range(4)]
    base = blurlib.measure_noise(raw)
    for q in (75, 50, 30):
        stored = [cov.jpeg_round_trip(f, q) for f in raw]
        same = np.mean([np.mean(a == b) for a, b in zip(stored[:-1], stored[1:])])
        assert same > 0.5 or q == 75
        assert blurlib.measure_noise(stored) > 0.8 * base


def test_a_bumped_repeated_or_re_exposed_pair_is_left_out_and_said():
    still = _still(2.0, 12, n=6, noise=2.0)
    base = blurlib.measure_noise(still)
    bumped = still[:3] + [_frame(2.0, 12, 500, noise=2.0, shift=3)] + still[3:]  # the camera knocked once
    with pytest.warns(RuntimeWarning, match="2 of 6 pairs of frames moved as a whole"):
        assert blurlib.measure_noise(bumped) == pytest.approx(base, rel=0.05)
    doubled = [f for f in still for _ in range(2)]  # every frame repeated (a frame-rate conversion)
    with pytest.warns(RuntimeWarning, match=r"5 of 11 pairs .*\n?.*|6 of 11 pairs of frames identical"):
        assert blurlib.measure_noise(doubled) == pytest.approx(base, rel=1e-9)
    brighter = still[:2] + [np.clip(np.round(still[2] * 1.26), 0, 255).astype(np.uint8)] + still[3:]
    with pytest.warns(RuntimeWarning, match="of another exposure, gain or light"):
        assert blurlib.measure_noise(brighter) == pytest.approx(base, rel=0.1)


def test_flat_parts_a_jpeg_repeats_do_not_pull_the_noise_down():
    from blurlib.simulate.camera import Checkerboard, render
    from blurlib.simulate.optics import paper_camera

    raw = [render(paper_camera("25mm"), Checkerboard(), 800.0, seed=k).image for k in range(4)]
    base = blurlib.measure_noise(raw)
    for q in (75, 50, 40):  # most of a checkerboard is flat: its blocks repeat from frame to frame
        stored = [cov.jpeg_round_trip(f, q) for f in raw]
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # still frames: no warning either
            assert blurlib.measure_noise(stored) > 0.8 * base, q


def test_an_iterator_of_frames_is_read_frame_by_frame():
    frames = _still(2.0, 6, n=4)
    assert blurlib.measure_noise(iter(frames)) == blurlib.measure_noise(frames)
    assert blurlib.measure_noise(np.stack(frames)) == blurlib.measure_noise(frames)


# --- jpeg_steps ----------------------------------------------------------------------------------
@pytest.mark.parametrize("quality, step", [(95, None), (90, 2), (89, None), (85, None), (75, 6), (50, 11)])
def test_jpeg_frames_are_told_by_their_quantiser(quality, step):
    img = _frame(2.0, 7, 8)
    found = blurlib.jpeg_steps(cov.jpeg_round_trip(img, quality))
    assert found, quality
    # strongly blurred, only the lowest pair shows steps (3 and 4 at quality 85, 2 and 3 at 89)
    assert blurlib.jpeg_steps(cov.jpeg_round_trip(_frame(4.0, 7, 8), quality)) or quality == 95
    if step is not None:  # the IJG table's (0, 1) entry 11, scaled by quality (rounded)
        assert found[(0, 1)] == step
    # a colour frame (4:2:0 chroma), in RGB order (blurlib.read_image) or BGR (cv2.imread)
    t = [power_law_texture(2.0, 2.0, SHAPE, seed=s) for s in (1, 2, 3)]
    colour = np.clip(np.round(np.dstack([128 + 30 * x / x.std() for x in t])), 0, 255).astype(np.uint8)
    bgr = cv2.imdecode(cv2.imencode(".jpg", colour, [cv2.IMWRITE_JPEG_QUALITY, quality])[1], cv2.IMREAD_COLOR)
    assert blurlib.jpeg_steps(bgr) and blurlib.jpeg_steps(bgr[..., ::-1].copy())
    assert blurlib.jpeg_steps(colour) == {}


@PROPS
@given(sigma=st.floats(0.3, 6.0), seed=st.integers(0, 1000), noise=st.sampled_from([0.0, 0.5, 2.0]))
def test_frames_never_compressed_show_no_quantiser(sigma, seed, noise):
    assert blurlib.jpeg_steps(_frame(sigma, seed, seed + 1, noise=noise)) == {}


@pytest.mark.parametrize("noise", [0.0, 0.3, 1.0])
def test_synthetic_patterns_show_no_quantiser(noise):
    from blurlib.simulate import patterns

    for seed in range(6):
        for square in (12, 16, 32):
            board = patterns.checkerboard(1.5, square, (240, 320), noise=noise, seed=seed,
                                          phase=(seed * 0.07 % 1, seed * 0.13 % 1))
            assert blurlib.jpeg_steps(board) == {}, (seed, square)
    for width in (2.0, 4.0, 6.0, 8.0):
        assert blurlib.jpeg_steps(patterns.grating(1.0, width, (240, 320), noise=noise, seed=1)) == {}


def test_no_quantiser_where_it_cannot_be_told():
    from blurlib.simulate.camera import Checkerboard, render
    from blurlib.simulate.optics import paper_camera

    board = render(paper_camera("25mm"), Checkerboard(), 800.0, seed=1, noise=False).image
    assert blurlib.jpeg_steps(board) == {}  # plain squares, aligned or not: no lattice
    assert blurlib.jpeg_steps(np.full((128, 128), 77, np.uint8)) == {}
    assert blurlib.jpeg_steps(_frame(2.0, 1, 2).astype(np.uint16) * 256) == {}  # not 8-bit
    assert blurlib.jpeg_steps(np.zeros((32, 32), np.uint8)) == {}  # too few blocks
    shifted = cov.jpeg_round_trip(_frame(2.0, 1, 2), 75)[3:, 5:]  # cropped off the 8 px grid
    assert blurlib.jpeg_steps(shifted) == {}


# --- noise= in the estimators ----------------------------------------------------------------------
def test_the_measured_noise_restores_the_large_blurs_jpeg_takes():
    for q in (90, 75):
        frames = _still(4.0, 1, quality=q)
        n = blurlib.measure_noise(frames)
        with pytest.warns(blurlib.JPEGWarning, match="looks JPEG-compressed") as seen:
            own = np.nanmedian(blurlib.blur_map(frames[0], texture=True).sigma)
        # it names the caller's line, not blurlib's
        assert {w.filename for w in seen if w.category is blurlib.JPEGWarning} == {__file__}
        with warnings.catch_warnings():
            warnings.simplefilter("error", blurlib.JPEGWarning)  # given: no warning
            given_ = np.nanmedian(blurlib.blur_map(frames[0], texture=True, noise=n).sigma)
        raw = np.nanmedian(blurlib.blur_map(_frame(4.0, 1, 100), texture=True).sigma)
        assert own < 0.9 * raw
        assert given_ == pytest.approx(raw, rel=0.05)


def test_noise_is_used_as_given_on_every_path():
    img = _frame(3.0, 9, 10)
    bm = blurlib.blur_map(img, noise=2.0)
    assert bm.noise_sigma == pytest.approx(2.0 / 255)
    # the estimator's own estimate, given back, is the map without noise= exactly
    own = blurlib.blur_map(img)
    again = blurlib.blur_map(img, noise=own.noise_sigma * 255)
    assert np.array_equal(own.sigma, again.sigma, equal_nan=True)
    # a float image far from [0, 1] takes its noise in its own units (the estimator's
    # power-of-two rescaling is exact: the same map)
    f = img.astype(np.float64) * 2.0**40
    assert np.array_equal(blurlib.blur_map(f * 2.0**10, noise=2.0 * 2.0**50).sigma,
                          blurlib.blur_map(f, noise=2.0 * 2.0**40).sigma, equal_nan=True)
    assert not np.array_equal(blurlib.blur_map(f * 2.0**10, noise=2.0 * 2.0**40).sigma,
                              blurlib.blur_map(f, noise=2.0 * 2.0**40).sigma, equal_nan=True)
    _window._PLANS.clear()
    want = blurlib.blur_map(img, texture=False, noise=2.0).stats(None).mean
    for _ in range(3):  # the second and third calls take the window's planned path
        assert blurlib.mean_blur(img, noise=2.0) == want
    assert blurlib.mean_blur(img, noise=5.0) != want
    tex = blurlib.window_texture(img, noise=2.0)
    assert tex.sigma != blurlib.window_texture(img).sigma
    assert blurlib.track_texture([img], noise=2.0)["blur"][0] == tex.sigma
    assert blurlib.track_texture([img], noise=2.0)["blur"][0] != blurlib.track_texture([img])["blur"][0]
    # lines=True takes mean_blur's whole-map path: the noise in the image's units there too
    big = img.astype(np.float64) * 2.0**40
    assert blurlib.mean_blur(big, lines=True, noise=2.0 * 2.0**40) == \
        blurlib.blur_map(big, lines=True, noise=2.0 * 2.0**40).stats(0.5).mean
    m = blurlib.LoomingMonitor(20.0, 300.0, noise=2.0)
    assert m.update(img).blur == blurlib.mean_blur(img, 0.5, noise=2.0)
    seq = ImageSequence((), frames=[img, img])
    rows = sequence_blur(seq, settings={"noise": 2.0}, workers=2, progress=False)
    assert np.array_equal(rows["blur_mean"], [blurlib.mean_blur(img, 0.5, noise=2.0)] * 2)


def test_a_planned_window_still_warns_when_the_noise_is_not_given():
    frame = cov.jpeg_round_trip(_frame(2.0, 11, 12), 90)
    _window._PLANS.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", blurlib.JPEGWarning)
        for _ in range(2):
            blurlib.mean_blur(frame, noise=1.5)
    with pytest.warns(blurlib.JPEGWarning):
        blurlib.mean_blur(frame)
    # a stream that turns JPEG after its plan was made on frames that are not: told within
    # JPEG_CHECK_EVERY frames
    _window._PLANS.clear()
    png = _frame(2.0, 11, 13)
    with warnings.catch_warnings():
        warnings.simplefilter("error", blurlib.JPEGWarning)
        for _ in range(3):
            blurlib.mean_blur(png)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always", blurlib.JPEGWarning)
        for _ in range(_window.JPEG_CHECK_EVERY):
            blurlib.mean_blur(frame)
    assert sum(w.category is blurlib.JPEGWarning for w in seen) >= 1


@pytest.mark.parametrize("noise, exc", [(-1.0, ValueError), (math.nan, ValueError), (math.inf, ValueError),
                                        (2**2000, ValueError), ("1.5", TypeError), (True, TypeError),
                                        ([1.0], TypeError)])
def test_bad_noise_is_named_everywhere(noise, exc):
    img = _frame(2.0, 1, 2)
    for call in (lambda: blurlib.blur_map(img, noise=noise), lambda: blurlib.mean_blur(img, noise=noise),
                 lambda: blurlib.window_texture(img, noise=noise), lambda: blurlib.TextureTracker(noise=noise),
                 lambda: blurlib.LoomingMonitor(20.0, 300.0, noise=noise),
                 lambda: sequence_blur(ImageSequence((), frames=[img, img]), settings={"noise": noise}, on_error="nan")):
        with pytest.raises(exc, match="noise must be a non-negative"):
            call()


# --- the command line ----------------------------------------------------------------------------
def test_cli_noise_measures_still_frames_and_blur_uses_it(tmp_path, capsys):
    for k, f in enumerate(_still(4.0, 2, n=5)):
        cv2.imwrite(str(tmp_path / f"f{k}.jpg"), f, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert cli.main(["noise", str(tmp_path)]) == cli.EXIT_OK
    out = capsys.readouterr().out
    assert "the frames are JPEG" in out
    value = float(out.split("--noise ")[1].split()[0])
    assert value == pytest.approx(blurlib.measure_noise([cv2.imread(str(tmp_path / f"f{k}.jpg"), 0)
                                                        for k in range(5)]), abs=0.006)
    assert cli.main(["blur", str(tmp_path / "f0.jpg"), "--texture"]) == cli.EXIT_OK
    said = capsys.readouterr()
    assert "warning: the frame looks JPEG-compressed" in said.err
    own = float(said.out.split()[1])
    assert cli.main(["blur", str(tmp_path / "f0.jpg"), "--texture", "--noise", str(value)]) == cli.EXIT_OK
    said = capsys.readouterr()
    assert "JPEG" not in said.err
    assert float(said.out.split()[1]) > own


def test_cli_noise_bad_inputs_are_one_line(tmp_path, capsys):
    cv2.imwrite(str(tmp_path / "a.png"), _frame(2.0, 1, 2))
    assert cli.main(["noise", str(tmp_path / "a.png")]) == cli.EXIT_INPUT
    assert "is one image" in capsys.readouterr().err
    assert cli.main(["noise", str(tmp_path)]) == cli.EXIT_INPUT
    assert "holds 1 frame" in capsys.readouterr().err
    cv2.imwrite(str(tmp_path / "b.png"), _frame(2.0, 1, 2))  # a copy of a.png
    assert cli.main(["noise", str(tmp_path)]) == cli.EXIT_INPUT
    assert "are identical" in capsys.readouterr().err
    (tmp_path / "b.png").unlink()
    assert cli.main(["blur", str(tmp_path / "a.png"), "--noise", "-1"]) == cli.EXIT_USAGE
    assert "--noise" in capsys.readouterr().err
    for k in range(3):
        cv2.imwrite(str(tmp_path / f"m{k}.png"), _frame(2.0, 5, 20 + k, shift=6 * k))
    assert cli.main(["noise", str(tmp_path), "--pattern", "m*.png"]) == cli.EXIT_INPUT
    said = capsys.readouterr()
    assert "pairs of frames moved as a whole" in said.err and "could not be measured" in said.err


def test_cli_noise_warns_of_a_video_codec_that_copies_blocks(tmp_path, capsys):
    frames = _still(2.0, 4, n=6, noise=2.0)
    for fourcc, ext in (("mp4v", ".mp4"), ("MJPG", ".avi")):
        path = tmp_path / f"still{ext}"
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10, SHAPE[::-1], isColor=False)
        assert w.isOpened(), fourcc  # both ship with opencv-python-headless
        for f in frames:
            w.write(f)
        w.release()
        assert cli.main(["noise", str(path)]) == cli.EXIT_OK
        err = capsys.readouterr().err
        assert ("copy unchanged blocks" in err) == (fourcc == "mp4v")
