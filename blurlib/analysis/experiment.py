"""The paper's approach experiment: hand focusing, the approach sequence and tidy tables.

A camera placed at 1000 mm is focused "by hand" on a planar checkerboard (the focus setting
that minimises the estimated blur), then approaches it in 20 mm steps (dt = 1 per frame).
Each frame's blur is averaged over a central window; looming follows from the blur series
(L = dr / r), raw, smoothed by a moving average (window 15) and by a Kalman filter, and is
compared with the true looming 20 / R.

Two stages, as in the paper: rendering frames (:func:`simulate_approach`, ``make data``)
and measuring them (:func:`sequence_blur`, :func:`looming_table`), which never sees the
ground truth except to compute the true looming and the errors.

The command line that renders the data and writes the summary is :mod:`blurlib.analysis.report`
(``make data``, ``make figures``).
"""

from __future__ import annotations

import csv
import hashlib
import inspect
import json
import math
import multiprocessing
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..simulate import camera as _camera
from ..io.images import FRAME_ERRORS, frame_error_reason
from ..io.atomic import MARKER, atomic_folder, atomic_open, atomic_write_text
from ..io.datasets import ImageSequence, load_synthetic, read_image
from ..estimate import BlockStatus, blur_map
from ..estimate.hu2006 import hu2006_map
from ..collision.filters import kalman_filter, moving_average
from ..collision.looming import focus_looming, looming, true_looming
from ..simulate.optics import LENS_PRESETS, PAPER_LENSES, paper_camera
from ..estimate.blurmap import _resolve_window
from ..estimate.sensor.defects import _check_mask
from ..io.images import estimator_input
from ..estimate.sensor.noise import noise_in_luminance
from ..estimate.settings import EstimatorSettings, settings_of

__all__ = [
    "ApproachConfig",
    "PAPER",
    "REPO_ROOT",
    "hand_focus",
    "simulate_approach",
    "write_sequence",
    "FRAME_FIELDS",
    "INFO_KEYS",
    "make_data",
    "sequence_blur",
    "looming_table",
    "paper_results",
    "paper_results_by_estimator",
    "summarise",
    "run_seed",
]

#: The repository root (the parent of the package): paths in the config are relative to it.
REPO_ROOT = Path(__file__).resolve().parents[2]


#: The operator's just-noticeable difference in the returned blur (relative): a turn of the
#: focus ring that lowers the blur by less than this is not seen as an improvement.
FOCUS_JND = 0.05
#: The operator's first turn, and the finest, as fractions of the focus ring's travel.
FOCUS_FIRST_TURN, FOCUS_FINEST_TURN = 1.0 / 8.0, 1.0 / 128.0


@dataclass(frozen=True)
class ApproachConfig:
    """The paper's experiment, every number in one place.

    Parameters
    ----------
    start_mm : float
        First range (mm): where the camera is focused by hand. Default 1000 (the paper).
    step_mm : float
        Approach step (mm per frame). Default 20 (the paper).
    stop_mm : float
        Closest range (mm). Default 200: far enough that the 25 mm lens passes the point where
        its blur (about 31 px disc, sigma 8 px at 500 mm, 31 px at 200 mm) is too large to
        estimate, and the paper's plots end near there.
    lenses : tuple of str
        Preset names (:data:`blurlib.simulate.optics.LENS_PRESETS`): the paper's three lenses and the
        50 mm lens of its open question (:data:`blurlib.simulate.optics.LENS_50MM`).
    tests : int
        Independent tests per lens: each its own hand focusing and noise draws.
    square_mm : float
        Checkerboard square (mm). Default 30.
    window : float
        Central window, as a fraction of each image side (the paper: "a rectangle in the
        centre"). Default 0.5: the middle half of the width and of the height.
    focus_settings : int
        The most readings of the returned blur the hand focusing takes
        (:func:`hand_focus`: a continuous ring between ``focus_near_mm`` and ``focus_far_mm``).
    focus_jnd : float
        The operator's just-noticeable relative decrease of the returned blur (:data:`FOCUS_JND`).
    focus_near_mm, focus_far_mm : float
        The range of the focus sweep (mm).
    ma_window : int
        Moving-average window (frames). Default 15 (the paper).
    ma_mode : {"centred", "trailing"}
        Centred (default, for the figures: the paper smoothed offline, and a centred window
        does not lag) or trailing (what a robot can run online; lags by 7 frames).
    psf : {"disc", "gaussian"}
        Defocus PSF of the simulated lens. Default "disc" (real defocus is close to a pillbox).
        The experiment measures what its camera makes: hand focusing and
        :func:`paper_results` pass the same model to the estimator (``blur_map(..., psf=)``).
    seed : int
        Base seed; run (lens, test) uses :func:`run_seed`.
    """

    start_mm: float = 1000.0
    step_mm: float = 20.0
    stop_mm: float = 200.0
    lenses: tuple = ("25mm", "8mm", "4.3mm", "50mm")
    tests: int = 2
    square_mm: float = 30.0
    window: float = 0.5
    focus_settings: int = 25
    focus_jnd: float = FOCUS_JND
    focus_near_mm: float = 600.0
    focus_far_mm: float = 2500.0
    ma_window: int = 15
    ma_mode: str = "centred"
    psf: str = "disc"
    seed: int = 2026

    def __post_init__(self):
        if not (self.start_mm > self.stop_mm > 0):
            raise ValueError(
                f"need start_mm > stop_mm > 0, got start_mm={self.start_mm!r}, stop_mm={self.stop_mm!r}"
            )
        if not self.step_mm > 0:
            raise ValueError(f"step_mm must be > 0 mm, got {self.step_mm!r}")
        for name in self.lenses:
            if name not in LENS_PRESETS:
                raise ValueError(f"lenses must be among {sorted(LENS_PRESETS)}, got {name!r}")
        if not (isinstance(self.tests, int) and self.tests >= 1):
            raise ValueError(f"tests must be a positive integer, got {self.tests!r}")

    @property
    def ranges_mm(self) -> np.ndarray:
        """The approach: start_mm down to stop_mm in step_mm steps (mm)."""
        n = int(math.floor((self.start_mm - self.stop_mm) / self.step_mm + 1e-9)) + 1
        return self.start_mm - self.step_mm * np.arange(n)

    def key(self) -> str:
        """A short hash of the configuration (for caches)."""
        return hashlib.sha1(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]


