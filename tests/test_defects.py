"""A camera's hot, dead and stuck pixels: found from its frames, repaired before measuring.

``blurlib.find_defects`` on moving power-law textures and on dark frames with planted
defects; ``blurlib.repair_defects`` changes only the defects; every estimator that takes
``defects=`` measures exactly the repaired frame; and the repair gives back the coverage
and the texture reading that hot pixels take (docs/own-camera.md, "Hot, dead and stuck
pixels").
"""

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import blurlib
from blurlib import cli
from blurlib.analysis import coverage as cov
from blurlib.analysis.experiment import sequence_blur
from blurlib.estimate.texture.model import power_law_texture

SHAPE = (192, 192)
PROPS = settings(max_examples=25, deadline=None, derandomize=True)


def _defect_pixels(p, seed=5):
    return np.random.default_rng(seed).random(SHAPE) < p


def _frame(sigma, seed, shift=0, defects=None, value=255, add=None):
    """A slope-2 texture (std 30 around grey 128, noise std 1) blurred by ``sigma`` px, cut at
    column ``shift`` of a wider draw (the scene moving), with ``defects`` set to ``value``
    (stuck) or, given ``add``, moved by ``add`` grey levels (warm or cold, not clipped)."""
    t = power_law_texture(2.0, sigma, (SHAPE[0], SHAPE[1] + 80), seed=seed)[:, shift:shift + SHAPE[1]]
    img = 128 + 30 * t / t.std() + np.random.default_rng(seed + 1000).normal(0, 1, SHAPE)
    if defects is not None:
        img[defects] = value if add is None else img[defects] + add
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _moving(defects, value=255, add=None, n=8, sigma=2.0):
    return [_frame(sigma, 40 + k, shift=8 * k, defects=defects, value=value, add=add) for k in range(n)]


# --- finding them --------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, value, add", [("stuck hot", 255, None), ("stuck dead", 0, None),
                                               ("warm", None, 40), ("cold", None, -40)])
def test_defects_are_found_in_moving_frames_and_nothing_else(kind, value, add):
    truth = _defect_pixels(0.003)
    dm = blurlib.find_defects(_moving(truth, value, add))
    assert np.array_equal(dm.mask, truth)
    assert dm.n_frames == 8 and dm.count == int(truth.sum()) and dm.shape == SHAPE
    hot = dm.residual[truth] > 0
    assert hot.all() if kind in ("stuck hot", "warm") else not hot.any()


def test_one_dark_frame_is_enough_and_the_threshold_orders_the_masks():
    rng = np.random.default_rng(3)
    dark = np.clip(np.round(rng.normal(6.0, 1.0, SHAPE)), 0, 255).astype(np.uint8)
    truth = _defect_pixels(0.001, seed=9)
    dark[truth] = np.where(rng.random(int(truth.sum())) < 0.5, 30, 200).astype(np.uint8)
    dm = blurlib.find_defects([dark])
    assert np.array_equal(dm.mask, truth)
    # a higher threshold finds a subset of what a lower one finds
    lo = blurlib.find_defects([dark], threshold=3.0).mask
    hi = blurlib.find_defects([dark], threshold=12.0).mask
    assert (hi <= dm.mask).all() and (dm.mask <= lo).all() and lo.sum() > dm.mask.sum()


def test_a_moving_scene_gives_fewer_false_defects_than_one_frame():
    # a sharp photograph (brick, 0.5 px) without defects: one frame's sharp points stand out,
    # but they move; the median over frames keeps only what stays
    fr = cov.render_texture(cov.load_texture("brick"), 0.5, "gaussian", seed=0).image
    H, W = fr.shape
    crops = [fr[: H - 40, 4 * k: 4 * k + W - 40] for k in range(10)]
    one, many = blurlib.find_defects(crops[:1]).count, blurlib.find_defects(crops).count
    assert one > 50 and many <= one / 20


def _dark(n=1, seed=3, shape=(64, 64), mean=8.0):
    rng = np.random.default_rng(seed)
    return [np.clip(np.round(rng.normal(mean, 1.0, shape)), 0, 255).astype(np.uint8) for _ in range(n)]


