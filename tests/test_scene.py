"""Your own scene at known blurs: ``coverage.load_texture`` on image files,
``coverage.scene_summary`` and ``blurlib scene`` (docs/own-camera.md, "Will it read your scene?")."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pandas as pd
import pytest

from blurlib import cli
from blurlib.analysis import coverage as cov

SWEEP = dict(sigmas=(0.5, 1.0, 2.0, 4.0), psfs=("gaussian",), lines=False, texture=True)


def test_a_photograph_file_loads_as_the_bundled_image_does(tmp_path):
    cam = cov.load_texture("camera")
    cv2.imwrite(str(tmp_path / "cam.png"), cam)
    assert np.array_equal(cov.load_texture(tmp_path / "cam.png"), cam)
    assert np.array_equal(cov.load_texture(str(tmp_path / "cam.png")), cam)
    # 16 bit: the same grey levels x 257 come back as the 8-bit ones; a 12-bit camera's
    # 0-4095 in a 16-bit file fill the range too (not 0-15)
    cv2.imwrite(str(tmp_path / "cam16.png"), cam.astype(np.uint16) * 257)
    assert np.array_equal(cov.load_texture(tmp_path / "cam16.png"), cam)
    cv2.imwrite(str(tmp_path / "cam12.png"), cam.astype(np.uint16) * 16 + 15)
    with pytest.warns(UserWarning, match="16-bit with values up to 4095: read as 12-bit data"):
        assert np.abs(cov.load_texture(tmp_path / "cam12.png").astype(int) - cam).max() <= 1
    # the depth is the whole image's, not the crop's, and alpha does not decide it
    with pytest.warns(UserWarning, match="12-bit"):
        assert np.array_equal(cov.load_texture(tmp_path / "cam12.png", max_side=100),
                              cov.load_texture(tmp_path / "cam12.png")[206:306, 206:306])
    rgba = np.dstack([cam.astype(np.uint16) * 16] * 3 + [np.full(cam.shape, 65535, np.uint16)])
    cv2.imwrite(str(tmp_path / "cam12a.png"), rgba)
    with pytest.warns(UserWarning, match="12-bit"):
        assert np.abs(cov.load_texture(tmp_path / "cam12a.png").astype(int) - cam).max() <= 2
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
    cv2.imwrite(str(tmp_path / "signed.tif"), np.full((200, 200), -5, np.int16))
    with pytest.raises(ValueError, match="holds int16 values: give grey levels as unsigned 8 or 16 bit"):
        cov.load_texture(tmp_path / "signed.tif")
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


def _sweep_rows(texture, ests, structured):
    """Rows as texture_rows gives them: ``ests[patch]`` over sigma 0.5, 1, 2, 4 (truth with
    a 0.5 px floor, so truth != sigma)."""
    sig = np.array([0.5, 1.0, 2.0, 4.0])
    truth = np.sqrt(sig**2 + 0.25)
    return [{"texture": texture, "psf": "gaussian", "sigma": s, "truth": t, "patch": i, "est": e,
             "structured": st} for i, (row, st) in enumerate(zip(ests, structured))
            for s, t, e in zip(sig, truth, row)]


def test_scene_summary_scores_each_target_and_the_scenes_own_blur():
    t = np.sqrt(np.array([0.5, 1.0, 2.0, 4.0]) ** 2 + 0.25)
    own = np.array([1.0, 2.0, 2.0, 2.0])  # the scene's own blur: 1 px at the smallest blur, 2 above
    grows = np.sqrt(t**2 + own**2)
    nan = np.full(4, np.nan)
    df = pd.DataFrame(
        _sweep_rows("short", [grows, grows, nan], [True, True, False])  # ranks right, too few finite
        + _sweep_rows("wrong", [grows[::-1], grows[::-1]], [True, True])  # all finite, ranks reversed
        + _sweep_rows("good", [grows, grows * 1.1, grows], [True, True, True]))
    by_sigma, by_scene = cov.scene_summary(df)
    r = by_scene.set_index("texture")
    assert r.loc["short", "finite"] == pytest.approx(8 / 12) and r.loc["short", "finite_structured"] == 1.0
    assert r.loc["short", "rho_median"] == 1.0 and not r.loc["short", "meets"]
    assert r.loc["wrong", "finite"] == 1.0 and r.loc["wrong", "rho_median"] == -1.0
    assert not r.loc["wrong", "meets"] and r.loc["good", "meets"]
    # the own blur is read at the smallest blur: 1 px, not the 2 px of the others
    assert r.loc["short", "floor_px"] == pytest.approx(1.0)
    assert r.loc["wrong", "floor_px"] == pytest.approx(np.sqrt(grows[-1] ** 2 - t[0] ** 2))
    assert list(by_sigma[by_sigma["texture"] == "short"]["median_est"]) == pytest.approx(list(grows))


def test_scene_summary_scores_a_textured_scene_and_gives_nan_for_a_blank_one(tmp_path):
    by_sigma, by_scene = cov.scene_summary(cov.texture_rows(("camera",), **SWEEP))
    assert list(by_sigma["sigma"]) == [0.5, 1.0, 2.0, 4.0]
    assert by_sigma["median_est"].is_monotonic_increasing
    (r,) = by_scene.itertuples()
    assert r.finite >= cov.SCENE_FINITE and r.rho_median >= cov.SCENE_RHO and r.meets
    assert 0.0 <= r.floor_px < 1.5
    # a blank wall, dark or bright: nothing to read at any blur, and nothing made up; its
    # sensor noise (5 grey levels when bright) is not structure, nor the wall around the
    # print that a wide blur brings into the frame's edge
    for grey, kw in ((120, SWEEP), (255, SWEEP), (255, {**SWEEP, "sigmas": (2.0, 3.0, 4.0, 6.0), "psfs": ("disc",)})):
        cv2.imwrite(str(tmp_path / "wall.png"), np.full((256, 256), grey, np.uint8))
        df = cov.texture_rows((tmp_path / "wall.png",), **kw)
        assert not df["structured"].any() and not np.isfinite(df["est"]).any()
        (w,) = cov.scene_summary(df)[1].itertuples()
        assert w.finite == 0.0 and w.n_patches == 0 and not w.meets
        assert math.isnan(w.rho_median) and math.isnan(w.floor_px) and math.isnan(w.finite_structured)


def test_the_scene_command_prints_the_sweep_and_writes_every_patch(tmp_path, capsys):
    out = tmp_path / "patches.csv"
    rc = cli.main(["scene", "camera", "--sigmas", "0.5,1,2,4", "--psf", "gaussian", "--csv", str(out),
                   "--no-progress"])
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert text.startswith("camera: 512 x 512 px used (of 512 x 512), 16 patches of 64 camera px")
    assert "-> meets the targets for a real scene" in text
    table = pd.read_csv(out)
    ref = cov.texture_rows(("camera",), **SWEEP)
    np.testing.assert_allclose(table["est"], ref["est"], rtol=1e-5)
    # the printed table is scene_summary's: sigma, truth | finite, median, err
    by_sigma, by_scene = cov.scene_summary(ref)
    rows = [ln.replace("%", "").replace("|", "").split() for ln in text.splitlines()
            if ln.strip().startswith("gaussian ")]
    printed = np.array([[float(v) for v in r[1:]] for r in rows])
    want = np.column_stack([by_sigma["sigma"], by_sigma["truth"], 100 * by_sigma["finite"],
                            by_sigma["median_est"], 100 * by_sigma["err"]])
    np.testing.assert_allclose(printed, want, atol=0.051)
    r = by_scene.iloc[0]
    assert (f"{100 * r.finite:.0f} % of the patch estimates finite" in text
            and f"own floor {r.floor_px:.2f} px" in text and f"median {r.rho_median:.2f}" in text)
    # a photograph that cannot be read is reported; the others are still measured
    (tmp_path / "text.png").write_text("not an image")
    rc = cli.main(["scene", str(tmp_path / "text.png"), "camera", "--sigmas", "0.5,1,2,4", "--psf", "gaussian",
                   "--edges-only", "--no-progress"])
    text, err = capsys.readouterr()
    assert rc == cli.EXIT_INPUT
    assert "Traceback" not in err and "text.png: cannot read image" in err
    assert "1 of 2 photographs could not be measured" in err
    assert "camera: 512 x 512 px used" in text and "blur_map(texture=False)" in text
    # a folder for --csv is refused before any work
    assert cli.main(["scene", "camera", "--csv", str(tmp_path), "--no-progress"]) == cli.EXIT_INPUT
    text, err = capsys.readouterr()
    assert text == "" and "is a folder: give a file name" in err


def test_the_scene_command_says_which_of_a_name_and_a_file_it_measures(tmp_path, monkeypatch, capsys):
    (tmp_path / "moon").write_bytes(cv2.imencode(".png", cov.load_texture("camera"))[1].tobytes())
    monkeypatch.chdir(tmp_path)
    assert cli.main(["scene", "moon", "--sigmas", "0.5,1,2,4", "--psf", "gaussian", "--max-side", "256",
                     "--no-progress"]) == 0
    out, err = capsys.readouterr()
    assert "'moon' is the name of an image bundled with scikit-image" in err and "write './moon'" in err
    # ./moon is the file: the camera's photograph, not the moon
    assert cli.main(["scene", "./moon", "--sigmas", "0.5,1,2,4", "--psf", "gaussian", "--max-side", "256",
                     "--no-progress", "--csv", "own.csv"]) == 0
    capsys.readouterr()
    cam = cov.texture_rows(("camera",), **SWEEP, max_side=256)
    np.testing.assert_allclose(pd.read_csv("own.csv")["est"], cam["est"], rtol=1e-5)


def test_the_scene_command_passes_every_option_to_texture_rows(monkeypatch, capsys):
    seen = {}
    real = cov.texture_rows

    def spy(names, sigmas, psfs, **kw):
        seen.update(names=names, sigmas=sigmas, psfs=psfs, **kw)
        return real(names, (0.5, 1.0, 2.0, 4.0), ("gaussian",), lines=False, texture=True, max_side=256)

    monkeypatch.setattr(cov, "texture_rows", spy)
    rc = cli.main(["scene", "coffee", "--sigmas", "0.7,1.4,2.8,5.6", "--psf", "disc", "--own-psf", "--lines",
                   "--edges-only", "--jpeg", "80", "--noise-measured", "--sharpen", "0.5,1.5", "--max-side",
                   "300", "--seed", "4", "--no-progress"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert seen == {"names": ("coffee",), "sigmas": (0.7, 1.4, 2.8, 5.6), "psfs": ("disc",), "seed": 4,
                    "lines": True, "texture": False, "own_psf": True, "jpeg": 80, "measured_noise": True,
                    "sharpen": (0.5, 1.5), "max_side": 300}
    assert out.startswith("coffee: 256 x 256 px used (of 300 x 300)")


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
