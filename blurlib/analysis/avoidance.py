"""Closed-loop obstacle avoidance: drive at a wall, stop when the looming warning fires.

A robot drives straight at a wall carrying the checkerboard at a constant speed ``v``
(mm/frame). Each frame is rendered (:func:`blurlib.simulate.camera.render`, seeded per frame), a cue
is measured from the image alone, the looming is formed online by a
:class:`blurlib.collision.monitor.LoomingMonitor` per cue (:func:`blurlib.collision.looming.looming` against the
previous frame, then a *trailing* moving average, :func:`blurlib.collision.filters.moving_average`: only
past frames, what a robot can run, at constant cost per frame), and the robot stops at the
first frame where :func:`blurlib.collision.looming.collision_warning` fires, ``L > v / R_min`` (paper
section 2.1).

Cues (``cue``):

* ``"blur"``: the paper's ``L = Δr / r`` on the mean blur (:func:`blurlib.estimate.mean_blur`);
* ``"blur_finite"``: the finite-focus form ``L = Δσ / (σ + c_f)``, ``c_f = offset_px`` given
  by the caller (docs/theory.md, "Looming"; e.g. from :func:`blurlib.analysis.calibrate.calibrate_focus_offset`
  or the optics);
* ``"scale"``: the projected texture scale (:func:`blurlib.collision.cues.projected_scale`), ``power=1``.

The trajectory does not depend on the cue until the robot stops, so :func:`closed_loop_cues`
runs several cues on one drive (the same frames): each cue's result is exactly what a
separate run with that cue would give.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .._checks import _abbrev, _int, _number, _positive
from ..simulate.camera import Checkerboard, render
from ..collision.cues import projected_scale
from ..collision.looming import looming_threshold, true_looming
from ..collision.monitor import LoomingMonitor
from ..simulate.optics import Camera
from ..simulate.optics import paper_camera

__all__ = ["CUES", "AvoidanceResult", "closed_loop", "closed_loop_cues", "stop_table"]

#: The cues a robot can run, see the module docstring.
CUES = ("blur", "blur_finite", "scale")


@dataclass(frozen=True)
class AvoidanceResult:
    """One cue's run of the closed loop.

    Attributes
    ----------
    cue : str
        ``"blur"``, ``"blur_finite"`` or ``"scale"``.
    stopped : bool
        Whether the warning fired before the drive ended.
    stop_range_mm : float
        Range to the wall (mm) at the frame where the warning fired; NaN if it never did.
    stop_frame : int
        Index of that frame (frame 0 at ``start_mm``); -1 if it never fired.
    n_frames : int
        Frames rendered for this cue (up to and including the stop frame).
    crashed : bool
        The warning never fired and the robot reached the bumper range.
    speed_mm : float
        Speed v (mm/frame).
    r_min_mm : float
        Minimum safe range (mm).
    threshold : float
        The warning threshold ``v / R_min`` (1/frame).
    log : pandas.DataFrame
        Per frame: ``frame``, ``range_mm``, ``cue_value`` (px), ``looming_raw``,
        ``looming_ma`` (trailing), ``looming_true`` (1/frame), ``warning``.
    """

    cue: str
    stopped: bool
    stop_range_mm: float
    stop_frame: int
    n_frames: int
    crashed: bool
    speed_mm: float
    r_min_mm: float
    threshold: float
    log: pd.DataFrame = field(repr=False, compare=False)

    def summary(self) -> dict:
        """The scalar fields as a dict (one table row)."""
        return {k: getattr(self, k) for k in ("cue", "stopped", "stop_range_mm", "stop_frame",
                                              "n_frames", "crashed", "speed_mm", "r_min_mm",
                                              "threshold")}




def closed_loop_cues(camera: Camera, cues=CUES, *, offset_px: float = 0.0, start_mm: float = 1000.0,
                     speed_mm: float = 20.0, r_min_mm: float = 300.0, ma_window: int = 15,
                     window=0.5, scale_window=1.0, seed: int = 0, target=None,
                     bumper_mm: float = 100.0, max_frames: int = 60) -> dict:
    """Drive at the wall once and run several cues' warnings on the same frames.

    Parameters
    ----------
    camera : blurlib.simulate.optics.Camera
        The robot's camera (lens, focus, sensor); frames are 640 x 480 for the paper camera.
    cues : sequence of str
        Any of :data:`CUES`, each at most once.
    offset_px : float
        Blur offset ``c_f`` (px, the unit of :func:`blurlib.estimate.mean_blur`) of the
        ``"blur_finite"`` cue, finite. Usually >= 0; a fitted offset can be slightly
        negative when the in-focus floor outweighs the focus term (the 4.3 mm lens).
    start_mm : float
        Range to the wall at frame 0 (mm).
    speed_mm : float
        Constant speed v (mm/frame), > 0.
    r_min_mm : float
        Minimum safe range R_min (mm), > 0. One larger than ``start_mm`` makes the robot stop
        at the first frame with a looming value (frame 1).
    ma_window : int
        Trailing moving-average window (frames), 1-100.
    window : float or (x0, y0, x1, y1)
        Blur window (:func:`blurlib.estimate.mean_blur`; default the central half).
    scale_window : float or (x0, y0, x1, y1)
        Projected-scale window (:func:`blurlib.collision.cues.projected_scale`; default the whole frame,
        which keeps two edge lines in view to a nearer range).
    seed : int
        Seed of the sensor noise; frame ``k`` uses child ``k`` of ``SeedSequence(seed)``.
    target : blurlib.simulate.camera.Checkerboard, optional
        The wall's texture; default the paper's 30 mm checkerboard.
    bumper_mm : float
        The drive ends (a crash, for cues that have not fired) when the next step would bring
        the range below this (mm); > focal length.
    max_frames : int
        At most this many frames (2-1000).

    Returns
    -------
    dict of str to AvoidanceResult
        One result per cue, in the order given.

    Raises
    ------
    TypeError
        ``camera`` is not a Camera, a cue is not a str, a number is not a real number, or
        ``ma_window`` / ``max_frames`` / ``seed`` is not an int.
    ValueError
        An unknown or repeated cue, no cue, a non-positive speed, range or ``r_min_mm``,
        ``start_mm <= bumper_mm``, ``bumper_mm`` not beyond the focal length, a non-finite
        ``offset_px``, or an int out of range.
    """
    if not isinstance(camera, Camera):
        raise TypeError(f"camera must be a blurlib.simulate.optics.Camera, got {type(camera).__name__}")
    if isinstance(cues, str) or not hasattr(cues, "__iter__"):
        raise TypeError(f"cues must be a sequence of names from {CUES}, got {_abbrev(cues)}")
    cues = list(cues)
    if not cues:
        raise ValueError(f"cues must name at least one of {CUES}, got {cues!r}")
    for c in cues:
        if not isinstance(c, str):
            raise TypeError(f"cues must be names from {CUES}, got {_abbrev(c)} in {cues!r}")
        if c not in CUES:
            raise ValueError(f"cues must be names from {CUES}, got {c!r}")
    if len(set(cues)) != len(cues):
        raise ValueError(f"cues must not repeat a name, got {cues!r}")
    off = _number("offset_px", offset_px, "a finite number (px)")
    if not math.isfinite(off):
        raise ValueError(f"offset_px must be a finite number (px), got {offset_px!r}")
    start = _positive("start_mm", start_mm)
    v = _positive("speed_mm", speed_mm)
    r_min = _positive("r_min_mm", r_min_mm)
    bumper = _positive("bumper_mm", bumper_mm)
    if bumper <= camera.lens.focal_length_mm:
        raise ValueError(f"bumper_mm must exceed the focal length {camera.lens.focal_length_mm} mm, "
                         f"got {bumper_mm!r}")
    if start <= bumper:
        raise ValueError(f"start_mm must exceed bumper_mm ({bumper} mm), got {start_mm!r}")
    ma_window = _int("ma_window", ma_window, 1, 100)
    max_frames = _int("max_frames", max_frames, 2, 1000)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TypeError(f"seed must be a non-negative int, got {_abbrev(seed)}")
    target = Checkerboard() if target is None else target

    thr = looming_threshold(v, r_min)
    children = np.random.SeedSequence(int(seed)).spawn(max_frames)
    offsets = {"blur": 0.0, "blur_finite": off}
    # one online monitor per cue (blurlib.collision.monitor): constant work per frame, and exactly the
    # offline looming -> trailing moving average -> warning on the frames so far
    monitors = {c: LoomingMonitor(speed=v, r_min=r_min, ma_window=ma_window, offset=offsets.get(c, 0.0),
                                  window=window, history=None) for c in cues}
    blur_cues = [c for c in cues if c != "scale"]
    fired = {c: -1 for c in cues}
    ranges = []
    crashed = False
    for k in range(max_frames):
        R = start - k * v
        ranges.append(R)
        img = render(camera, target, float(R), seed=np.random.default_rng(children[k])).image
        if blur_cues:  # measured once per frame, shared by the blur cues (no valid block: NaN)
            blur = monitors[blur_cues[0]].measure(img)
        scale = projected_scale(img, scale_window) if "scale" in cues else np.nan
        for c in cues:
            if fired[c] >= 0:
                continue
            state = monitors[c].update_cue(scale if c == "scale" else blur)
            if state.warning:
                fired[c] = k
        if all(f >= 0 for f in fired.values()):
            break
        if R - v < bumper:
            crashed = True
            break

    out = {}
    for c in cues:
        hist = monitors[c].history()
        n = len(hist)
        rng = np.asarray(ranges[:n])
        log = pd.DataFrame({"frame": np.arange(n), "range_mm": rng, "cue_value": hist["blur"].to_numpy(float),
                            "looming_raw": hist["looming_raw"].to_numpy(float),
                            "looming_ma": hist["looming"].to_numpy(float),
                            "looming_true": true_looming(rng), "warning": hist["warning"].to_numpy(bool)})
        k = fired[c]
        out[c] = AvoidanceResult(cue=c, stopped=k >= 0, stop_range_mm=float(rng[k]) if k >= 0 else np.nan,
                                 stop_frame=k, n_frames=n, crashed=(k < 0 and crashed),
                                 speed_mm=v, r_min_mm=r_min, threshold=thr, log=log)
    return out


def closed_loop(camera: Camera, cue: str = "blur", **kwargs) -> AvoidanceResult:
    """One cue's closed-loop run: drive at the wall, stop when its warning fires.

    Parameters
    ----------
    camera : blurlib.simulate.optics.Camera
        The robot's camera.
    cue : {"blur", "blur_finite", "scale"}
        The cue (module docstring); ``"blur_finite"`` takes ``offset_px``.
    **kwargs
        As :func:`closed_loop_cues` (``offset_px``, ``start_mm``, ``speed_mm``, ``r_min_mm``,
        ``ma_window``, ``window``, ``scale_window``, ``seed``, ``target``, ``bumper_mm``,
        ``max_frames``).

    Returns
    -------
    AvoidanceResult

    Examples
    --------
    >>> from blurlib.simulate.optics import paper_camera
    >>> r = closed_loop(paper_camera("4.3mm"), "scale", start_mm=500.0, r_min_mm=1000.0, seed=1)
    >>> r.stopped, r.stop_frame   # at once, once the trailing average holds its 15 values
    (True, 15)
    """
    if not isinstance(cue, str):
        raise TypeError(f"cue must be one of {CUES}, got {_abbrev(cue)}")
    return closed_loop_cues(camera, [cue], **kwargs)[cue]


def stop_table(lenses=("25mm", "8mm", "4.3mm"), *, offsets_px=None, ma_windows=(15,), cues=CUES,
               focus_mm: float = 1000.0, **kwargs):
    """Where each cue stops the robot, per lens and moving-average window.

    Parameters
    ----------
    lenses : sequence of str
        Paper lens names (:func:`blurlib.simulate.optics.paper_camera`).
    offsets_px : dict of str to float, optional
        ``c_f`` (px) per lens for ``"blur_finite"``; required if that cue is run.
    ma_windows : sequence of int
        Trailing moving-average windows (frames); one drive per lens and window.
    cues : sequence of str
        As :func:`closed_loop_cues`.
    focus_mm : float
        Focus distance of the robot's camera (mm).
    **kwargs
        Passed to :func:`closed_loop_cues` (``start_mm``, ``speed_mm``, ``r_min_mm``,
        ``seed``, ...).

    Returns
    -------
    table : pandas.DataFrame
        One row per lens x window x cue: ``lens``, ``ma_window`` and
        :meth:`AvoidanceResult.summary`, plus ``ideal_stop_mm``, the first range of the drive
        below ``r_min_mm`` (where a perfect looming would fire).
    logs : pandas.DataFrame
        The per-frame logs, with ``lens``, ``ma_window`` and ``cue`` columns.
    """

    cues = list(cues)
    if "blur_finite" in cues and not isinstance(offsets_px, dict):
        raise TypeError(f"offsets_px must be a dict lens -> c_f (px) for the 'blur_finite' cue, "
                        f"got {_abbrev(offsets_px)}")
    rows, logs = [], []
    for lens in lenses:
        cam = paper_camera(lens, focus_mm=focus_mm)
        if "blur_finite" in cues and lens not in offsets_px:
            raise ValueError(f"offsets_px must have an entry for lens {lens!r}, got keys {sorted(offsets_px)}")
        off = float(offsets_px[lens]) if "blur_finite" in cues else 0.0
        for w in ma_windows:
            res = closed_loop_cues(cam, cues, offset_px=off, ma_window=w, **kwargs)
            for c, r in res.items():
                s = r.summary()
                start = r.log["range_mm"].iloc[0]
                k = math.floor((start - r.r_min_mm) / r.speed_mm) + 1
                s["ideal_stop_mm"] = start - k * r.speed_mm if start >= r.r_min_mm else start - r.speed_mm
                rows.append({"lens": lens, "ma_window": int(w), **s})
                logs.append(r.log.assign(lens=lens, ma_window=int(w), cue=c))
    return pd.DataFrame(rows), pd.concat(logs, ignore_index=True)