@pytest.mark.parametrize("layout", ["corner pair", "2x2", "column", "border row pair"])
def test_pairs_clusters_and_columns_are_found(layout):
    mask = np.zeros((64, 64), bool)
    if layout == "corner pair":
        mask[0, 0] = mask[0, 1] = True
    elif layout == "2x2":
        mask[20:22, 30:32] = True
    elif layout == "column":
        mask[:, 33] = True
    else:
        mask[63, 5:7] = True
    frames = _dark(3)
    for f in frames:
        f[mask] = 200
    assert np.array_equal(blurlib.find_defects(frames).mask, mask)


def test_a_defect_in_one_colour_channel_is_found():
    truth = _defect_pixels(0.003)
    red = truth & (np.arange(SHAPE[1]) < SHAPE[1] // 2)  # red stuck on the left, blue on the right:
    frames = []  # the luminance moves by 0.3 or 0.1 of it, the clipped mask by all of it
    for f in _moving(None):
        rgb = np.repeat(f[..., None], 3, axis=2)
        rgb[red, 0] = 255
        rgb[truth & ~red, 2] = 255
        frames.append(rgb)
    assert np.array_equal(blurlib.find_defects(frames).mask, truth)


def test_a_dark_frame_clipped_at_zero_is_one_frame_enough():
    # most pixels at 0 (mean 0.3, noise std 1 before clipping): the noise is measured with the
    # zeros, not without every pixel next to one
    rng = np.random.default_rng(1)
    truth = rng.random((80, 96)) < 0.005
    dark = np.clip(np.round(rng.normal(0.3, 1.0, (80, 96))), 0, 255).astype(np.uint8)
    dark[truth] = 200
    assert (dark == 0).mean() > 0.5
    assert np.array_equal(blurlib.find_defects([dark]).mask, truth)


def test_a_camera_loop_refilling_one_buffer_is_read_frame_by_frame():
    truth = _defect_pixels(0.003)
    frames = _moving(truth, sigma=0.5)
    buf = np.empty_like(frames[0])

    def camera():
        for f in frames:
            buf[...] = f
            yield buf

    assert np.array_equal(blurlib.find_defects(camera()).mask, blurlib.find_defects(frames).mask)


def test_noiseless_sharp_edges_are_not_defects():
    # a noiseless oblique edge and disc 0.3 px wide, moving: a pixel of an edge lies between
    # its neighbours (a pixel minus its neighbours' median took 189 of them for defects)
    yy, xx = np.mgrid[0:96, 0:96]
    frames = []
    for k in range(5):
        u = (xx - 48 - 1.3 * k) * np.cos(0.4) + (yy - 48) * np.sin(0.4)
        d = np.hypot(yy - 48 - k, xx - 40 - 2 * k)
        img = 40 + 160 / (1 + np.exp(u / 0.3)) + 30 / (1 + np.exp((d - 20) / 0.3))
        frames.append(np.round(img).astype(np.uint8))
    assert blurlib.find_defects(frames[:1]).count <= 10
    assert blurlib.find_defects(frames).count == 0


@pytest.mark.parametrize("frames, exc, words", [
    ([], ValueError, "frames is empty"),
    ([np.zeros((20, 20), np.uint8), np.zeros((20, 21), np.uint8)], ValueError, "frames[1] is 20 x 21"),
    (np.zeros((20, 20), np.uint8), TypeError, "pass [image]"),
    ([np.zeros((2, 20), np.uint8)], ValueError, "at least 3 x 3"),
    ([np.zeros((20, 20), bool)], TypeError, "frames[0]"),
    (None, TypeError, "frames must be a sequence"),
    ("my_frames/", TypeError, "got the path 'my_frames/'"),
])
def test_bad_frames_are_named(frames, exc, words):
    with pytest.raises(exc) as info:
        blurlib.find_defects(frames)
    assert words in str(info.value)


@pytest.mark.parametrize("threshold, exc", [(0, ValueError), (-1.0, ValueError), (float("nan"), ValueError),
                                            (10**400, ValueError), (True, TypeError), ("6", TypeError)])
def test_bad_threshold_is_named(threshold, exc):
    with pytest.raises(exc, match="threshold must be a positive finite number"):
        blurlib.find_defects([np.zeros((20, 20), np.uint8)], threshold=threshold)


# --- repairing them ------------------------------------------------------------------------------
@PROPS
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.5), st.sampled_from(["uint8", "uint16", "float32"]),
       st.sampled_from([1, 3]))