#: The paper's experiment with blurlib's documented choices.
PAPER = ApproachConfig()


def run_seed(config: ApproachConfig, lens: str, test: int) -> int:
    """The integer seed of one run: distinct per (base seed, lens, test)."""
    if lens not in LENS_PRESETS:
        raise ValueError(f"lens must be one of {sorted(LENS_PRESETS)}, got {lens!r}")
    if isinstance(test, bool) or not isinstance(test, (int, np.integer)) or test < 1:
        raise ValueError(f"test must be a positive integer, got {test!r}")
    # the paper's lenses keep their seeds; later presets follow them
    order = sorted(PAPER_LENSES) + [n for n in LENS_PRESETS if n not in PAPER_LENSES]
    idx = order.index(lens)
    return int(np.random.SeedSequence([config.seed, idx, test]).generate_state(1)[0])


def _target(config: ApproachConfig):
    return _camera.Checkerboard(square_mm=config.square_mm)


#: The estimators the experiment can run: blurlib's exact multi-scale one and the paper's
#: (Hu & de Haan as published, :mod:`blurlib.estimate.hu2006`).
ESTIMATORS = {"exact": blur_map, "hu2006": hu2006_map}


def _window_blur(image, window, estimator: str = "exact", **settings):
    bm = ESTIMATORS[estimator](image, **settings)
    st = bm.stats(window)
    m = bm.block_mask(window)
    beyond = int(np.sum(bm.status[m] == BlockStatus.BEYOND_RANGE))
    return bm, st, beyond


def _crop_window(image, window, margin: int = 48):
    """The window plus a margin (px) for the re-blur kernels, and the window inside it."""

    h, w = image.shape[:2]
    x0, y0, x1, y1 = _resolve_window(window, (h, w))
    cx0, cy0 = max(0, x0 - margin), max(0, y0 - margin)
    cx1, cy1 = min(w, x1 + margin), min(h, y1 + margin)
    return image[cy0:cy1, cx0:cx1], (x0 - cx0, y0 - cy0, x1 - cx0, y1 - cy0)


def hand_focus(camera, target, distance_mm: float, *, settings: int = 25, near_mm: float = 600.0,
               far_mm: float = 2500.0, jnd: float = FOCUS_JND, window=0.5, psf: str = "disc", seed=None,
               progress: bool = False):
    """Focus 'by hand' as the paper's operator did: turn the ring while the returned blur visibly falls.

    The focus ring is continuous, from ``far_mm`` to ``near_mm`` (evenly in 1/s_f, as a real
    ring's scale runs), and the operator looks only at the estimator's returned mean blur of
    the target (the paper: "relying on decreasing the returned value of blur ... until a
    minimum had been reached"). The operator first sets the ring by its distance scale to
    about the target's distance, within :data:`FOCUS_FIRST_TURN` of the travel either way
    (drawn from ``seed``, as is the first direction), then turns by that much; a turn that lowers the returned blur by more than ``jnd`` (relative) is kept and
    the next goes the same way; one that does not is undone, and the operator turns the other
    way by half as much. The operator stops when the turn would be finer than
    :data:`FOCUS_FINEST_TURN` of the travel, or after ``settings`` readings.

    The just-noticeable difference, 5 % by default, is the smallest relative change a person
    reliably calls smaller between two successive readings of a noisy number: the Weber
    fraction of blur discrimination is about 0.1-0.2 for blurred edges seen by eye (Watt &
    Morgan 1983, Vision Research 23(12)), and an operator reading the returned value does
    better than the eye. A lens whose blur barely changes with focus (a short one, whose floor
    hides the defocus: its depth of field) is stopped where turns no longer show, which may be
    far from the best focus; a long lens is focused closely. Two tests (two seeds) focus
    differently.

    Parameters
    ----------
    camera : blurlib.simulate.optics.Camera
        The camera (its focus is ignored).
    target : Checkerboard or TextureTarget
    distance_mm : float
        Where the target is (mm).
    settings : int
        The most readings the operator takes (the first included), >= 2.
    near_mm, far_mm : float
        The focus ring's travel (mm), ``0 < near_mm < far_mm``.
    jnd : float
        The just-noticeable relative decrease of the returned blur, in (0, 1).
    window : float or tuple
        The averaging window (see :func:`blurlib.estimate.mean_blur`).
    psf : str
        Simulated defocus PSF, and the PSF model the estimator inverts.
    seed : int or numpy.random.SeedSequence
        Seed of the starting position and direction and of each reading's noise.
    progress : bool
        Show a tqdm progress bar (on stderr) over the readings. Default False.

    Returns
    -------
    focus_mm : float
        The chosen focus distance (mm).
    sweep : pandas.DataFrame
        One row per reading, in order: ``focus_mm``, ``blur_mean`` (px) and ``kept`` (the
        operator kept that position).
    """
    if isinstance(settings, bool) or not isinstance(settings, (int, np.integer)) or settings < 2:
        raise ValueError(f"settings must be an integer >= 2 (readings the operator takes), got {settings!r}")
    if not (0 < near_mm < far_mm):
        raise ValueError(f"need 0 < near_mm < far_mm (mm), got near_mm={near_mm!r}, far_mm={far_mm!r}")
    if not (isinstance(jnd, (int, float)) and 0 < jnd < 1):
        raise ValueError(f"jnd must be a relative decrease in (0, 1), got {jnd!r}")
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    ss_start, ss_noise = ss.spawn(2)
    start = np.random.default_rng(ss_start)
    aim = (1.0 / distance_mm - 1.0 / far_mm) / (1.0 / near_mm - 1.0 / far_mm)  # the distance scale
    u = float(np.clip(aim + start.uniform(-FOCUS_FIRST_TURN, FOCUS_FIRST_TURN), 0.0, 1.0))
    direction = float(start.choice([-1.0, 1.0]))
    noise = iter(ss_noise.spawn(int(settings)))

    def focus_at(pos):  # ring position (0 far, 1 near) -> focus distance (mm)
        return 1.0 / (1.0 / far_mm + pos * (1.0 / near_mm - 1.0 / far_mm))

    def reading(pos):
        fr = _camera.render(camera.focused_at(focus_at(pos)), target, distance_mm, psf=psf,
                            seed=np.random.default_rng(next(noise)))
        crop, inner = _crop_window(fr.image, window)
        return _window_blur(crop, inner, psf=psf)[1].mean

    rows = [(focus_at(u), reading(u), True)]
    best, turn = rows[0][1], FOCUS_FIRST_TURN
    bar = _progress(range(int(settings) - 1), int(settings) - 1, progress, "hand focus", "")
    for _ in bar:
        if turn < FOCUS_FINEST_TURN:
            break
        pos = min(max(u + direction * turn, 0.0), 1.0)
        b = reading(pos)
        seen = math.isfinite(b) and (not math.isfinite(best) or b < best * (1.0 - jnd))
        rows.append((focus_at(pos), b, seen))
        if seen:
            u, best = pos, b
        else:
            direction, turn = -direction, turn / 2.0
    sweep = pd.DataFrame(rows, columns=["focus_mm", "blur_mean", "kept"])
    if not np.any(np.isfinite(sweep["blur_mean"])):
        raise RuntimeError("hand_focus: no focus setting gave a measurable blur")
    return float(focus_at(u)), sweep


