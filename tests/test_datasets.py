"""Tests of blurlib.io.datasets: the real fpd-xp005 loader, a user's folder, rendered sequences.

The real frames are the sample the repository carries in ``data/fpd-xp005`` (img1 at even Z,
img2 at odd Z, original bytes) or, when ``BLURLIB_FPD_XP005`` points to one, a fuller copy;
they are read in place, never copied. Folder and synthetic-loader tests write their own tiny
images into tmp_path.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from blurlib.io import datasets
from blurlib.io.datasets import (
    FPD_XP005_ENV,
    FPD_XP005_RANGE_OFFSET_MM,
    ImageSequence,
    LazyFrames,
    load_fpd_xp005,
    load_image_folder,
    load_synthetic,
    natural_sort_key,
    read_image,
)

REPO = Path(datasets.__file__).resolve().parents[2]
SAMPLE = REPO / "data" / "fpd-xp005"
#: The frames these tests read: the sample, or the fuller copy the environment points to.
FPD = datasets.fpd_xp005_root()


@pytest.fixture
def no_env(monkeypatch):
    monkeypatch.delenv(FPD_XP005_ENV, raising=False)


# --- helpers -------------------------------------------------------------------------------
def _write_png(path: Path, img: np.ndarray) -> Path:
    """Write ``img`` given in RGB(A) order (OpenCV wants BGR(A))."""
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_RGBA2BGRA)
    assert cv2.imwrite(str(path), img)
    return path


def _frame(i: int, shape=(6, 5, 3)) -> np.ndarray:
    """A small distinct RGB frame: channel c holds 10 i + c, so order and RGB are checkable."""
    img = np.zeros(shape, np.uint8)
    for c in range(shape[2]):
        img[..., c] = 10 * i + c
    return img


def _make_synthetic(root: Path, lens="25mm", test=1, n=4, frame_col=lambda k: str(k)) -> Path:
    folder = root / lens / f"test{test}"
    folder.mkdir(parents=True)
    rows = []
    for k in range(n):
        _write_png(folder / f"frame_{k:03d}.png", _frame(k))
        rows.append(
            {"frame": frame_col(k), "range_mm": 1000 - 100 * k, "focus_mm": 1000,
             "blur_circle_px": 0.5 * k, "sigma_px": 0.4 + 0.1 * k, "seed": 7 + k}
        )
    with open(folder / "metadata.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return folder


# --- read_image ----------------------------------------------------------------------------
def test_read_image_rgb_order(tmp_path):
    img = _frame(3)
    got = read_image(_write_png(tmp_path / "a.png", img))
    assert got.dtype == np.uint8 and got.shape == img.shape
    np.testing.assert_array_equal(got, img)  # R stays in channel 0


def test_read_image_keeps_16_bit(tmp_path):
    img = (np.arange(4 * 5 * 3).reshape(4, 5, 3) * 1000).astype(np.uint16)
    got = read_image(_write_png(tmp_path / "deep.png", img))
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, img)
    grey = np.array([[0, 65535], [1234, 40000]], np.uint16)
    got = read_image(_write_png(tmp_path / "grey16.png", grey))
    assert got.dtype == np.uint16 and got.ndim == 2
    np.testing.assert_array_equal(got, grey)


def test_read_image_keeps_alpha(tmp_path):
    img = _frame(2, shape=(3, 4, 4))
    img[..., 3] = [[0, 50, 100, 255]] * 3
    got = read_image(_write_png(tmp_path / "rgba.png", img))
    assert got.shape == (3, 4, 4)
    np.testing.assert_array_equal(got, img)  # RGBA order, alpha as stored


def test_read_image_missing_file_names_it(tmp_path):
    p = tmp_path / "nope.png"
    with pytest.raises(FileNotFoundError, match="nope.png"):
        read_image(p)


def test_read_image_text_file_named_png(tmp_path):
    p = tmp_path / "notes.png"
    p.write_text("this is not an image\n")
    with pytest.raises(ValueError, match=r"notes\.png.*decode"):
        read_image(p)


def test_read_image_truncated_png(tmp_path):
    rng = np.random.default_rng(0)
    full = _write_png(tmp_path / "full.png", rng.integers(0, 256, (64, 64, 3), dtype=np.uint8))
    data = full.read_bytes()
    cut = tmp_path / "cut.png"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"cut\.png.*truncated"):
        read_image(cut)


def test_read_image_truncated_jpeg(tmp_path):
    rng = np.random.default_rng(1)
    p = tmp_path / "full.jpg"
    assert cv2.imwrite(str(p), rng.integers(0, 256, (64, 64, 3), dtype=np.uint8))
    cut = tmp_path / "cut.jpg"
    cut.write_bytes(p.read_bytes()[:-200])
    with pytest.raises(ValueError, match=r"cut\.jpg.*truncated"):
        read_image(cut)


def test_read_image_empty_file_and_directory(tmp_path):
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.png.*empty"):
        read_image(tmp_path / "empty.png")
    with pytest.raises(ValueError, match="not a regular file"):
        read_image(tmp_path)


# --- LazyFrames and ImageSequence ----------------------------------------------------------
def test_lazy_frames_read_on_access_only(tmp_path, monkeypatch):
    paths = [_write_png(tmp_path / f"f{i}.png", _frame(i)) for i in range(5)]
    calls = []
    real = datasets.read_image
    monkeypatch.setattr(datasets, "read_image", lambda p: calls.append(Path(p).name) or real(p))
    lazy = LazyFrames(paths)
    assert len(lazy) == 5 and calls == []
    np.testing.assert_array_equal(lazy[-1], _frame(4))
    assert calls == ["f4.png"]
    sub = lazy[1:3]
    assert isinstance(sub, LazyFrames) and len(sub) == 2 and len(calls) == 1
    stack = np.stack(list(lazy))
    assert stack.shape == (5, 6, 5, 3) and len(calls) == 6
    np.testing.assert_array_equal(stack[2], _frame(2))
    with pytest.raises(IndexError, match="out of range"):
        lazy[5]
    with pytest.raises(AttributeError):
        lazy.extra = 1


def test_image_sequence_validates_lengths(tmp_path):
    paths = [tmp_path / f"f{i}.png" for i in range(3)]
    with pytest.raises(ValueError, match=r"range_mm has 2 values.*3 frames"):
        ImageSequence(paths=tuple(paths), range_mm=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"z_mm has 4 values"):
        ImageSequence(paths=tuple(paths), z_mm=[1, 2, 3, 4])
    with pytest.raises(ValueError, match="frames has 2 entries but paths has 3"):
        ImageSequence(paths=tuple(paths), frames=[np.zeros((2, 2))] * 2)
    seq = ImageSequence(paths=tuple(paths), range_mm=[3, 2, 1])
    assert seq.range_mm.dtype == float and not seq.range_mm.flags.writeable
    assert seq.settings == {} and seq.z_mm is None and len(seq) == 3
    with pytest.raises(AttributeError):
        seq.name = "other"


def test_image_sequence_in_memory_frames():
    frames = [np.zeros((2, 2)), np.ones((2, 2))]
    seq = ImageSequence(frames=frames, range_mm=[2.0, 1.0], settings={"k": 1})
    assert len(seq) == 2 and seq.paths == () and seq.settings == {"k": 1}


# --- load_image_folder ---------------------------------------------------------------------
def test_natural_sort_key():
    names = ["frame_10.png", "frame_2.png", "Frame_1.png", "frame_100.png", "frame_9.png"]
    assert sorted(names, key=natural_sort_key) == [
        "Frame_1.png", "frame_2.png", "frame_9.png", "frame_10.png", "frame_100.png"]


def test_load_image_folder_natural_order(tmp_path):
    for i in (10, 2, 1, 33):
        _write_png(tmp_path / f"frame_{i}.png", _frame(i % 25))
    (tmp_path / "notes.txt").write_text("ignored")
    seq = load_image_folder(tmp_path, range_mm=[900, 800, 700, 600])
    names = [p.name for p in seq.paths]
    assert names == ["frame_1.png", "frame_2.png", "frame_10.png", "frame_33.png"]
    np.testing.assert_array_equal(seq.frames[2], _frame(10))
    np.testing.assert_array_equal(seq.range_mm, [900, 800, 700, 600])
    assert seq.settings == {} and seq.name == tmp_path.name
    plain = load_image_folder(tmp_path, sort="name")
    names = [p.name for p in plain.paths]
    assert names == ["frame_1.png", "frame_10.png", "frame_2.png", "frame_33.png"]


def test_load_image_folder_pattern_and_settings(tmp_path):
    _write_png(tmp_path / "a_1.png", _frame(1))
    _write_png(tmp_path / "b_1.png", _frame(2))
    seq = load_image_folder(tmp_path, "b_*.png", settings={"sigma_max": 8})
    assert [p.name for p in seq.paths] == ["b_1.png"] and seq.settings == {"sigma_max": 8}
    assert seq.range_mm is None


def test_load_image_folder_range_length_mismatch(tmp_path):
    for i in range(3):
        _write_png(tmp_path / f"f{i}.png", _frame(i))
    with pytest.raises(ValueError, match=r"range_mm has 2 values.*3 files"):
        load_image_folder(tmp_path, range_mm=[1.0, 2.0])


def test_load_image_folder_empty_and_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no files in folder .* match pattern '\*\.png'"):
        load_image_folder(tmp_path)
    missing = tmp_path / "absent"
    with pytest.raises(FileNotFoundError, match="absent"):
        load_image_folder(missing)
    with pytest.raises(ValueError, match="sort must be"):
        load_image_folder(tmp_path, sort="random")


def test_load_image_folder_corrupt_frame_names_file(tmp_path):
    _write_png(tmp_path / "f1.png", _frame(1))
    (tmp_path / "f2.png").write_text("garbage")
    seq = load_image_folder(tmp_path)  # lazy: listing does not read
    seq.frames[0]
    with pytest.raises(ValueError, match=r"f2\.png"):
        seq.frames[1]


# --- load_synthetic ------------------------------------------------------------------------
def test_load_synthetic_reads_folder_and_csv(tmp_path):
    _make_synthetic(tmp_path, n=4)
    seq = load_synthetic(tmp_path, "25mm", 1)
    assert [p.name for p in seq.paths] == [f"frame_{k:03d}.png" for k in range(4)]
    np.testing.assert_array_equal(seq.range_mm, [1000, 900, 800, 700])
    cols = seq.metadata["columns"]
    np.testing.assert_allclose(cols["sigma_px"], [0.4, 0.5, 0.6, 0.7])
    assert cols["seed"].dtype.kind == "i" and list(cols["seed"]) == [7, 8, 9, 10]
    np.testing.assert_array_equal(seq.frames[3], _frame(3))
    assert seq.z_mm is None and seq.settings == {}


@pytest.mark.parametrize("psfs, settings", [(["disc"] * 3, {"psf": "disc"}),
                                            (["gaussian"] * 3, {"psf": "gaussian"}),
                                            (["disc", "gaussian", "disc"], {}), (["moffat"] * 3, {})])
def test_load_synthetic_settings_name_the_rendered_psf(tmp_path, psfs, settings):
    # frames rendered with the disc must be measured with the disc (issue 31: notebooks 01 and
    # 10 read disc frames with the default Gaussian); a mixed or unknown column gives the defaults
    folder = _make_synthetic(tmp_path, n=3)
    rows = (folder / "metadata.csv").read_text().splitlines()
    rows = [rows[0] + ",psf"] + [r + f",{p}" for r, p in zip(rows[1:], psfs)]
    (folder / "metadata.csv").write_text("\n".join(rows) + "\n")
    assert load_synthetic(tmp_path, "25mm", 1).settings == settings


def test_load_synthetic_frame_column_as_file_name(tmp_path):
    _make_synthetic(tmp_path, lens="8mm", test=2, n=3, frame_col=lambda k: f"frame_{k:03d}.png")
    seq = load_synthetic(tmp_path, lens="8mm", test=2)
    assert len(seq) == 3 and seq.paths[0].name == "frame_000.png"


def test_load_synthetic_missing_says_make_data(tmp_path):
    with pytest.raises(FileNotFoundError, match="make data"):
        load_synthetic(tmp_path / "nowhere")
    _make_synthetic(tmp_path, n=2)
    with pytest.raises(FileNotFoundError, match=r"Available: 25mm/test1.*make data"):
        load_synthetic(tmp_path, "25mm", test=3)
    (tmp_path / "25mm" / "test1" / "metadata.csv").unlink()
    with pytest.raises(FileNotFoundError, match=r"metadata\.csv.*make data"):
        load_synthetic(tmp_path)


def test_load_synthetic_relative_root_is_repo_relative(tmp_path, monkeypatch):
    _make_synthetic(tmp_path / "data" / "synthetic", n=2)
    monkeypatch.setattr(datasets, "_REPO_ROOT", tmp_path)
    monkeypatch.chdir(tmp_path / "data")  # e.g. running from notebooks/
    assert len(load_synthetic()) == 2


def test_load_synthetic_bad_csv(tmp_path):
    folder = _make_synthetic(tmp_path, n=2)
    (folder / "metadata.csv").write_text("frame,range_mm\n0,1000\n1,900\n")
    with pytest.raises(ValueError, match=r"lacks column.*sigma_px"):
        load_synthetic(tmp_path)
    folder2 = _make_synthetic(tmp_path, test=2, n=2)
    (folder2 / "frame_001.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"\[1\]"):
        load_synthetic(tmp_path, test=2)
    with pytest.raises(ValueError, match="test must be an integer >= 1"):
        load_synthetic(tmp_path, test=0)


# --- load_fpd_xp005: the real frames, read in place ------------------------------------------
def test_fpd_layout_and_approach_order():
    seq = load_fpd_xp005(FPD, usable_only=False)
    assert len(seq) >= 58
    assert np.all(np.diff(seq.z_mm) < 0) and np.all(np.diff(seq.range_mm) < 0)
    assert seq.z_mm[0] == 20 and set(seq.z_mm) <= set(range(-110, 21))
    np.testing.assert_allclose(seq.range_mm, seq.z_mm + FPD_XP005_RANGE_OFFSET_MM)
    np.testing.assert_allclose(seq.range_mm[0], 126.1)
    assert seq.paths[0].name == "XP005_Z20X0Y0@1#1.jpg"
    assert seq.metadata["licence"] == "MIT" and "firepick1" in seq.metadata["copyright"]
    assert "fpd-vision" in seq.metadata["source"] and seq.settings == {}


def test_repository_sample_is_original_bytes_and_documented_split(no_env):
    """data/fpd-xp005 holds img1 at even Z and img2 at odd Z of the usable sweep, unchanged."""
    import hashlib

    assert datasets.fpd_xp005_root() == SAMPLE  # found without anything beside the clone
    sums = {}
    for line in (SAMPLE / "SHA256SUMS").read_text().splitlines():
        digest, name = line.split(maxsplit=1)
        sums[name] = digest
    jpgs = sorted(str(q.relative_to(SAMPLE)) for q in (SAMPLE / "img").rglob("*.jpg"))
    sample_jpgs = [j for j in jpgs if j in sums]
    assert len(sums) == 116 and len(sample_jpgs) == 116  # a fetch may add more beside them
    for name, digest in sums.items():
        assert hashlib.sha256((SAMPLE / name).read_bytes()).hexdigest() == digest, name
    z1 = {int(re.search(r"_Z(-?\d+)X", n).group(1)) for n in sums if "/img1/" in n}
    z2 = {int(re.search(r"_Z(-?\d+)X", n).group(1)) for n in sums if "/img2/" in n}
    assert z1 == set(range(-94, 21, 2)) and z2 == set(range(-95, 20, 2))
    assert (SAMPLE / "LICENSE").read_text().startswith("The MIT License")
    assert (SAMPLE / "SOURCE-README.md").is_file() and (SAMPLE / "img/rep1/img1/gridx.csv").is_file()
    assert datasets.fpd_xp005_frames(SAMPLE) in ([1, 2], [1, 2, 3])
    total = sum((SAMPLE / n).stat().st_size for n in sums)
    assert total < 15e6  # the size cap, with room for LICENSE and READMEs


def test_fpd_usable_only_drops_dark_frames(no_env):
    seq = load_fpd_xp005(FPD)
    assert seq.z_mm.min() >= -95 and seq.z_mm.max() == 20
    assert np.all(seq.range_mm > 0)
    everything = load_fpd_xp005(FPD, usable_only=False)
    assert set(everything.z_mm) - set(seq.z_mm) == {z for z in everything.z_mm if z < -95}


def test_fpd_usable_only_drops_dark_frames_on_a_fake_sweep(tmp_path, no_env):
    """Frames below Z = -95 are dropped (the real ones are nearly black: data README)."""
    d = tmp_path / "img" / "rep1" / "img1"
    d.mkdir(parents=True)
    for z in (3, -95, -96, -110):
        assert cv2.imwrite(str(d / f"XP005_Z{z}X0Y0@1#1.jpg"), np.full((8, 8, 3), 90, np.uint8))
    np.testing.assert_array_equal(load_fpd_xp005(tmp_path).z_mm, [3, -95])
    np.testing.assert_array_equal(load_fpd_xp005(tmp_path, usable_only=False).z_mm, [3, -95, -96, -110])


def test_fpd_frames_are_lazy_uint8_rgb(no_env, monkeypatch):
    seq = load_fpd_xp005(FPD)
    assert isinstance(seq.frames, LazyFrames)
    held = [getattr(seq.frames, s) for s in LazyFrames.__slots__]
    assert not any(isinstance(v, np.ndarray) for v in held)
    calls = []
    real = datasets.read_image
    monkeypatch.setattr(datasets, "read_image", lambda p: calls.append(p) or real(p))
    img = seq.frames[50]
    assert len(calls) == 1
    assert img.dtype == np.uint8 and img.shape == (400, 400, 3)
    # RGB order: identical to OpenCV's BGR read, reversed
    bgr = cv2.imread(str(seq.paths[50]), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(img, bgr[..., ::-1])


def test_fpd_frame_folders_hold_their_own_exposures(no_env):
    frames = datasets.fpd_xp005_frames(FPD)
    seqs = [load_fpd_xp005(FPD, frame=n) for n in frames]
    for n, s in zip(frames, seqs):
        assert len(s) >= 58 and s.paths[0].parent.name == f"img{n}"
        assert all(p.name.endswith(f"#{n}.jpg") for p in s.paths)
    # neighbouring positions in two folders show the same scene, separately exposed
    a = seqs[0].frames[int(np.argmin(np.abs(seqs[0].z_mm + 30)))].astype(float)
    b = seqs[1].frames[int(np.argmin(np.abs(seqs[1].z_mm + 30)))].astype(float)
    assert 0 < np.abs(a - b).mean() < 20


def test_fpd_grid_pitch_follows_pinhole_fit(no_env):
    seq = load_fpd_xp005(FPD)
    pitch = seq.metadata["grid_pitch_px"]
    ok = np.isfinite(pitch)
    assert ok.sum() >= 24  # gridx.csv covers Z = -10 ... -58; the sample's img1 every second Z
    pred = datasets.FPD_XP005_PINHOLE_K_PX_MM / seq.range_mm[ok]
    assert np.max(np.abs(pitch[ok] / pred - 1)) < 0.03  # README: largest residual 2.3 %


def test_fpd_env_var_and_argument_precedence(monkeypatch, tmp_path):
    monkeypatch.setenv(FPD_XP005_ENV, str(FPD))
    monkeypatch.setattr(datasets, "_REPO_ROOT", tmp_path / "repo")  # no repository copy
    seq = load_fpd_xp005()
    assert seq.metadata["root"] == str(FPD) and len(seq) >= 58
    # an explicit argument beats the environment variable
    monkeypatch.setenv(FPD_XP005_ENV, str(tmp_path / "elsewhere"))
    assert len(load_fpd_xp005(FPD)) == len(seq)
    # a wrong environment variable is reported, not silently skipped
    with pytest.raises(FileNotFoundError, match=rf"{FPD_XP005_ENV}=.*elsewhere.*make data-real"):
        load_fpd_xp005()


def test_fpd_never_looks_beside_the_repository(monkeypatch, tmp_path, no_env):
    """A copy in ../shared next to the repository is not found: only the repository's own."""
    fake = tmp_path / "shared" / "data" / "fpd-xp005" / "img" / "rep1" / "img1"
    fake.mkdir(parents=True)
    assert cv2.imwrite(str(fake / "XP005_Z0X0Y0@1#1.jpg"), np.full((8, 8, 3), 90, np.uint8))
    monkeypatch.setattr(datasets, "_REPO_ROOT", tmp_path / "repo")
    with pytest.raises(FileNotFoundError):
        load_fpd_xp005()