def test_repair_changes_only_defects_and_stays_in_their_range(seed, p, dtype, channels):
    rng = np.random.default_rng(seed)
    shape = (17, 23) + ((channels,) if channels > 1 else ())
    hi = 255 if dtype == "uint8" else 65535 if dtype == "uint16" else 1.0
    img = (rng.random(shape) * hi).astype(dtype)
    mask = rng.random((17, 23)) < p
    mask[0, 0] = False  # at least one good pixel
    out = blurlib.repair_defects(img, mask)
    assert out.dtype == img.dtype and out.shape == img.shape and out is not img
    assert np.array_equal(out[~mask], img[~mask])
    good = img[~mask].reshape(-1, channels)
    rep = out[mask].reshape(-1, channels)
    assert (rep >= good.min(axis=0)).all() and (rep <= good.max(axis=0)).all()


def test_repair_takes_the_median_of_the_good_neighbours_and_fills_a_cluster():
    img = np.random.default_rng(2).integers(0, 200, (7, 7)).astype(np.uint8)
    mask = np.zeros((7, 7), bool)
    mask[3, 3] = mask[2, 2] = True  # a defect next to another: the good seven decide
    good = img[2:5, 2:5].ravel()[[1, 2, 3, 5, 6, 7, 8]].astype(float)
    assert blurlib.repair_defects(img, mask)[3, 3] == np.rint(np.median(good))
    mask[2:5, 2:5] = True  # a 3 x 3 cluster: its edge first, then its centre from the repaired edge
    out = blurlib.repair_defects(img, mask)
    assert np.array_equal(out[~mask], img[~mask]) and out[3, 3] > 0
    flat = np.full((7, 7), 90, np.uint8)
    assert (blurlib.repair_defects(flat, mask) == 90).all()


@pytest.mark.parametrize("defects, exc, words", [
    (np.ones((8, 8), bool), ValueError, "covers every pixel"),
    (np.zeros((8, 9), bool), ValueError, "the image's shape 8 x 8"),
    (np.zeros((8, 8), float), TypeError, "dtype float64"),
    ([[0]], TypeError, "got list"),
    (np.zeros((8, 8, 1), bool), ValueError, "2-D"),
])
def test_bad_masks_are_named(defects, exc, words):
    with pytest.raises(exc) as info:
        blurlib.repair_defects(np.zeros((8, 8), np.uint8), defects)
    assert "defects" in str(info.value) and words in str(info.value)


def test_repair_refuses_what_the_estimator_refuses():
    img, mask = np.zeros((8, 8), np.uint8), np.zeros((8, 8), bool)
    for bad in (img.tolist(), np.ma.masked_array(img, mask), None):
        with pytest.raises(TypeError) as a:
            blurlib.blur_map(bad)
        with pytest.raises(TypeError) as b:
            blurlib.blur_map(bad, defects=mask)
        assert str(a.value) == str(b.value)


def test_a_mask_of_another_shape_is_a_settings_error_whatever_on_error():
    frames = _moving(None, n=2)
    small = np.zeros((50, 50), bool)
    m = blurlib.LoomingMonitor(20.0, 300.0, on_error="nan", defects=small)
    with pytest.raises(ValueError, match="defects is a mask of 50 x 50 px, but frame 0 is 192 x 192"):
        m.update(frames[0])
    seq = blurlib.ImageSequence(paths=[], frames=frames)
    with pytest.raises(ValueError, match="the image's shape 192 x 192"):
        sequence_blur(seq, settings={"defects": small}, on_error="nan", progress=False)
    with pytest.raises(ValueError, match="covers every pixel"):
        blurlib.LoomingMonitor(20.0, 300.0, defects=np.ones((192, 192), bool))