def simulate_approach(config: ApproachConfig, lens: str, test: int, *, progress: bool = False):
    """Render one run of the approach: hand focusing at ``start_mm``, then every frame.

    ``progress=True`` shows tqdm progress bars (on stderr) for the focus sweep and the frames.

    Returns
    -------
    frames : list of blurlib.simulate.camera.Frame
    info : dict
        ``lens``, ``test``, ``seed``, ``focus_mm`` (the hand focus), ``sweep`` (DataFrame).
    """
    seed = run_seed(config, lens, test)
    ss_focus, ss_frames = np.random.SeedSequence(seed).spawn(2)
    cam0 = paper_camera(lens)
    target = _target(config)
    focus_mm, sweep = hand_focus(cam0, target, config.start_mm, settings=config.focus_settings,
                                 near_mm=config.focus_near_mm, far_mm=config.focus_far_mm, jnd=config.focus_jnd,
                                 window=config.window, psf=config.psf, seed=ss_focus, progress=progress)
    cam = cam0.focused_at(focus_mm)
    ranges = config.ranges_mm
    frames = [
        _camera.render(cam, target, float(s), psf=config.psf, seed=np.random.default_rng(child))
        for s, child in _progress(zip(ranges, ss_frames.spawn(len(ranges))), len(ranges), progress,
                                  f"render {lens}", "")
    ]
    return frames, {"lens": lens, "test": test, "seed": seed, "focus_mm": focus_mm, "sweep": sweep}


METADATA_COLUMNS = ["frame", "range_mm", "focus_mm", "blur_circle_px", "sigma_px",
                    "sigma_total_px", "seed", "lens", "test", "psf"]


#: Attributes of a frame :func:`write_sequence` writes (those of :class:`blurlib.simulate.camera.Frame`).
FRAME_FIELDS = ("image", "distance_mm", "focus_mm", "blur_circle_px", "sigma_px", "sigma_total_px",
                "psf")
#: Keys of the run information :func:`write_sequence` writes (from :func:`simulate_approach`).
INFO_KEYS = ("seed", "lens", "test", "sweep")


def _check_sequence_input(frames, info) -> None:
    """Name what is missing from ``frames`` or ``info``, with what was given."""
    if isinstance(frames, (str, bytes)) or not hasattr(frames, "__len__") or not hasattr(frames, "__getitem__"):
        raise TypeError(f"frames must be a sequence of blurlib.simulate.camera.Frame, got {type(frames).__name__}")
    if len(frames) == 0:
        raise ValueError("frames must hold at least one frame, got an empty sequence")
    for i, fr in enumerate(frames):
        missing = [a for a in FRAME_FIELDS if not hasattr(fr, a)]
        if missing:
            given = sorted(a for a in dir(fr) if not a.startswith("_"))
            raise ValueError(f"frames[{i}] lacks the fields {missing} (a blurlib.simulate.camera.Frame has "
                             f"{list(FRAME_FIELDS)}), got a {type(fr).__name__} with {given}")
        img = fr.image
        if not isinstance(img, np.ndarray) or img.dtype not in (np.uint8, np.uint16) or not (
                img.ndim == 2 or (img.ndim == 3 and img.shape[2] in (3, 4))):
            what = f"dtype {img.dtype}, shape {img.shape}" if isinstance(img, np.ndarray) else type(img).__name__
            raise TypeError(f"frames[{i}].image must be a uint8 or uint16 array (H, W) or (H, W, 3|4) "
                            f"to write as PNG, got {what}")
    if not isinstance(info, dict):
        raise TypeError(f"info must be a dict (from simulate_approach), got {type(info).__name__}")
    missing = [k for k in INFO_KEYS if k not in info]
    if missing:
        raise ValueError(f"info is missing the keys {missing} (expected {list(INFO_KEYS)}), "
                         f"got keys {list(info)}")
    if not isinstance(info["sweep"], pd.DataFrame):
        raise TypeError(f"info['sweep'] must be a pandas DataFrame (the focus sweep), "
                        f"got {type(info['sweep']).__name__}")


