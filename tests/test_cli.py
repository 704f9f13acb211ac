"""The command line, run as a user runs it: ``python -m blurlib`` and the ``blurlib`` script.

One short simulated approach (4 VGA frames, a 2-setting hand focus) is rendered once per
session and shared; every bad input runs as its own process, all started together.
"""

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

import blurlib
from blurlib.collision.monitor import warmed_up
from blurlib import cli
from blurlib.io.atomic import MARKER, is_complete
from blurlib.analysis.experiment import looming_table, sequence_blur

# a short approach: 1000, 960, 920, 880 mm
SIM_ARGS = ["--lens", "25mm", "--start-mm", "1000", "--stop-mm", "880", "--step-mm", "40",
            "--focus-settings", "2", "--seed", "7"]
SCRIPT = Path(sys.executable).with_name("blurlib")
ENV = {**os.environ, "MPLBACKEND": "Agg", "PYTHONWARNINGS": ""}


def run(*args, script=False, cwd=None):
    """Run the command line in a new process; returns the CompletedProcess (text)."""
    cmd = [str(SCRIPT)] if script else [sys.executable, "-m", "blurlib"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, env=ENV,
                          cwd=cwd, timeout=600)


def start(*args):
    cmd = [sys.executable, "-m", "blurlib"] + [str(a) for a in args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    res = run("simulate", *SIM_ARGS, "--out", out)
    assert res.returncode == 0, res.stderr
    return out, res


# --- simulate -----------------------------------------------------------------------------------
def test_simulate_writes_frames_and_metadata(run_dir):
    out, res = run_dir
    assert res.stderr == ""  # no progress bar when stderr is not a terminal, no warning
    assert "4 frames from 1000 mm to 880 mm" in res.stdout
    meta = pd.read_csv(out / "metadata.csv")
    assert list(meta["frame"]) == [f"frame_{i:03d}.png" for i in range(4)]
    assert np.allclose(meta["range_mm"], [1000, 960, 920, 880])
    assert (meta["lens"] == "25mm").all() and (meta["test"] == 1).all()
    for name in meta["frame"]:
        img = blurlib.read_image(out / name)
        assert img.shape == (480, 640) and img.dtype == np.uint8
    assert len(pd.read_csv(out / "focus_sweep.csv")) == 2
    # the frames, the two tables and write_sequence's completeness marker, which checks them
    assert sorted(p.name for p in out.iterdir()) == sorted([*meta["frame"], "metadata.csv", "focus_sweep.csv",
                                                            MARKER])
    assert is_complete(out)


def test_simulate_rerun_after_interruption_gives_the_same_bytes(run_dir, tmp_path):
    """A re-run over a damaged folder (a truncated frame, a stale extra frame) restores it."""
    ref, _ = run_dir
    out = tmp_path / "again"
    shutil.copytree(ref, out)
    (out / "frame_002.png").write_bytes((ref / "frame_002.png").read_bytes()[:1000])
    shutil.copy(ref / "frame_000.png", out / "frame_007.png")
    (out / "metadata.csv").unlink()
    res = run("simulate", *SIM_ARGS, "--out", out, script=SCRIPT.exists())
    assert res.returncode == 0, res.stderr
    assert "removed 1 stale frames" in res.stdout
    names = sorted(p.name for p in ref.iterdir())
    assert sorted(p.name for p in out.iterdir()) == names  # no temporary file left behind
    for name in names:
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    assert not list(tmp_path.glob(".again*"))
    assert is_complete(out)


# --- blur ---------------------------------------------------------------------------------------
@pytest.mark.slow  # over 5 s
def test_blur_prints_one_line_per_image_and_writes_the_table_and_maps(run_dir, tmp_path):
    out, _ = run_dir
    flat = tmp_path / "flat.png"
    cv2.imwrite(str(flat), np.full((96, 128), 120, np.uint8))
    images = [out / "frame_000.png", out / "frame_003.png", flat]
    res = run("blur", *images, "--window", "0.8", "--csv", tmp_path / "b.csv", "--map-png",
              tmp_path / "map.png")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 3
    table = pd.read_csv(tmp_path / "b.csv")
    assert list(table["image"]) == [str(p) for p in images]
    for line, p in zip(lines[:2], images[:2]):
        st = blurlib.blur_map(blurlib.read_image(p)).stats(0.8)
        assert line.startswith(str(p))
        assert f"{st.mean:.3f} px" in line and f"{st.n_valid}/{st.n_blocks} valid blocks" in line
        row = table[table["image"] == str(p)].iloc[0]
        assert row["blur_mean_px"] == pytest.approx(st.mean, rel=1e-5)
        assert row["n_valid_blocks"] == st.n_valid
    # the far frame is sharper than the near one (the approach leaves focus)
    assert table["blur_mean_px"][0] < table["blur_mean_px"][1]
    # a flat image has no edge: NaN and the reason, not a number and not a crash
    assert "nan px" in lines[2] and "NO_EDGE" in lines[2]
    assert np.isnan(table["blur_mean_px"][2]) and "NO_EDGE" in table["reason"][2]
    for p in images:
        png = tmp_path / f"map_{p.stem}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert res.stderr == ""


def test_blur_goes_on_after_an_unreadable_image_and_exits_1(run_dir, tmp_path, capsys):
    out, _ = run_dir
    bad = tmp_path / "notes.png"
    bad.write_text("not an image")
    assert cli.main(["blur", str(bad), str(out / "frame_001.png")]) == cli.EXIT_INPUT
    stdout, stderr = capsys.readouterr()
    assert stdout.count("valid blocks") == 1  # the good image is still measured
    err = stderr.splitlines()
    assert err[0].startswith("blurlib: error: cannot read image") and "notes.png" in err[0]
    assert err[1] == "blurlib: error: 1 of 2 images could not be measured"


# --- loom ---------------------------------------------------------------------------------------
def _offline(folder, window=0.5, ma_window=15):
    seq = blurlib.load_image_folder(folder, "frame_*.png")
    return looming_table(sequence_blur(seq, window=window), ma_window=ma_window, ma_mode="trailing")


def test_loom_on_a_folder_gives_the_offline_numbers_and_the_first_warning(run_dir, tmp_path):
    out, _ = run_dir
    res = run("loom", out, "--speed", "40", "--r-min", "100000", "--ma-window", "3", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "looming.csv")
    for col in ("frame", "blur_mean", "looming_raw", "looming_ma", "warning", "range_mm", "looming_true"):
        assert col in table
    ref = _offline(out, ma_window=3)
    np.testing.assert_allclose(table["blur_mean"], ref["blur_mean"], rtol=1e-8)
    np.testing.assert_allclose(table["looming_raw"], ref["looming_raw"], rtol=1e-8, equal_nan=True)
    np.testing.assert_allclose(table["looming_ma"], ref["looming_ma"], rtol=1e-8, equal_nan=True)
    # no warning while the average fills (issue 28): the monitor's warm-up, offline
    ready = warmed_up(ref["looming_raw"].to_numpy(), 3)
    warn = blurlib.collision_warning(ref["looming_ma"].to_numpy(), 40.0, 100000.0) & ready
    assert list(table["warning"]) == list(warn) and list(table["warming_up"]) == list(~ready)
    np.testing.assert_allclose(table["looming_true"][1:], 40.0 / table["range_mm"][1:], rtol=1e-9)
    assert warn.any(), "threshold 4e-4 per frame: the approach's blur growth must exceed it"
    k = int(np.argmax(warn))
    assert f"warning first fires at frame {k} (frame_{k:03d}.png, true range" in res.stdout
    assert "skipped 0 frames" in res.stdout
    assert (tmp_path / "looming.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_loom_turns_an_unreadable_frame_into_a_nan_row(run_dir, tmp_path):
    out, _ = run_dir
    src = tmp_path / "frames"
    shutil.copytree(out, src)
    (src / "frame_001.png").write_bytes(b"broken")
    res = run("loom", src, "--pattern", "frame_*.png", "--speed", "20", "--r-min", "1",
              "--out", tmp_path / "o")
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "o" / "looming.csv")
    assert len(table) == 4
    assert np.isnan(table["blur_mean"][1]) and "frame_001.png" in table["reason"][1]
    assert table["looming_raw"][1:3].isna().all()  # a dropped frame costs two looming values
    assert np.isfinite(table["blur_mean"][[0, 2, 3]]).all()
    assert "warning never fires" in res.stdout  # threshold 20 per frame
    assert "skipped 1 unreadable frame (NaN rows): frame_001.png" in res.stdout
    assert "Traceback" not in res.stderr
    # the offline pipeline with on_error="nan" gives the same rows
    seq = blurlib.load_image_folder(src, "frame_*.png")
    with pytest.warns(RuntimeWarning, match="frame 1"):
        ref = looming_table(sequence_blur(seq, on_error="nan"), ma_mode="trailing")
    for col in ("blur_mean", "looming_raw", "looming_ma"):
        np.testing.assert_allclose(table[col], ref[col], rtol=1e-8, equal_nan=True)


def test_loom_reads_a_video(run_dir, tmp_path):
    out, _ = run_dir
    video = tmp_path / "approach.avi"
    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"FFV1"), 10.0, (640, 480), False)
    assert w.isOpened()
    for i in range(4):
        w.write(cv2.imread(str(out / f"frame_{i:03d}.png"), cv2.IMREAD_GRAYSCALE))
    w.release()
    res = run("loom", video, "--speed", "40", "--r-min", "100000", "--ma-window", "3", "--out", tmp_path)
    assert res.returncode == 0, res.stderr
    table = pd.read_csv(tmp_path / "looming.csv")
    seq = blurlib.load_video(video)
    ref = looming_table(sequence_blur(seq), ma_window=3, ma_mode="trailing")
    np.testing.assert_allclose(table["looming_ma"], ref["looming_ma"], rtol=1e-8, equal_nan=True)
    # FFV1 is lossless: the pixels of the PNG frames, decoded as RGB, whose luminance differs
    # from the grey frames' only by rounding (Rec. 601 weights)
    png = _offline(out, ma_window=3)
    np.testing.assert_allclose(table["looming_ma"], png["looming_ma"], rtol=1e-5, equal_nan=True)
    assert list(table["file"]) == [f"approach.avi#{i}" for i in range(4)]