# --- the estimators measure the repaired frame --------------------------------------------------
@pytest.mark.slow  # over 5 s
def test_every_estimator_measures_exactly_the_repaired_frame():
    truth = _defect_pixels(0.003)
    dm = blurlib.find_defects(_moving(truth))
    img = _frame(2.0, 3, defects=truth)
    fixed = blurlib.repair_defects(img, dm)
    a, b = blurlib.blur_map(img, texture=True, defects=dm), blurlib.blur_map(fixed, texture=True)
    assert np.array_equal(a.sigma, b.sigma, equal_nan=True) and np.array_equal(a.status, b.status)
    for _ in range(2):  # the second call takes the window's planned path
        assert blurlib.mean_blur(img, defects=dm.mask) == blurlib.mean_blur(fixed)
    assert blurlib.window_texture(img, defects=dm).sigma == blurlib.window_texture(fixed).sigma
    tracked = blurlib.track_texture([img, img], defects=dm)
    assert np.array_equal(tracked["blur"], blurlib.track_texture([fixed, fixed])["blur"])
    m1 = blurlib.LoomingMonitor(20.0, 300.0, defects=dm.mask)
    m2 = blurlib.LoomingMonitor(20.0, 300.0)
    assert m1.update(img).blur == m2.update(fixed).blur
    with pytest.raises(TypeError, match="defects must be a DefectMap"):
        blurlib.LoomingMonitor(20.0, 300.0, defects="mask.png")
    with pytest.raises(TypeError, match="defects must be a DefectMap"):
        blurlib.TextureTracker(defects=[1, 2])
    masked = blurlib.LoomingMonitor(20.0, 300.0, defects=np.ma.masked_array(dm.mask))
    assert masked.update(img).blur == m2.update(fixed).blur


def test_repair_gives_back_what_hot_pixels_take():
    """0.3 % of the pixels stuck at 255: the estimator loses the blocks near them (clipped);
    repaired, it has the clean frame's coverage."""
    truth = _defect_pixels(0.003)
    dm = blurlib.find_defects(_moving(truth))
    for sigma in (1.0, 2.0):
        clean, hot = _frame(sigma, 3), _frame(sigma, 3, defects=truth)
        valid = {k: blurlib.blur_map(im, texture=True, defects=d).valid.mean()
                 for k, im, d in (("clean", clean, None), ("hot", hot, None), ("repaired", hot, dm))}
        assert valid["hot"] < 0.5 * valid["clean"]
        assert valid["repaired"] == valid["clean"]
    # 1 % of the pixels warm (60 grey levels too bright, not clipped): the texture model's
    # window reads sharper; repaired, as the clean frame
    warm_px = _defect_pixels(0.01)
    clean, warm = _frame(2.0, 3), _frame(2.0, 3, defects=warm_px, add=60)
    s0 = blurlib.window_texture(clean).sigma
    assert blurlib.window_texture(warm).sigma < 0.85 * s0
    dm = blurlib.find_defects(_moving(warm_px, add=60))
    assert np.array_equal(dm.mask, warm_px)
    assert blurlib.window_texture(warm, defects=dm).sigma == pytest.approx(s0, rel=0.05)


# --- the command line ----------------------------------------------------------------------------
def test_cli_defects_writes_the_mask_and_blur_uses_it(tmp_path, capsys):
    truth = _defect_pixels(0.003)
    for k, f in enumerate(_moving(truth)):
        cv2.imwrite(str(tmp_path / f"frame_{k:02d}.png"), f)
    out = tmp_path / "masks" / "defects.png"
    assert cli.main(["defects", str(tmp_path), "--out", str(out)]) == cli.EXIT_OK
    said = capsys.readouterr().out
    assert f"{int(truth.sum())} defective pixels" in said and "0 dead" in said
    mask = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert mask.dtype == np.uint8 and np.array_equal(mask > 0, truth)
    frame = tmp_path / "frame_00.png"
    assert cli.main(["blur", str(frame), "--texture", "--defects", str(out)]) == cli.EXIT_OK
    line = capsys.readouterr().out
    fixed = blurlib.repair_defects(cv2.imread(str(frame), cv2.IMREAD_UNCHANGED), truth)
    assert f"{blurlib.mean_blur(fixed, window=0.5, texture=True):7.3f} px" in line