def write_sequence(frames, info, out_dir) -> Path:
    """Write ``frame_NNN.png``, ``metadata.csv`` and ``focus_sweep.csv`` of one run, atomically.

    The folder is built under a temporary name beside ``out_dir`` and swapped in whole,
    with its completeness marker (:mod:`blurlib.io.atomic`, :func:`blurlib.io.atomic.atomic_folder`)
    written last, so an interrupted write never leaves a sequence that looks complete: at
    ``out_dir`` there is the previous complete sequence, or none. The bytes depend only on
    the frames and ``info``.

    Parameters
    ----------
    frames : sequence of blurlib.simulate.camera.Frame
        The rendered frames (:data:`FRAME_FIELDS`; images uint8 or uint16).
    info : dict
        ``seed``, ``lens``, ``test`` and ``sweep`` (a DataFrame), as from
        :func:`simulate_approach`.
    out_dir : str or os.PathLike
        The sequence folder (replaced if it exists).

    Raises
    ------
    TypeError, ValueError
        A frame lacks a field or ``info`` a key (the message names them and lists what was
        given), or an image cannot be written as PNG.
    """
    _check_sequence_input(frames, info)
    out = Path(out_dir)
    with atomic_folder(out) as tmp:
        with open(tmp / "metadata.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(METADATA_COLUMNS)
            for i, fr in enumerate(frames):
                name = f"frame_{i:03d}.png"
                if not cv2.imwrite(str(tmp / name), fr.image):
                    raise OSError(f"could not write {out / name}")
                w.writerow([name, f"{fr.distance_mm:.3f}", f"{fr.focus_mm:.3f}", f"{fr.blur_circle_px:.6f}",
                            f"{fr.sigma_px:.6f}", f"{fr.sigma_total_px:.6f}", info["seed"], info["lens"],
                            info["test"], fr.psf])
        info["sweep"].to_csv(tmp / "focus_sweep.csv", index=False, float_format="%.6f")
    return out


def _make_one(args):
    config, lens, test, root = args
    t = time.perf_counter()
    frames, info = simulate_approach(config, lens, test)
    write_sequence(frames, info, Path(root) / lens / f"test{test}")
    return lens, test, info["focus_mm"], time.perf_counter() - t


def make_data(out_dir="data/synthetic", config: ApproachConfig = PAPER, *, workers: int | None = None,
              verbose: bool = True) -> dict:
    """Render every (lens, test) sequence of ``config`` into ``out_dir``.

    Deterministic: the same config gives byte-identical PNGs. ``workers`` processes render
    runs in parallel (default: the machine's cores, at most the number of runs; spawned, so a
    script calling this needs the ``if __name__ == "__main__":`` guard).

    Nothing is half-written: each sequence is written atomically (:func:`write_sequence`),
    ``config.json`` too, and ``<out_dir>/.complete`` (the configuration key and the
    sequences) is removed first and written last, so it exists only after an uninterrupted
    run. A re-run after an interruption gives the same bytes as an uninterrupted run.
    """
    root = Path(out_dir)
    if not root.is_absolute():
        root = REPO_ROOT / root
    # the whole data set is complete only once every sequence is: its marker goes first
    root.mkdir(parents=True, exist_ok=True)
    (root / MARKER).unlink(missing_ok=True)
    jobs = [(config, lens, t, str(root)) for lens in config.lenses for t in range(1, config.tests + 1)]
    workers = workers or min(len(jobs), os.cpu_count() or 1)
    t0 = time.perf_counter()
    if workers > 1:
        with _process_pool(workers) as ex:
            done = list(ex.map(_make_one, jobs))
    else:
        done = [_make_one(j) for j in jobs]
    elapsed = time.perf_counter() - t0
    if verbose:
        for lens, test, f, dt in done:
            print(f"  {lens:>5} test{test}: hand focus {f:7.1f} mm, rendered in {dt:5.1f} s")
        n = len(config.ranges_mm) * len(jobs)
        print(f"make data: {len(jobs)} sequences, {n} frames, {elapsed:.1f} s wall with {workers} workers")
    atomic_write_text(root / "config.json", json.dumps(asdict(config), indent=1))
    seqs = sorted(f"{lens}/test{test}" for lens, test, _, _ in done)
    atomic_write_text(root / MARKER, json.dumps({"config": config.key(), "sequences": seqs}, indent=1) + "\n")
    return {"elapsed_s": elapsed, "runs": done}


def _process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` fresh interpreters ("spawn"), never a fork of this process.

    NumPy's BLAS, numba and a notebook's kernel run threads; forking a threaded process may
    deadlock the child (Python 3.12 warns). Spawned workers import blurlib anew, so results
    are the same as one process; a script that starts workers needs the usual
    ``if __name__ == "__main__":`` guard.
    """
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))


# --- measuring a sequence ---------------------------------------------------------------------
def _blur_row(image, window, settings, estimator: str = "exact"):
    bm, st, beyond = _window_blur(image, window, estimator, **settings)
    return {
        "blur_mean": st.mean,
        "blur_std": st.std,
        "blur_median": st.median,
        "n_valid_blocks": st.n_valid,
        "n_window_blocks": st.n_blocks,
        "n_beyond_range": beyond,
    }


#: The measured columns of :func:`sequence_blur`, NaN in the row of a frame that failed.
BLUR_COLUMNS = ("blur_mean", "blur_std", "blur_median", "n_valid_blocks", "n_window_blocks",
                "n_beyond_range")
_ON_ERROR = ("raise", "nan")


class _Unreadable:
    """Stands for a frame the parent process could not even fetch (its reason, picklable)."""

    def __init__(self, exc):
        self.exc = exc


def _blur_frame(args):
    """One frame's row: the image (or its path) measured; with ``on_error="nan"`` a frame
    that cannot be read or measured gives NaN in every measured column and its reason."""
    item, window, settings, on_error, name, estimator = args
    try:
        if isinstance(item, _Unreadable):
            raise item.exc
        image = read_image(item) if isinstance(item, (str, Path)) else item
        row = _blur_row(image, window, settings, estimator)
    except FRAME_ERRORS as exc:
        if on_error == "raise":
            exc.add_note(f"sequence_blur: while measuring {name}")  # here, in the worker,
            raise  # the frame is known (a failed chunk of ex.map yields no row at all)
        return {**{c: math.nan for c in BLUR_COLUMNS}, "error": frame_error_reason(exc)}
    if on_error == "nan":
        row["error"] = ""
    return row


def _frame_name(sequence: ImageSequence, i: int) -> str:
    return f"frame {i} ({str(sequence.paths[i])!r})" if len(sequence.paths) == len(sequence.frames) \
        else f"frame {i} (in memory)"


def _fetch(sequence: ImageSequence, i: int, on_error: str):
    """The frame (or its path, cheap to send to a worker) or, with "nan", what went wrong."""
    if len(sequence.paths) == len(sequence.frames):
        return sequence.paths[i]
    try:
        return sequence.frames[i]
    except FRAME_ERRORS as exc:
        if on_error == "raise":
            exc.add_note(f"sequence_blur: while reading {_frame_name(sequence, i)}")
            raise
        return _Unreadable(exc)


def sequence_blur(sequence: ImageSequence, *, window=0.5, settings: dict | None = None,
                  progress: bool | None = None, workers: int = 1,
                  on_error: str = "raise", estimator: str = "exact") -> pd.DataFrame:
    """Per-frame blur statistics of an image sequence, one row per frame.

    Parameters
    ----------
    sequence : blurlib.io.datasets.ImageSequence
        Frames in approach order (read lazily), with optional ``range_mm``. Its
        ``settings`` (estimator keyword arguments chosen for that camera) are used unless
        ``settings`` is given.
    window : float or (x0, y0, x1, y1)
        The averaging window (:func:`blurlib.estimate.mean_blur`). Default: central half.
    settings : EstimatorSettings or dict, optional
        The estimator's settings (:class:`blurlib.EstimatorSettings`, replacing the
        sequence's), or keyword arguments of :func:`blurlib.estimate.blur_map` (its settings
        by name, ``defects``, ``noise``) updating the sequence's. Checked once, before any
        frame: an unknown name is a TypeError.
    progress : bool, optional
        Show a tqdm progress bar; default: for sequences of more than 50 frames.
    workers : int
        Processes (frames are independent); results are identical to serial. The workers are
        spawned, so a script that asks for more than one needs the usual
        ``if __name__ == "__main__":`` guard (a notebook does not).
    on_error : {"raise", "nan"}
        What a frame that cannot be read (missing, truncated or corrupt file) or measured
        (not an image the estimator accepts: a wrong dtype, shape or size, a window that
        does not fit it) does. ``"raise"`` (default): the error propagates, with a note
        naming the frame and its file. ``"nan"``: that frame's row holds NaN in every
        measured column and its reason in an ``error`` column (``""`` for the frames that
        were measured), a ``RuntimeWarning`` names the frame and its file, and every other
        row is kept; the same in the serial and the ``workers`` paths. Only the errors of a
        frame count (:data:`blurlib.io.images.FRAME_ERRORS`: OSError, ValueError, TypeError,
        cv2.error); an interrupt or a bug still stops the run.
    estimator : {"exact", "hu2006"}
        ``"exact"`` (default): blurlib's :func:`blurlib.estimate.blur_map` with the sequence's
        settings. ``"hu2006"``: the paper's estimator as published
        (:func:`blurlib.estimate.hu2006.hu2006_map`; ``settings`` are its keyword arguments,
        the sequence's, which are blur_map's, are not used).

    Returns
    -------
    pandas.DataFrame
        ``frame``, ``range_mm`` (NaN if unknown), ``blur_mean``, ``blur_std`` (spread over the
        valid blocks), ``blur_median`` (px), ``n_valid_blocks``, ``n_window_blocks``,
        ``n_beyond_range``, and with ``on_error="nan"`` ``error``. (A NaN row makes the
        count columns float.) :func:`looming_table` treats a NaN row as a dropped frame.
    """
    if not isinstance(sequence, ImageSequence):
        raise TypeError(f"sequence must be a blurlib.io.datasets.ImageSequence, got {type(sequence).__name__}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if settings is not None and not isinstance(settings, (dict, EstimatorSettings)):
        raise TypeError(f"settings must be a blurlib.EstimatorSettings, a dict of blur_map keyword arguments "
                        f"or None, got {settings!r}")
    if not isinstance(on_error, str):
        raise TypeError(f"on_error must be 'raise' or 'nan', got {on_error!r}")
    if on_error not in _ON_ERROR:
        raise ValueError(f"on_error must be 'raise' or 'nan', got {on_error!r}")
    if estimator not in ESTIMATORS:
        raise ValueError(f"estimator must be one of {sorted(ESTIMATORS)}, got {estimator!r}")
    opts = _estimator_options(sequence, settings, estimator)  # checked once: a typo is one error, not NaN rows
    n = len(sequence.frames)

    # fail on a bad window now, naming it, not in a worker at frame k: checked on the first
    # frame that reads (with "nan", unreadable ones are skipped here and reported below)
    for i in range(n):
        try:
            first = sequence.frames[i]
        except FRAME_ERRORS as exc:
            if on_error == "raise":
                exc.add_note(f"sequence_blur: while reading {_frame_name(sequence, i)}")
                raise
            continue
        if isinstance(first, np.ndarray) and first.ndim >= 2:
            _resolve_window(window, first.shape[:2])
            if opts.get("defects") is not None:  # a mask of another shape: one error, not a NaN row a frame
                _check_mask(opts["defects"], first.shape[:2])
            if opts.get("noise") is not None:  # a bad noise: one error, not a NaN row a frame
                noise_in_luminance(first, estimator_input(first), opts["noise"])
        break
    show = (n > 50) if progress is None else bool(progress)
    if workers > 1:
        with _process_pool(workers) as ex:
            # send paths when the frames are on disk (cheap to pickle), else the arrays
            args = ((_fetch(sequence, i, on_error), window, opts, on_error, _frame_name(sequence, i), estimator)
                    for i in range(n))
            rows = list(_progress(ex.map(_blur_frame, args, chunksize=4), n, show, sequence.name))
    else:
        rows = []
        for i in _progress(range(n), n, show, sequence.name):
            try:
                item = sequence.frames[i]
            except FRAME_ERRORS as exc:
                if on_error == "raise":
                    exc.add_note(f"sequence_blur: while reading {_frame_name(sequence, i)}")
                    raise
                item = _Unreadable(exc)
            rows.append(_blur_frame((item, window, opts, on_error, _frame_name(sequence, i), estimator)))
    df = pd.DataFrame(rows, columns=list(BLUR_COLUMNS) + (["error"] if on_error == "nan" else []))
    df.insert(0, "frame", np.arange(n))
    rng = sequence.range_mm if sequence.range_mm is not None else np.full(n, np.nan)
    df.insert(1, "range_mm", np.asarray(rng, float))
    if on_error == "nan":
        for i in np.flatnonzero(df["error"].to_numpy() != ""):
            warnings.warn(f"sequence_blur: {_frame_name(sequence, int(i))} skipped, its row is NaN: "
                          f"{df['error'].iat[i]}", RuntimeWarning, stacklevel=2)
    return df


def _estimator_options(sequence: ImageSequence, settings, estimator: str) -> dict:
    """The keyword arguments every frame is measured with. For blurlib's estimator: the
    sequence's settings (chosen for its camera) updated by ``settings``, made one
    :class:`blurlib.EstimatorSettings` (``settings=``) beside the camera's ``defects`` and
    ``noise``; the paper's estimator has its own keywords (the sequence's are not used)."""
    if estimator == "exact":
        camera = {k: v for k, v in sequence.settings.items() if k in _CAMERA_OPTIONS}
        given = dict(sequence.settings)
        if isinstance(settings, EstimatorSettings):
            est = settings
        else:
            given.update(settings or {})
            camera.update({k: v for k, v in (settings or {}).items() if k in _CAMERA_OPTIONS})
            est = settings_of({k: v for k, v in given.items() if k not in _CAMERA_OPTIONS}, "sequence_blur")
        return {"settings": est, **camera}
    if isinstance(settings, EstimatorSettings):
        raise TypeError(f"settings: the paper's estimator (estimator={estimator!r}) takes its own keyword "
                        f"arguments, not blur_map's EstimatorSettings")
    opts = dict(settings or {})
    fn = ESTIMATORS[estimator]
    unknown = sorted(set(opts) - set(inspect.signature(fn).parameters) - {"image"})
    if unknown:  # a typo must not turn every frame into a NaN row
        shown = {k: (f"<array {v.shape}>" if isinstance(v, np.ndarray) else v) for k, v in opts.items()}
        raise TypeError(f"settings has keys {unknown} that {fn.__name__} does not take, "
                        f"got settings {shown!r}")
    return opts


#: blur_map's keywords that are the camera's, not the estimator's settings.
_CAMERA_OPTIONS = ("defects", "noise")


def _progress(iterable, total, show, name, prefix="blur "):
    if not show:
        return iterable
    from tqdm.auto import tqdm

    return tqdm(iterable, total=total, desc=f"{prefix}{name}".strip(), leave=False)


# --- looming tables ---------------------------------------------------------------------------
def looming_table(blur: pd.DataFrame, *, dt: float = 1.0, ma_window: int = 15, ma_mode: str = "centred",
                  offset: float = 0.0, focus_mm: float | None = None, min_valid_blocks: int = 3,
                  max_beyond_fraction: float = 0.5, statistic: str = "mean") -> pd.DataFrame:
    """Add looming columns to a per-frame blur table.

    Parameters
    ----------
    blur : pandas.DataFrame
        From :func:`sequence_blur`: ``range_mm``, ``blur_mean`` (or ``blur_median``, see
        ``statistic``), ``n_valid_blocks``, ``n_window_blocks``, ``n_beyond_range``.
    dt : float
        Time per frame (the paper: 1).
    ma_window, ma_mode
        Moving average (:func:`blurlib.collision.filters.moving_average`).
    offset : float
        Finite-focus correction c_f in the blur's units (0: the paper's L = dr/r).
    focus_mm : float, optional
        The focus distance R_f (mm, the paper's 1 m): also give the focus-referenced truth
        L_f (:func:`blurlib.collision.looming.focus_looming`, the looming blur measures
        without an offset; NaN within :data:`blurlib.collision.looming.FOCUS_MARGIN` of focus)
        and the errors against it. docs/theory.md, "Two readings of the truth".
    min_valid_blocks, max_beyond_fraction
        A frame's blur is *valid* when its window holds at least ``min_valid_blocks`` valid
        blocks and fewer than ``max_beyond_fraction`` of its edge blocks are beyond the
        estimator's range. Invalid frames keep their row but their blur enters the looming
        as NaN (a dropped frame).
    statistic : {"mean", "median"}
        Which window blur the looming is formed from: the ``blur_mean`` column (default, the
        paper's) or ``blur_median``, as :class:`blurlib.collision.monitor.LoomingMonitor`'s
        ``statistic`` (with ``ma_mode="trailing"`` the monitor's numbers).

    Returns
    -------
    pandas.DataFrame
        The input plus ``blur_valid``, ``looming_raw``, ``looming_ma``, ``looming_kalman``,
        ``looming_true`` (the object's looming ``v / R``), and ``error_raw``, ``error_ma``,
        ``error_kalman`` (estimate minus that truth); with ``focus_mm`` also
        ``looming_true_focus`` and ``error_focus_raw``, ``error_focus_ma``,
        ``error_focus_kalman`` (estimate minus the focus-referenced truth).
    """
    if not isinstance(blur, pd.DataFrame):
        raise TypeError(f"blur must be a pandas DataFrame from sequence_blur, got {type(blur).__name__}")
    if not isinstance(statistic, str) or statistic not in ("mean", "median"):
        raise ValueError(f"statistic must be one of ('mean', 'median'), got {statistic!r}")
    column = f"blur_{statistic}"
    missing = [c for c in ("range_mm", column, "n_valid_blocks", "n_beyond_range") if c not in blur]
    if missing:
        raise ValueError(f"blur is missing the columns {missing} (expected sequence_blur's table), "
                         f"got columns {list(blur.columns)}")
    for name, v in (("min_valid_blocks", min_valid_blocks),):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if not (isinstance(max_beyond_fraction, (int, float)) and 0 < max_beyond_fraction <= 1):
        raise ValueError(f"max_beyond_fraction must be in (0, 1], got {max_beyond_fraction!r}")
    df = blur.copy()
    edge_blocks = df["n_valid_blocks"] + df["n_beyond_range"]
    frac_beyond = df["n_beyond_range"] / edge_blocks.where(edge_blocks > 0, np.nan)
    valid = (df["n_valid_blocks"] >= min_valid_blocks) & ~(frac_beyond >= max_beyond_fraction)
    df["blur_valid"] = valid.to_numpy()
    g = df[column].where(valid, np.nan).to_numpy(float)
    raw = looming(g, dt, offset=offset)
    df["looming_raw"] = raw
    df["looming_ma"] = moving_average(raw, ma_window, mode=ma_mode)
    df["looming_kalman"] = kalman_filter(raw, dt)
    rng = df["range_mm"].to_numpy(float)
    if np.all(np.isfinite(rng)):
        df["looming_true"] = true_looming(rng, dt)
        for f in ("raw", "ma", "kalman"):
            df[f"error_{f}"] = df[f"looming_{f}"] - df["looming_true"]
        if focus_mm is not None:
            df["looming_true_focus"] = focus_looming(rng, focus_mm, dt)
            for f in ("raw", "ma", "kalman"):
                df[f"error_focus_{f}"] = df[f"looming_{f}"] - df["looming_true_focus"]
    return df


def _synthetic_sequences(config: ApproachConfig, data_root):
    for lens in config.lenses:
        for test in range(1, config.tests + 1):
            yield lens, test, load_synthetic(data_root, lens=lens, test=test)


def _data_fingerprint(data_root, config) -> str:
    h = hashlib.sha1(config.key().encode())
    # the code that measures and filters (the estimator, its tables, the looming and its
    # filters, frame input, this module), not the figures' or the command line's
    pkg = Path(__file__).resolve().parents[1]
    code = [*(pkg / "estimate").rglob("*.py"), *(pkg / "estimate").glob("tables/*.npz"),
            *(pkg / "collision").rglob("*.py"), *(pkg / "io").rglob("*.py"), pkg / "_checks.py",
            Path(__file__).resolve()]
    for src in sorted(code):
        h.update(src.read_bytes())
    root = Path(data_root)
    if not root.is_absolute():
        root = REPO_ROOT / root
    for lens in config.lenses:
        for test in range(1, config.tests + 1):
            meta = root / lens / f"test{test}" / "metadata.csv"
            if meta.exists():
                h.update(meta.read_bytes())
                for p in sorted(meta.parent.glob("frame_*.png")):
                    st = p.stat()
                    h.update(f"{p.name}:{st.st_size}:{int(st.st_mtime)}".encode())
    return h.hexdigest()[:16]


def paper_results(config: ApproachConfig = PAPER, data_root="data/synthetic", *, cache="build/cache",
                  workers: int | None = None, focus_mm: float | None = 1000.0,
                  estimator: str = "exact") -> pd.DataFrame:
    """The paper's experiment measured on the rendered sequences: one tidy table.

    Reads ``<data_root>/<lens>/test<k>`` (``make data``), measures every frame
    (:func:`sequence_blur`) and adds the looming columns (:func:`looming_table`). One row per
    frame with columns ``lens``, ``test``, ``focus_mm`` (the hand focus), ``sigma_true_px``
    (the rendered blur, for reference only) and those of :func:`looming_table`.

    ``estimator="exact"`` (default) is blurlib's: it inverts the PSF model the frames were
    rendered with (``config.psf``, checked against each sequence's metadata), so the
    experiment measures what its camera makes. ``estimator="hu2006"`` is the paper's
    (:mod:`blurlib.estimate.hu2006`, its defaults), which assumes a Gaussian whatever the
    lens. ``focus_mm`` is the focus distance of the focus-referenced truth
    (:func:`looming_table`; None: the object's truth only).

    The measured table is cached under ``cache`` (relative to the repository), keyed by the
    configuration, the estimator's source and the data files; ``cache=None`` disables it.
    """
    if not isinstance(config, ApproachConfig):
        raise TypeError(f"config must be an ApproachConfig, got {type(config).__name__}")
    cache_file = None
    if cache is not None:
        cdir = Path(cache)
        if not cdir.is_absolute():
            cdir = REPO_ROOT / cdir
        tag = "" if estimator == "exact" else f"_{estimator}"
        cache_file = cdir / f"paper_results{tag}_{_data_fingerprint(data_root, config)}_{focus_mm}.csv"
        if cache_file.exists():
            return pd.read_csv(cache_file)
    tables = []
    workers = workers or (os.cpu_count() or 1)
    for lens, test, seq in _synthetic_sequences(config, data_root):
        cols = seq.metadata["columns"]
        rendered = sorted({str(p) for p in cols.get("psf", [config.psf])})
        if rendered != [config.psf]:
            raise ValueError(f"config.psf is {config.psf!r} but {lens} test {test} in {data_root} was "
                             f"rendered with psf {rendered}: re-render it (make data) or pass its config")
        settings = {"psf": config.psf} if estimator == "exact" else {}
        blur = sequence_blur(seq, window=config.window, settings=settings, estimator=estimator, workers=workers,
                             progress=False)
        tab = looming_table(blur, ma_window=config.ma_window, ma_mode=config.ma_mode, focus_mm=focus_mm)
        tab.insert(0, "lens", lens)
        tab.insert(1, "test", test)
        tab.insert(2, "focus_mm", np.asarray(cols["focus_mm"], float))
        tab["sigma_true_px"] = np.asarray(cols["sigma_total_px"], float)
        tables.append(tab)
    df = pd.concat(tables, ignore_index=True)
    if cache_file is not None:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        with atomic_open(cache_file, "w", newline="") as fh:  # a killed run leaves no half cache
            df.to_csv(fh, index=False, float_format="%.9g")
        # the table as every later call reads it back: the first run's figures are then the
        # same bytes as a re-run's (make figures after make test, in CI)
        return pd.read_csv(cache_file)
    return df


#: The estimators of :func:`paper_results_by_estimator`, the paper's first.
ESTIMATOR_LABELS = {"hu2006": "Hu & de Haan (2006), the paper's estimator", "exact": "blurlib's exact estimator"}


def paper_results_by_estimator(config: ApproachConfig = PAPER, data_root="data/synthetic", *,
                               cache="build/cache", workers: int | None = None,
                               focus_mm: float | None = 1000.0, estimators=("hu2006", "exact")) -> pd.DataFrame:
    """:func:`paper_results` for each estimator, one table with an ``estimator`` column.

    The figures of the paper (3-10) are drawn from it, a panel per estimator: the paper's as
    published beside blurlib's (:data:`ESTIMATOR_LABELS`).
    """
    bad = [e for e in estimators if e not in ESTIMATORS]
    if bad or not estimators:
        raise ValueError(f"estimators must be a non-empty sequence of {sorted(ESTIMATORS)}, got {estimators!r}")
    parts = [paper_results(config, data_root, cache=cache, workers=workers, focus_mm=focus_mm, estimator=e)
             .assign(estimator=e) for e in estimators]
    df = pd.concat(parts, ignore_index=True)
    return df[["estimator"] + [c for c in df.columns if c != "estimator"]]


#: The truths :func:`summarise` measures errors against: the object's looming ``v / R``
#: (``error_*``) and the focus-referenced looming L_f (``error_focus_*``, docs/theory.md).
TRUTHS = {"object": "error_{}", "focus": "error_focus_{}"}


def summarise(results: pd.DataFrame, method: str = "paper", truth: str = "object") -> pd.DataFrame:
    """Looming error per lens x test x filter over the frames where the blur is valid.

    ``truth`` is ``"object"`` (errors against ``v / R``, the columns ``error_*``) or
    ``"focus"`` (against the focus-referenced L_f, ``error_focus_*``: only frames where L_f
    is defined, :func:`blurlib.collision.looming.focus_looming`). A table with an
    ``estimator`` column is summarised per estimator too.

    Columns: ``estimator`` (when ``results`` has it), ``method``, ``truth``, ``lens``,
    ``test``, ``focus_mm`` (the run's hand focus, when ``results`` has it), ``filter`` (raw, ma, kalman), ``mean_abs_error``, ``max_abs_error``,
    ``mean_error`` (signed: estimate minus true), ``min_range_mm``, ``max_range_mm``,
    ``n_frames``.
    """
    if not isinstance(results, pd.DataFrame):
        raise TypeError(f"results must be a pandas DataFrame (paper_results), got {type(results).__name__}")
    if truth not in TRUTHS:
        raise ValueError(f"truth must be one of {sorted(TRUTHS)}, got {truth!r}")
    cols = [TRUTHS[truth].format(f) for f in ("raw", "ma", "kalman")]
    need = ["lens", "test", "range_mm", "blur_valid"] + cols
    missing = [c for c in need if c not in results]
    if missing:
        hint = " (pass focus_mm to looming_table / paper_results)" if truth == "focus" else ""
        raise ValueError(f"results is missing the columns {missing} (expected paper_results' table){hint}")
    keys = (["estimator"] if "estimator" in results else []) + ["lens", "test"]
    rows = []
    for key, g in results.groupby(keys, sort=False):
        key = dict(zip(keys, key if isinstance(key, tuple) else (key,)))
        for f, col in zip(("raw", "ma", "kalman"), cols):
            e = g[col]
            m = g["blur_valid"].astype(bool) & e.notna()
            ee = e[m]
            rows.append({
                **({"estimator": key["estimator"]} if "estimator" in key else {}),
                "method": method, "truth": truth, "lens": key["lens"], "test": int(key["test"]),
                **({"focus_mm": float(g["focus_mm"].iloc[0])} if "focus_mm" in g else {}), "filter": f,
                "mean_abs_error": float(ee.abs().mean()) if len(ee) else math.nan,
                "max_abs_error": float(ee.abs().max()) if len(ee) else math.nan,
                "mean_error": float(ee.mean()) if len(ee) else math.nan,
                "min_range_mm": float(g.loc[m, "range_mm"].min()) if m.any() else math.nan,
                "max_range_mm": float(g.loc[m, "range_mm"].max()) if m.any() else math.nan,
                "n_frames": int(m.sum()),
            })
    return pd.DataFrame(rows)