def test_loom_takes_a_frame_list_in_its_order(run_dir, tmp_path, capsys):
    """A .csv list (frame, range_mm) as simulate writes it, and a .txt list, in-process."""
    out, _ = run_dir
    lst = tmp_path / "frames.csv"
    lst.write_text("frame,range_mm\n" + "".join(f"{out / f'frame_{i:03d}.png'},{1000 - 40 * i}\n" for i in (0, 1, 2)))
    assert cli.main(["loom", str(lst), "--speed", "40", "--r-min", "1e9", "--out", str(tmp_path / "a")]) == 0
    table = pd.read_csv(tmp_path / "a" / "looming.csv")
    assert list(table["file"]) == ["frame_000.png", "frame_001.png", "frame_002.png"]
    np.testing.assert_allclose(table["looming_true"][1:], [40 / 960, 40 / 920])
    txt = tmp_path / "frames.txt"
    txt.write_text(f"# nearest first: a retreat\n{out / 'frame_003.png'}\n\n{out / 'frame_000.png'}\n")
    assert cli.main(["loom", str(txt), "--speed", "40", "--r-min", "300", "--out", str(tmp_path / "b")]) == 0
    table = pd.read_csv(tmp_path / "b" / "looming.csv")
    assert list(table["file"]) == ["frame_003.png", "frame_000.png"] and "range_mm" not in table
    assert table["looming_raw"][1] < 0  # moving away from the near frame: blur falls
    # relative paths are relative to the list's folder, not to the working directory
    (tmp_path / "sub").mkdir()
    for i in (0, 3):
        shutil.copy(out / f"frame_{i:03d}.png", tmp_path / "sub" / f"f{i}.png")
    (tmp_path / "rel.txt").write_text("sub/f0.png\nsub/f3.png\n")
    assert cli.main(["loom", str(tmp_path / "rel.txt"), "--speed", "40", "--r-min", "300",
                     "--out", str(tmp_path / "c")]) == 0
    assert list(pd.read_csv(tmp_path / "c" / "looming.csv")["file"]) == ["f0.png", "f3.png"]
    capsys.readouterr()


