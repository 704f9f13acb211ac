"""Nothing half-written (issue 15.5): blurlib.io.atomic and make data, really interrupted.

A subprocess renders a tiny approach and is killed with SIGKILL after a few frames; the
sequence must not exist (or the previous complete one must be intact), and a re-run must
give the bytes of an uninterrupted run. An exception injected mid-sequence must leave
nothing either.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from blurlib.io import atomic as _io
from blurlib.analysis import experiment
from blurlib.simulate.camera import Frame
from blurlib.io.datasets import load_synthetic

ROOT = Path(__file__).resolve().parent.parent
#: 3 frames, 2 focus settings: the smallest approach that still renders real frames
TINY = experiment.ApproachConfig(lenses=("25mm",), tests=1, stop_mm=960.0, focus_settings=2)


def _tree(root: Path) -> dict:
    """Every file under ``root`` (hidden ones included) and its bytes."""
    return {q.relative_to(root).as_posix(): q.read_bytes() for q in sorted(root.rglob("*")) if q.is_file()}


_KILLER = textwrap.dedent("""
    import os, signal, sys
    import cv2
    from blurlib.analysis import experiment
    real, n = cv2.imwrite, [0]
    def imwrite(path, img, *a):
        if n[0] == int(sys.argv[2]):
            os.kill(os.getpid(), signal.SIGKILL)  # no cleanup, no finally: a real crash
        n[0] += 1
        return real(path, img, *a)
    cv2.imwrite = imwrite
    config = experiment.ApproachConfig(**{**experiment.ApproachConfig().__dict__,
                                          **eval(sys.argv[3])})
    experiment.make_data(sys.argv[1], config, workers=1, verbose=False)