def test_fpd_rep_and_frame_validation(no_env):
    with pytest.raises(FileNotFoundError, match=r"rep=2.*available reps: \[1\]"):
        load_fpd_xp005(FPD, rep=2)
    with pytest.raises(ValueError, match=r"frame must be in 1\.\.3.*4"):
        load_fpd_xp005(FPD, frame=4)
    with pytest.raises(ValueError, match="rep must be an int >= 1"):
        load_fpd_xp005(FPD, rep=0)
    with pytest.raises(TypeError, match="frame must be an int >= 1"):
        load_fpd_xp005(FPD, frame=1.0)


def test_fpd_missing_root_says_make_data_real(monkeypatch, tmp_path, no_env):
    monkeypatch.setattr(datasets, "_REPO_ROOT", tmp_path / "repo")
    with pytest.raises(FileNotFoundError) as err:
        load_fpd_xp005()
    msg = str(err.value)
    assert "make data-real" in msg and FPD_XP005_ENV in msg
    assert "shared" not in msg
    assert str(tmp_path / "repo" / "data" / "fpd-xp005") in msg
    with pytest.raises(FileNotFoundError, match=r"nowhere.*make data-real"):
        load_fpd_xp005(tmp_path / "nowhere")


def test_fpd_reads_any_rep_layout(tmp_path, no_env):
    """Any repetition folder is read: a tiny fake rep2 of 8x8 JPEGs written to tmp_path."""
    for n in (1, 2, 3):
        d = tmp_path / "img" / "rep2" / f"img{n}"
        d.mkdir(parents=True)
        for z in (5, -3, 0, -100):
            grey = np.full((8, 8, 3), 128, np.uint8)
            assert cv2.imwrite(str(d / f"XP005_Z{z}X0Y0@2#{n}.jpg"), grey)
    seq = load_fpd_xp005(tmp_path, rep=2, frame=2)
    np.testing.assert_array_equal(seq.z_mm, [5, 0, -3])
    assert np.isnan(seq.metadata["grid_pitch_px"]).all()
    with pytest.raises(FileNotFoundError, match=r"available reps: \[2\]"):
        load_fpd_xp005(tmp_path, rep=1)