# --- bad inputs: one line on stderr, a non-zero exit, never a traceback ------------------------
def _bad_files(root: Path) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "empty").mkdir(exist_ok=True)
    (root / "bad.avi").write_bytes(bytes(range(256)) * 20)
    (root / "bad.mp4").write_text("not a video")
    (root / "text.png").write_text("not an image")
    (root / "list.txt").write_text("a.png\nb.png\n")
    (root / "empty.csv").write_text("frame,range_mm\n")
    return root


def _bad_cases(root: Path, frame: Path) -> dict:
    """name: (arguments, a fragment the one-line message must hold, exit status)."""
    loom = ["--speed", "20", "--r-min", "300"]
    return {
        # the cases the issue names, each run as a separate process
        "missing image": (["blur", root / "nope.png"], "image file not found", 1),
        "missing source": (["loom", root / "nowhere", *loom], "SOURCE not found", 1),
        "empty folder": (["loom", root / "empty", *loom], "no image files in folder", 1),
        "unknown lens": (["simulate", "--lens", "35mm", "--out", root / "x"], "invalid choice: '35mm'", 2),
        "negative speed": (["loom", frame.parent, "--speed", "-20", "--r-min", "300"], "argument --speed", 2),
        "unreadable video": (["loom", root / "bad.avi", *loom], "cannot open video", 1),
        "unreadable image": (["blur", root / "text.png"], "cannot read image", 1),
        "bad window": (["blur", frame, "--window", "2"], "argument --window", 2),
        # more of the same kind, run in-process (the same code path, without a process start)
        "no match": (["loom", root / "empty", "--pattern", "*.jpg", *loom], "match pattern '*.jpg'", 1),
        "start below stop": (["simulate", "--lens", "8mm", "--out", root / "x", "--start-mm", "200",
                              "--stop-mm", "900"], "need start_mm > stop_mm", 1),
        "zero r-min": (["loom", frame.parent, "--speed", "20", "--r-min", "0"], "argument --r-min", 2),
        "not an mp4": (["loom", root / "bad.mp4", *loom], "bad.mp4", 1),
        "pattern on a video": (["loom", root / "bad.avi", "--pattern", "*.png", *loom], "--pattern", 1),
        "window off the image": (["blur", frame, "--window", "0,0,9999,99"], "window must be", 1),
        "bad psf": (["blur", frame, "--psf", "banana"], "argument --psf", 2),
        "bad ma window": (["loom", frame.parent, *loom, "--ma-window", "0"], "argument --ma-window", 2),
        "no command": ([], "required: COMMAND", 2),
        "list of missing files": (["loom", root / "list.txt", *loom], "none of the 2 files listed", 1),
        "empty list": (["loom", root / "empty.csv", *loom], "lists no frame", 1),
        "csv is a folder": (["blur", frame, "--csv", root], "is a folder: give a file name", 1),
        "missing photo": (["scene", root / "nope.jpg"], "nope.jpg: image file not found", 1),
        "too few sigmas": (["scene", "camera", "--sigmas", "1,2,3"], "argument --sigmas", 2),
    }