""")


def _killed_run(root: Path, after_frames: int, config) -> subprocess.CompletedProcess:
    changes = {k: v for k, v in asdict(config).items() if v != getattr(experiment.PAPER, k)}
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", _KILLER, str(root), str(after_frames), repr(changes)],
                          env=env, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """An uninterrupted ``make data`` of TINY (rendered once for the module)."""
    ref = tmp_path_factory.mktemp("uninterrupted")
    experiment.make_data(ref, TINY, workers=1, verbose=False)
    return ref


@pytest.mark.slow  # make_data, in this process and killed in another
def test_make_data_killed_mid_sequence_then_rerun_gives_the_uninterrupted_bytes(tmp_path, uninterrupted):
    ref, root = uninterrupted, tmp_path / "interrupted"
    proc = _killed_run(root, 2, TINY)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    seq = root / "25mm" / "test1"
    # killed after 2 of 3 frames: the frames are in a hidden temporary folder, not at seq
    left = list((root / "25mm").glob(".test1.partial-*"))
    assert len(left) == 1 and len(list(left[0].glob("frame_*.png"))) == 2
    assert not seq.exists() and not (root / _io.MARKER).exists()
    with pytest.raises(FileNotFoundError, match="make data"):
        load_synthetic(root, "25mm", 1)
    # the re-run cleans up and writes exactly what an uninterrupted run writes
    experiment.make_data(root, TINY, workers=1, verbose=False)
    assert _tree(root) == _tree(ref)
    assert _io.is_complete(seq)
    assert json.loads((root / _io.MARKER).read_text())["sequences"] == ["25mm/test1"]


@pytest.mark.slow  # make_data, in this process and killed in another
def test_a_killed_rewrite_keeps_the_previous_complete_sequence(tmp_path, uninterrupted):
    tmp_path = tmp_path / "data"
    shutil.copytree(uninterrupted, tmp_path)
    before = _tree(tmp_path / "25mm" / "test1")
    other = experiment.ApproachConfig(**{**TINY.__dict__, "seed": TINY.seed + 1})
    proc = _killed_run(tmp_path, 1, other)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert _tree(tmp_path / "25mm" / "test1") == before  # the old sequence, whole
    assert _io.is_complete(tmp_path / "25mm" / "test1")
    assert not (tmp_path / _io.MARKER).exists()  # the data set as a whole is not complete


# --- write_sequence: an exception mid-sequence, and its input checks ---------------------------
def _frames(n=3, shape=(24, 32)):
    rng = np.random.default_rng(0)
    return [Frame(image=rng.integers(0, 256, shape).astype(np.uint8), distance_mm=1000.0 - 20 * i,
                  focus_mm=1000.0, blur_circle_px=1.0, sigma_px=0.5, sigma_total_px=0.6, psf="disc",
                  seed=None, magnification=0.01) for i in range(n)]


def _info():
    return {"seed": 1, "lens": "25mm", "test": 1,
            "sweep": pd.DataFrame({"focus_mm": [900.0, 1000.0], "blur_mean": [1.0, 0.9]})}


def test_write_sequence_exception_mid_sequence_leaves_nothing(tmp_path, monkeypatch):
    out = tmp_path / "seq"
    experiment.write_sequence(_frames(), _info(), out)
    before = _tree(out)
    import cv2

    real, n = cv2.imwrite, [0]

    def failing(path, img, *a):
        n[0] += 1
        if n[0] == 2:
            raise RuntimeError("disk pulled out")
        return real(path, img, *a)

    monkeypatch.setattr(cv2, "imwrite", failing)
    with pytest.raises(RuntimeError, match="disk pulled out"):
        experiment.write_sequence(_frames(4), _info(), out)
    assert _tree(out) == before  # the previous sequence, untouched
    assert [q.name for q in tmp_path.iterdir()] == ["seq"]  # no temporary left
    monkeypatch.setattr(cv2, "imwrite", real)
    experiment.write_sequence(_frames(), _info(), out)
    assert _tree(out) == before  # deterministic bytes, marker included


@pytest.mark.parametrize("frames,info,exc,match", [
    ("frames", _info(), TypeError, r"frames must be a sequence"),
    ([], _info(), ValueError, r"at least one frame"),
    ([object()], _info(), ValueError, r"frames\[0\] lacks the fields \['image', .*got a object"),
    (_frames(1), {"seed": 1, "lens": "25mm"}, ValueError,
     r"info is missing the keys \['test', 'sweep'\].*got keys \['seed', 'lens'\]"),
    (_frames(1), [1, 2], TypeError, r"info must be a dict"),
    (_frames(1), {**_info(), "sweep": [1.0]}, TypeError, r"info\['sweep'\] must be a pandas DataFrame"),
])
def test_write_sequence_names_what_is_missing(tmp_path, frames, info, exc, match):
    with pytest.raises(exc, match=match):
        experiment.write_sequence(frames, info, tmp_path / "seq")
    assert not (tmp_path / "seq").exists()


def test_write_sequence_refuses_an_image_png_cannot_hold(tmp_path):
    fr = _frames(2)
    fr[1] = Frame(**{**fr[1].__dict__, "image": fr[1].image.astype(float)})
    with pytest.raises(TypeError, match=r"frames\[1\]\.image must be a uint8 or uint16.*float64"):
        experiment.write_sequence(fr, _info(), tmp_path / "seq")


# --- the helpers ----------------------------------------------------------------------------------
def test_atomic_open_replaces_whole_or_not_at_all(tmp_path):
    p = tmp_path / "table.csv"
    _io.atomic_write_text(p, "a,b\n1,2\n")
    with pytest.raises(ZeroDivisionError):
        with _io.atomic_open(p, "w") as fh:
            fh.write("half a ta")
            1 / 0
    assert p.read_text() == "a,b\n1,2\n"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["table.csv"]
    _io.atomic_write_bytes(p, b"x")
    assert p.read_bytes() == b"x"
    with pytest.raises(ValueError, match="mode"):
        with _io.atomic_open(p, "a"):
            pass
    with pytest.raises(TypeError, match="text must be a str"):
        _io.atomic_write_text(p, b"x")


def test_is_complete_checks_the_marker_against_the_files(tmp_path):
    with _io.atomic_folder(tmp_path / "s") as tmp:
        (tmp / "a.txt").write_text("hello")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.bin").write_bytes(b"\0" * 10)
    s = tmp_path / "s"
    assert _io.is_complete(s)
    marker = json.loads((s / _io.MARKER).read_text())
    assert set(marker["files"]) == {"a.txt", "sub/b.bin"}
    (s / "sub" / "b.bin").write_bytes(b"\0" * 5)  # truncated behind the marker's back
    assert not _io.is_complete(s)
    (s / "sub" / "b.bin").unlink()
    assert not _io.is_complete(s)
    assert not _io.is_complete(tmp_path)  # no marker at all


def test_remove_stale_touches_only_its_own_target(tmp_path):
    (tmp_path / ".test1.partial-1-aa").mkdir()
    (tmp_path / ".test1.old-2-bb").mkdir()
    (tmp_path / ".test2.partial-3-cc").mkdir()
    (tmp_path / ".test1.keep").write_text("")
    removed = _io.remove_stale(tmp_path / "test1")
    assert sorted(q.name for q in removed) == [".test1.old-2-bb", ".test1.partial-1-aa"]
    assert sorted(q.name for q in tmp_path.iterdir()) == [".test1.keep", ".test2.partial-3-cc"]
