"""sequence_blur(on_error=...) (issue 15.2): one bad frame costs its row, not the run."""

import math
import warnings

import cv2
import numpy as np
import pandas as pd
import pytest

from blurlib import ImageSequence, load_image_folder
from blurlib.analysis.experiment import BLUR_COLUMNS, looming_table, sequence_blur
from blurlib.simulate.patterns import step_edge

N = 7


@pytest.fixture()
def folder(tmp_path):
    """Seven step-edge frames; frame 2 truncated, frame 4 not an image, frame 5 a 4 x 4 PNG."""
    for i in range(N):
        img = step_edge(1.0 + 0.3 * i, (96, 96), theta=0.3, seed=i)
        assert cv2.imwrite(str(tmp_path / f"frame_{i:02d}.png"), img)
    p2 = tmp_path / "frame_02.png"
    p2.write_bytes(p2.read_bytes()[: p2.stat().st_size // 2])
    (tmp_path / "frame_04.png").write_bytes(b"this is not a png")
    assert cv2.imwrite(str(tmp_path / "frame_05.png"), np.full((4, 4), 9, np.uint8))
    return tmp_path


BAD = {2: "truncated PNG", 4: "OpenCV could not decode", 5: "at least 8 x 8"}


def _run(seq, **kw):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        df = sequence_blur(seq, progress=False, on_error="nan", **kw)
    return df, [str(w.message) for w in rec if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("workers", [1, 2])
def test_nan_keeps_every_other_row_and_says_why(folder, workers):
    seq = load_image_folder(folder, range_mm=1000.0 - 20 * np.arange(N))
    df, msgs = _run(seq, workers=workers)
    assert len(df) == N and list(df["frame"]) == list(range(N))
    assert list(df.columns) == ["frame", "range_mm", *BLUR_COLUMNS, "error"]
    for i in range(N):
        row = df.iloc[i]
        if i in BAD:
            assert all(math.isnan(row[c]) for c in BLUR_COLUMNS)
            assert BAD[i] in row["error"]
        else:
            assert row["error"] == "" and math.isfinite(row["blur_mean"])
        assert row["range_mm"] == 1000.0 - 20 * i  # the range is kept on every row
    # one warning per bad frame, naming the frame and its file
    assert len(msgs) == len(BAD)
    for i, m in zip(sorted(BAD), msgs):
        assert f"frame {i} (" in m and f"frame_{i:02d}.png" in m and BAD[i] in m
    # the good rows are exactly what the good frames alone give
    good = [i for i in range(N) if i not in BAD]
    alone = sequence_blur(ImageSequence(paths=[seq.paths[i] for i in good]), progress=False)
    got = df.iloc[good][list(BLUR_COLUMNS)].reset_index(drop=True)
    pd.testing.assert_frame_equal(got, alone[list(BLUR_COLUMNS)], check_dtype=False)


def test_serial_and_workers_give_the_same_table(folder):
    seq = load_image_folder(folder)
    a, _ = _run(seq, workers=1)
    b, _ = _run(seq, workers=2)
    pd.testing.assert_frame_equal(a, b)


def test_a_missing_file_and_invalid_in_memory_frames(tmp_path):
    good = step_edge(2.0, (64, 64), seed=0)
    frames = [good, np.zeros((64, 64, 2), np.uint8), good.astype(bool), good.astype(np.int64) - 300,
              good, "frame.png"]
    df, msgs = _run(ImageSequence(frames=frames))
    assert list(df["error"] == "") == [True, False, False, False, True, False]
    assert "3-D (H, W, 3|4)" in df["error"][1] and "bool" in df["error"][2]
    assert "0..65535" in df["error"][3] and "image file not found" in df["error"][5]  # a str is a path
    assert all("(in memory)" in m for m in msgs) and len(msgs) == 4
    missing = ImageSequence(paths=[tmp_path / "gone.png"])
    df, msgs = _run(missing)
    assert df["error"][0].startswith("FileNotFoundError") and "gone.png" in msgs[0]


def test_raise_is_the_default_and_names_the_frame(folder):
    seq = load_image_folder(folder)
    for workers in (1, 2):
        with pytest.raises(ValueError, match="truncated PNG") as info:
            sequence_blur(seq, progress=False, workers=workers)
        assert any("frame 2" in n and "frame_02.png" in n for n in info.value.__notes__)


def test_looming_table_takes_a_nan_row_as_a_dropped_frame(folder):
    seq = load_image_folder(folder, range_mm=1000.0 - 20 * np.arange(N))
    df, _ = _run(seq)
    tab = looming_table(df, ma_window=3)
    assert not tab["blur_valid"][list(BAD)].any()
    assert np.isnan(tab["looming_raw"][[2, 3, 4, 5, 6]]).all()  # each NaN costs two differences
    assert np.isfinite(tab["looming_raw"][1])


def test_bad_on_error_and_settings_are_errors_not_nan_rows(folder):
    seq = load_image_folder(folder)
    with pytest.raises(ValueError, match=r"on_error must be 'raise' or 'nan', got 'skip'"):
        sequence_blur(seq, on_error="skip")
    with pytest.raises(TypeError, match="on_error"):
        sequence_blur(seq, on_error=True)
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['blok'\]"):
        sequence_blur(seq, on_error="nan", settings={"blok": 8})