SUBPROCESS_CASES = ["missing image", "missing source", "empty folder", "unknown lens", "negative speed",
                    "unreadable video", "unreadable image", "bad window"]
IN_PROCESS_CASES = ["no match", "start below stop", "zero r-min", "not an mp4", "pattern on a video",
                    "window off the image", "bad psf", "bad ma window", "no command", "list of missing files",
                    "empty list", "csv is a folder", "missing photo", "too few sigmas"]


def _check_one_line(stdout, stderr, rc, fragment, code):
    assert "Traceback" not in stderr
    assert rc == code, (rc, stderr)
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("blurlib: error: ")
    assert fragment in lines[0], lines[0]
    assert stdout == ""


@pytest.fixture(scope="module")
def bad_runs(run_dir, tmp_path_factory):
    """The subprocess cases, all started at once, then collected."""
    root = _bad_files(tmp_path_factory.mktemp("bad"))
    cases = _bad_cases(root, run_dir[0] / "frame_000.png")
    procs = {name: start(*cases[name][0]) for name in SUBPROCESS_CASES}
    return {name: (*p.communicate(timeout=600), p.returncode, *cases[name][1:]) for name, p in procs.items()}


def test_every_case_is_listed_once():
    cases = _bad_cases(Path("r"), Path("r/f.png"))
    assert sorted(SUBPROCESS_CASES + IN_PROCESS_CASES) == sorted(cases)


