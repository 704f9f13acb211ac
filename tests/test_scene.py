"""Your own scene at known blurs: ``coverage.load_texture`` on image files,
``coverage.scene_summary`` and ``blurlib scene`` (docs/own-camera.md, "Will it read your scene?")."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from blurlib import cli
from blurlib import coverage as cov

SWEEP = dict(sigmas=(0.5, 1.0, 2.0, 4.0), psfs=("gaussian",), lines=False, texture=True)


def test_a_photograph_file_loads_as_the_bundled_image_does(tmp_path):
    cam = cov.load_texture("camera")
    cv2.imwrite(str(tmp_path / "cam.png"), cam)
    assert np.array_equal(cov.load_texture(tmp_path / "cam.png"), cam)
    assert np.array_equal(cov.load_texture(str(tmp_path / "cam.png")), cam)
    # 16 bit: the same grey levels x 257 come back as the 8-bit ones
    cv2.imwrite(str(tmp_path / "cam16.png"), cam.astype(np.uint16) * 257)
    assert np.array_equal(cov.load_texture(tmp_path / "cam16.png"), cam)
    # colour (stored BGR, read RGB) goes to grey as a bundled colour image does
    import skimage.data
    from skimage.color import rgb2gray
    from skimage.util import img_as_ubyte

    rgb = skimage.data.astronaut()
    cv2.imwrite(str(tmp_path / "astro.png"), rgb[..., ::-1])
    assert np.array_equal(cov.load_texture(tmp_path / "astro.png"), img_as_ubyte(rgb2gray(rgb)))
    assert np.array_equal(cov.load_texture(tmp_path / "astro.png"), cov.load_texture("astronaut"))
    # the centre, at most max_side of each side
    crop = cov.load_texture("coffee", max_side=200)
    full = cov.load_texture("coffee")
    assert crop.shape == (200, 200)
    assert np.array_equal(crop, full[100:300, 200:400])
    assert cov.load_texture("coffee", max_side=5000).shape == full.shape


def test_a_bad_photograph_is_refused_by_name(tmp_path):
    with pytest.raises(FileNotFoundError, match="bundled image .* or an image file, got 'lena'"):
        cov.load_texture("lena")
    with pytest.raises(FileNotFoundError, match="nope.png"):
        cov.load_texture(tmp_path / "nope.png")
    (tmp_path / "text.png").write_text("not an image")
    with pytest.raises(ValueError, match="cannot read image"):
        cov.load_texture(tmp_path / "text.png")
    cv2.imwrite(str(tmp_path / "hot.tif"), np.full((200, 200), 3.0, np.float32))
    with pytest.raises(ValueError, match=r"floats outside \[0, 1\]"):
        cov.load_texture(tmp_path / "hot.tif")
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="max_side must be a positive integer"):
            cov.load_texture("camera", max_side=bad)
    with pytest.raises(TypeError, match="source must be"):
        cov.load_texture(np.zeros((200, 200)))
    cv2.imwrite(str(tmp_path / "small.png"), np.zeros((100, 300), np.uint8))
    with pytest.raises(ValueError, match="300 x 100 px is too small: one 64 px patch of the frame needs 128 x 128"):
        cov.render_texture(cov.load_texture(tmp_path / "small.png"), 1.0)


def test_texture_rows_on_a_file_reads_what_it_reads_on_the_bundled_image(tmp_path):
    cv2.imwrite(str(tmp_path / "cam.png"), cov.load_texture("camera"))
    bundled = cov.texture_rows(("camera",), **SWEEP)
    own = cov.texture_rows((tmp_path / "cam.png",), **SWEEP)
    assert set(own["texture"]) == {str(tmp_path / "cam.png")}
    cols = ["psf", "sigma", "truth", "patch", "est", "structured"]
    pd.testing.assert_frame_equal(own[cols], bundled[cols])


def test_scene_summary_scores_a_textured_scene_and_gives_nan_for_a_blank_one(tmp_path):
    by_sigma, by_scene = cov.scene_summary(cov.texture_rows(("camera",), **SWEEP))
    assert list(by_sigma["sigma"]) == [0.5, 1.0, 2.0, 4.0]
    assert by_sigma["median_est"].is_monotonic_increasing
    (r,) = by_scene.itertuples()
    assert r.finite >= cov.SCENE_FINITE and r.rho_median >= cov.SCENE_RHO and r.meets
    assert 0.0 <= r.floor_px < 1.5 and r.finite_structured >= r.finite - 1e-12
    # a blank wall: nothing to read at any blur, and nothing made up
    cv2.imwrite(str(tmp_path / "wall.png"), np.full((256, 256), 120, np.uint8))
    df = cov.texture_rows((tmp_path / "wall.png",), **SWEEP)
    assert not df["structured"].any() and not np.isfinite(df["est"]).any()
    _, (w,) = cov.scene_summary(df)[0], list(cov.scene_summary(df)[1].itertuples())
    assert w.finite == 0.0 and w.n_patches == 0 and not w.meets
    assert math.isnan(w.rho_median) and math.isnan(w.floor_px) and math.isnan(w.finite_structured)


def test_the_scene_command_prints_the_sweep_and_writes_every_patch(tmp_path, capsys):
    out = tmp_path / "patches.csv"
    rc = cli.main(["scene", "camera", "--sigmas", "0.5,1,2,4", "--psf", "gaussian", "--csv", str(out),
                   "--no-progress"])
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert text.startswith("camera: 512 x 512 px used, 16 patches of 64 camera px")
    assert "-> meets the targets for a real scene" in text
    rows = [ln.split() for ln in text.splitlines() if ln.strip().startswith("gaussian ")]
    assert [float(r[1]) for r in rows] == [0.5, 1.0, 2.0, 4.0]
    table = pd.read_csv(out)
    ref = cov.texture_rows(("camera",), **SWEEP)
    np.testing.assert_allclose(table["est"], ref["est"], rtol=1e-5)
    # a photograph that cannot be read is reported; the others are still measured
    (tmp_path / "text.png").write_text("not an image")
    rc = cli.main(["scene", str(tmp_path / "text.png"), "camera", "--sigmas", "0.5,1,2,4", "--psf", "gaussian",
                   "--edges-only", "--no-progress"])
    text, err = capsys.readouterr()
    assert rc == cli.EXIT_INPUT
    assert "Traceback" not in err and "text.png: cannot read image" in err
    assert "1 of 2 photographs could not be measured" in err
    assert "camera: 512 x 512 px used" in text and "blur_map(texture=False)" in text


@pytest.mark.parametrize("args, fragment", [
    (["--sigmas", "1,2,3"], "argument --sigmas"),
    (["--sigmas", "1,2,-3,4"], "argument --sigmas"),
    (["--jpeg", "101"], "argument --jpeg"),
    (["--sharpen", "1"], "argument --sharpen"),
    (["--max-side", "64"], "argument --max-side"),
])
def test_the_scene_command_refuses_bad_options_in_one_line(args, fragment, capsys):
    assert cli.main(["scene", "camera", *args]) == cli.EXIT_USAGE
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and fragment in err
