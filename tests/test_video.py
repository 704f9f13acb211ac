"""Videos read lazily through OpenCV: the same blur as the frames they were written from."""

import pickle

import cv2
import numpy as np
import pandas as pd
import pytest

import blurlib
from blurlib.analysis import experiment
from blurlib.io.datasets import ImageSequence, VideoFrames, load_video
from blurlib.collision.monitor import LoomingMonitor


def _frames(n=6, h=96, w=128):
    """A sharp checkerboard drifting sideways: content that differs frame to frame."""
    yy, xx = np.mgrid[0:h, 0:w]
    out = []
    for k in range(n):
        board = (((xx + 3 * k) // 16 + yy // 16) % 2).astype(np.float32)
        img = cv2.GaussianBlur(board, (0, 0), 1.0 + 0.2 * k) * 200 + 25
        rgb = np.stack([img, 0.9 * img, 0.8 * img], axis=-1)
        out.append(np.clip(rgb, 0, 255).astype(np.uint8))
    return out


def _write(path, frames, fourcc, fps=12.5):
    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    assert vw.isOpened(), f"this OpenCV cannot write {fourcc}"
    for f in frames:
        vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    vw.release()
    return path


@pytest.fixture(scope="module")
def lossless(tmp_path_factory):
    """FFV1 in AVI is lossless in opencv-python-headless: decoded frames equal the source."""
    frames = _frames()
    return frames, _write(tmp_path_factory.mktemp("video") / "approach.avi", frames, "FFV1")


def test_lossless_video_reads_back_exactly(lossless):
    frames, path = lossless
    seq = load_video(path, range_mm=np.linspace(900, 800, len(frames)))
    assert isinstance(seq, ImageSequence) and isinstance(seq.frames, VideoFrames)
    assert len(seq) == len(frames) == seq.metadata["frame_count"]
    assert seq.metadata["fps"] == pytest.approx(12.5)
    assert seq.metadata["duration_s"] == pytest.approx(len(frames) / 12.5)
    assert (seq.metadata["width"], seq.metadata["height"]) == (128, 96)
    assert seq.name == "approach" and seq.metadata["source"] == str(path)
    for k in (0, 3, 1, 5, -1):  # random access seeks; in order it decodes sequentially
        np.testing.assert_array_equal(seq.frames[k], frames[k])
    for a, b in zip(seq.frames, frames):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(seq.frames[2:4][1], frames[3])
    assert len(seq.frames[::2]) == 3
    grey = load_video(path, grey=True).frames[0]
    assert grey.shape == (96, 128) and grey.dtype == np.uint8


def test_sequence_blur_and_monitor_take_a_video_as_a_folder(lossless, tmp_path):
    frames, path = lossless
    for k, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"frame_{k}.png"), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    folder = blurlib.load_image_folder(tmp_path)
    video = load_video(path)
    want = experiment.sequence_blur(folder, progress=False)
    got = experiment.sequence_blur(video, progress=False)
    pd.testing.assert_frame_equal(got, want)
    assert got["blur_mean"].notna().all()
    # several processes: the parent decodes, workers measure; identical to serial
    pd.testing.assert_frame_equal(experiment.sequence_blur(video, progress=False, workers=2), want)
    mon = LoomingMonitor(speed=10.0, r_min=300.0)
    hist = mon.run(video)
    np.testing.assert_array_equal(hist["blur"], want["blur_mean"])


def test_video_frames_pickle_and_reopen(lossless):
    frames, path = lossless
    vf = load_video(path).frames
    vf[2]
    clone = pickle.loads(pickle.dumps(vf))
    np.testing.assert_array_equal(clone[4], frames[4])
    vf.close()
    np.testing.assert_array_equal(vf[1], frames[1])  # reopens after close
    with pytest.raises(IndexError, match="out of range"):
        vf[len(frames)]
    with pytest.raises(TypeError, match="index"):
        vf["1"]


def test_mjpg_video_is_lossy_but_close(tmp_path):
    frames = _frames(4)
    seq = load_video(_write(tmp_path / "a.avi", frames, "MJPG"))
    assert seq.metadata["fourcc"] == "MJPG" and len(seq) == 4
    err = np.abs(seq.frames[1].astype(float) - frames[1]).mean()
    assert 0 < err < 4.0


def test_unopenable_files_give_a_clear_error(tmp_path):
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"not a video at all " * 200)
    with pytest.raises(ValueError, match="junk.avi"):
        load_video(junk)
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="empty.mp4"):
        load_video(empty)
    with pytest.raises(FileNotFoundError, match="missing.avi"):
        load_video(tmp_path / "missing.avi")
    with pytest.raises(ValueError, match="not a regular file"):
        load_video(tmp_path)
    with pytest.raises(TypeError, match="path"):
        load_video(3)


def test_truncated_video_names_the_frame(tmp_path):
    path = _write(tmp_path / "cut.avi", _frames(8), "MJPG")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.55)])
    try:
        seq = load_video(path)
    except ValueError as exc:  # the container no longer opens: the error names the file
        assert "cut.avi" in str(exc)
        return
    with pytest.raises(ValueError, match=r"frame \d+ of video .*cut.avi"):
        for _ in seq.frames:
            pass
    mon = LoomingMonitor(speed=10.0, r_min=300.0, on_error="nan", history=None)
    with pytest.warns(RuntimeWarning, match="LoomingMonitor: frame"):
        hist = mon.run(seq)
    assert len(hist) == len(seq) and hist["blur"].notna().iloc[0] and hist["blur"].isna().iloc[-1]
    assert "cut.avi" in hist["reason"].iloc[-1]


def test_range_mm_must_match(lossless):
    _, path = lossless
    with pytest.raises(ValueError, match="range_mm"):
        load_video(path, range_mm=[1.0, 2.0])
    with pytest.raises(TypeError, match="grey"):
        load_video(path, grey="yes")