@pytest.mark.slow  # the subprocesses of bad_runs: over 5 s
@pytest.mark.parametrize("case", SUBPROCESS_CASES)
def test_bad_input_is_one_line_and_a_nonzero_exit(bad_runs, case):
    _check_one_line(*bad_runs[case])


@pytest.mark.parametrize("case", IN_PROCESS_CASES)
def test_bad_input_in_process(case, run_dir, tmp_path, capsys):
    args, fragment, code = _bad_cases(_bad_files(tmp_path), run_dir[0] / "frame_000.png")[case]
    rc = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    _check_one_line(out, err, rc, fragment, code)


def test_debug_lets_the_exception_through(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png"):
        cli.main(["blur", str(tmp_path / "nope.png"), "--debug"])
    with pytest.raises(FileNotFoundError, match="nowhere"):
        cli.main(["--debug", "loom", str(tmp_path / "nowhere"), "--speed", "1", "--r-min", "1"])


# --- in-process: help, exit codes, a bug ---------------------------------------------------------
@pytest.mark.parametrize("command", ["simulate", "blur", "loom", "defects", "noise", "scene"])
def test_every_subcommand_has_help_with_examples(command, capsys):
    assert cli.main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: blurlib {command}")
    assert "examples:" in text and f"blurlib {command} " in text.split("examples:")[1]


def test_help_and_version_through_the_console_script():
    res = run("--help", script=SCRIPT.exists())
    assert res.returncode == 0 and "simulate" in res.stdout and "loom" in res.stdout
    assert cli.main(["--version"]) == 0


def test_an_unexpected_exception_is_reported_as_a_bug(monkeypatch, capsys, tmp_path):
    def boom(args):
        raise KeyError("oops")

    monkeypatch.setattr(cli.blur, "run", boom)
    image = tmp_path / "x.png"
    cv2.imwrite(str(image), np.zeros((32, 32), np.uint8))
    assert cli.main(["blur", str(image)]) == cli.EXIT_BUG
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("blurlib: internal error: KeyError") and "--debug" in err[0]
    with pytest.raises(KeyError):
        cli.main(["blur", str(image), "--debug"])


def test_the_window_argument_parses_fractions_and_rectangles():
    assert cli._args.window_arg("0.8") == 0.8
    assert cli._args.window_arg("10, 20, 300, 200") == (10, 20, 300, 200)
    for bad in ("0", "1.5", "-0.2", "a", "1,2,3", "5,5,5,9", "1,2,x,4"):
        with pytest.raises(Exception) as info:
            cli._args.window_arg(bad)
        assert bad in str(info.value)


def test_blur_psf_passes_every_model_of_the_estimator_through(run_dir, capsys):
    frame = run_dir[0] / "frame_003.png"
    image = blurlib.read_image(frame)
    models = blurlib.estimate.PSF_NAMES
    assert "gaussian" in models
    for model in models:
        assert cli.main(["blur", str(frame), "--psf", model]) == 0
        st = blurlib.blur_map(image, psf=model).stats(0.5)
        line = capsys.readouterr().out.strip()
        assert f"{st.mean:.3f} px" in line and f"{st.n_valid}/{st.n_blocks}" in line, (model, line)


def test_blur_fit_psf_prints_the_estimators_fit(run_dir, capsys):
    frames = [run_dir[0] / f"frame_{i:03d}.png" for i in (1, 3)]
    assert cli.main(["blur", *map(str, frames), "--fit-psf"]) == 0
    out = capsys.readouterr().out
    fit = blurlib.psf_fit([blurlib.read_image(p) for p in frames], models=blurlib.estimate.PSF_NAMES)
    assert out.endswith(fit.table() + "\n")
    assert "PSF models on 2 images" in out and "<- best" in out


@pytest.mark.slow  # over 5 s
def test_blur_lines_and_texture_flags_reach_the_estimator(tmp_path, capsys):
    from blurlib.simulate.patterns import random_phase_texture

    image = random_phase_texture(2.0, 2.0, shape=(192, 192), seed=3)
    path = tmp_path / "texture.png"
    cv2.imwrite(str(path), image)
    for flags, kwargs in (([], {}), (["--texture"], {"texture": True}), (["--lines"], {"lines": True}),
                          (["--lines", "--texture"], {"lines": True, "texture": True})):
        assert cli.main(["blur", str(path), *flags]) == 0
        st = blurlib.blur_map(image, **kwargs).stats(0.5)
        line = capsys.readouterr().out.strip()
        assert f"{st.n_valid}/{st.n_blocks}" in line, (flags, line)
        if st.n_valid:
            assert f"{st.mean:.3f} px" in line, (flags, line)
    # the texture model reads this edge-free texture, the edge models alone hardly do
    assert blurlib.blur_map(image, texture=True).stats(0.5).n_valid > blurlib.blur_map(image).stats(0.5).n_valid
    parser = cli.build_parser()
    args = parser.parse_args(["loom", str(tmp_path), "--speed", "1", "--r-min", "1", "--texture", "--psf", "disc"])
    assert cli._frames.estimator_settings(args) == {"psf": "disc", "texture": True}


def test_blur_suggests_the_texture_model_where_the_edge_models_leave_most_blocks(tmp_path, capsys):
    from blurlib.simulate.patterns import random_phase_texture
    from blurlib.simulate.patterns import checkerboard

    fine = tmp_path / "fine.png"
    board = tmp_path / "board.png"
    cv2.imwrite(str(fine), random_phase_texture(1.5, 1.0, shape=(192, 192), seed=3))
    cv2.imwrite(str(board), checkerboard(2.0, 24.0, (192, 192), seed=1))
    assert cli.blur._texture_share(blurlib.blur_map(blurlib.read_image(fine)), 0.5) > cli.blur.TEXTURE_HINT_SHARE
    assert cli.main(["blur", str(fine), str(board)]) == 0
    err = capsys.readouterr().err
    assert "hint: in 1 of 2 images" in err and "--texture" in err
    assert cli.main(["blur", str(fine), "--texture"]) == 0
    assert "hint" not in capsys.readouterr().err
    assert cli.main(["blur", str(board)]) == 0
    assert "hint" not in capsys.readouterr().err