def test_cli_defects_bad_inputs_are_one_line(tmp_path, capsys):
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((40, 40), np.uint8))
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((10, 10), np.uint8))
    assert cli.main(["defects", str(tmp_path), "--out", str(tmp_path / "d.jpg")]) == cli.EXIT_INPUT
    assert "--out must be a lossless image file" in capsys.readouterr().err
    assert cli.main(["loom", str(tmp_path), "--pattern", "a.png", "--speed", "20", "--r-min", "300",
                     "--defects", str(tmp_path / "small.png"), "--out", str(tmp_path / "o")]) == cli.EXIT_INPUT
    err = capsys.readouterr().err
    assert "--defects mask" in err and "10 x 10 px" in err and "40 x 40 px" in err and "Traceback" not in err
    assert cli.main(["blur", str(tmp_path / "a.png"), "--defects", str(tmp_path / "none.png")]) == cli.EXIT_INPUT
    assert "--defects file not found" in capsys.readouterr().err


def test_cli_defects_reads_one_image_and_replaces_unreadable_frames(tmp_path, capsys):
    truth = _defect_pixels(0.003)
    frames = _moving(truth, n=7)
    for k, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"frame_{k:02d}.png"), f)
    # 6 of 7, evenly spaced: 0, 1, 2, 4, 5, 6; frame 4 is unreadable and frame 3 takes its place
    (tmp_path / "frame_04.png").write_bytes(b"not an image")
    out = tmp_path / "d.png"
    assert cli.main(["defects", str(tmp_path), "--out", str(out), "--max-frames", "6"]) == cli.EXIT_OK
    said = capsys.readouterr()
    assert "from 6 frames" in said.out and "frame_04.png left out" in said.err
    good = [f for k, f in enumerate(frames) if k != 4]
    assert np.array_equal(cv2.imread(str(out), cv2.IMREAD_UNCHANGED) > 0, blurlib.find_defects(good).mask)
    assert cli.main(["defects", str(tmp_path / "frame_00.png"), "--out", str(tmp_path / "one.png")]) == cli.EXIT_OK
    said = capsys.readouterr().out
    assert "from 1 frame of" in said and "fewer than 5 frames" in said


def test_cli_mask_images_read_as_masks_and_fit_psf_sees_the_repair(tmp_path, capsys):
    truth = _defect_pixels(0.003)
    img = _frame(2.0, 3, defects=truth)
    cv2.imwrite(str(tmp_path / "img.png"), img)
    grey = np.where(truth, 255, 0).astype(np.uint8)
    rgba = np.dstack([grey, grey, grey, np.full_like(grey, 255)])  # opaque: alpha is not a defect
    cv2.imwrite(str(tmp_path / "rgba.png"), rgba)
    cv2.imwrite(str(tmp_path / "lossy.jpg"), grey, [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(str(tmp_path / "zero_one.png"), truth.astype(np.uint8))  # 0/1: nonzero is defective
    cv2.imwrite(str(tmp_path / "deep.png"), truth.astype(np.uint16) * 255)  # 16 bit, 0/255
    for name in ("rgba.png", "lossy.jpg", "zero_one.png", "deep.png"):
        assert np.array_equal(cli._frames.read_defects(tmp_path / name), truth), name
    cv2.imwrite(str(tmp_path / "small.png"), grey[:30, :30])
    assert cli.main(["blur", str(tmp_path / "img.png"), "--defects", str(tmp_path / "small.png")]) == cli.EXIT_INPUT
    err = capsys.readouterr().err
    assert "small.png' is 30 x 30 px, but" in err and "img.png' is 192 x 192 px" in err
    assert cli.main(["blur", str(tmp_path / "img.png"), "--fit-psf", "--defects", str(tmp_path / "rgba.png")]) == 0
    table = capsys.readouterr().out.split("smaller fits better):\n")[1]
    fixed = blurlib.repair_defects(img, truth)
    assert table.strip() == blurlib.psf_fit([fixed], models=blurlib.estimate.PSF_NAMES).table().strip()
