"""Numbers for teaching: one camera state explained, and an approach prepared for animation.

Two consumers of the library, for notebook 10 (the interactive defocus and looming explorer)
and for the approach animation that ``make figures`` writes; the drawing is in
:mod:`blurlib.plotting` (:func:`~blurlib.plotting.fig20_defocus_explorer`,
:func:`~blurlib.plotting.approach_animation`), which calls these functions: this module
computes, it draws nothing.

* :func:`explore` takes a :class:`DefocusState` (focal length, f-number, focus distance and
  range: the notebook's sliders) and returns a :class:`DefocusView`: the thin-lens geometry
  of that state (image distances, the blur circle, depth of field; docs/theory.md, "Thin lens
  and the circle of confusion"), a rendered checkerboard frame at that range
  (:func:`blurlib.simulate.camera.render`) and its blur map (:func:`blurlib.estimate.blur_map`), and the
  model blur and looming along an approach: the true looming, the paper's form ``dc / c`` and
  the finite-focus form ``dc / (c + c_f)`` (docs/theory.md, "Looming").
* :func:`approach_movie` takes a rendered approach (``make data``) and returns an
  :class:`ApproachMovie`: per frame the window blur, the looming formed online (a trailing
  moving average, :func:`blurlib.collision.filters.moving_average`) and the collision warning
  ``L > v / R_min`` (:func:`blurlib.collision.looming.collision_warning`), and the blur maps of the
  frames to be shown.

Lengths in mm, image quantities in pixels, looming in 1/frame.

References
----------
The looming cue, the paper's form ``L = dr / r`` and the warning: "Monocular Vision, Optical
Blur and Visual Looming as a Basis for Mobile Robot Obstacle Avoidance".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np
import pandas as pd

from ._checks import _abbrev, _int, _number, _positive
from .simulate.camera import Checkerboard, Frame, render
from .io.datasets import ImageSequence
from .estimate import BlurMap, WindowStats, blur_map
from .analysis.experiment import looming_table, sequence_blur
from .collision.looming import collision_warning, looming, looming_threshold, true_looming
from .collision.monitor import warmed_up
from .simulate.optics import (
    SENSOR_PITCH_MM,
    Camera,
    Lens,
    blur_at_infinity_mm,
    blur_circle_mm,
    blur_circle_px,
    blur_constant_mm2,
    blur_sigma_px,
    depth_of_field,
    magnification,
)

__all__ = ["DefocusState", "DefocusView", "explore", "ApproachMovie", "approach_movie"]




# --- one camera state -------------------------------------------------------------------------
@dataclass(frozen=True)
class DefocusState:
    """What the explorer's sliders set, and the fixed parts of the scene.

    Parameters
    ----------
    focal_length_mm : float
        Focal length f (mm). Default 25 (the paper's longest lens).
    f_number : float
        Relative aperture N; the aperture diameter is f / N (mm). Default 2.8.
    focus_mm : float
        Focus distance s_f (mm), > f. Default 1000 (the paper's hand focus).
    range_mm : float
        Distance s of the checkerboard (mm), > f. Default 700.
    speed_mm : float
        Approach step (mm per frame) of the looming curves. Default 20 (the paper's).
    start_mm, stop_mm : float
        The approach the curves follow, from ``start_mm`` down to ``stop_mm`` (mm),
        ``start_mm > stop_mm > f``. Default 2000 to 150 mm.
    width_px, height_px : int
        Size of the rendered frame (px): a central crop of the paper's sensor (7.4 um pixels),
        small so that a redraw takes about a second. Default 320 x 240.
    square_mm : float
        Checkerboard square (mm). Default 30 (the paper's target).
    window : float
        Central window over which the blur is averaged (fraction of each side). Default 0.5.
    seed : int
        Seed of the sensor noise of the rendered frame. Default 0.
    """

    focal_length_mm: float = 25.0
    f_number: float = 2.8
    focus_mm: float = 1000.0
    range_mm: float = 700.0
    speed_mm: float = 20.0
    start_mm: float = 2000.0
    stop_mm: float = 150.0
    width_px: int = 320
    height_px: int = 240
    square_mm: float = 30.0
    window: float = 0.5
    seed: int = 0

    def __post_init__(self):
        f = _positive("focal_length_mm", self.focal_length_mm)
        _positive("f_number", self.f_number)
        for name in ("focus_mm", "range_mm", "stop_mm", "start_mm"):
            v = _positive(name, getattr(self, name))
            if v <= f:
                raise ValueError(f"{name} must exceed the focal length {f:g} mm, got {getattr(self, name)!r}")
        if not self.start_mm > self.stop_mm:
            raise ValueError(f"start_mm must exceed stop_mm, got start_mm={self.start_mm!r}, "
                             f"stop_mm={self.stop_mm!r}")
        _positive("speed_mm", self.speed_mm)
        if self.speed_mm >= self.start_mm - self.stop_mm:
            raise ValueError(f"speed_mm must be smaller than start_mm - stop_mm "
                             f"({self.start_mm - self.stop_mm:g} mm), got {self.speed_mm!r}")
        _int("width_px", self.width_px, 32, 4096)
        _int("height_px", self.height_px, 32, 4096)
        _positive("square_mm", self.square_mm)
        w = _positive("window", self.window)
        if w > 1:
            raise ValueError(f"window must be a fraction in (0, 1], got {self.window!r}")
        _int("seed", self.seed, 0, 2**63 - 1)

    @property
    def camera(self) -> Camera:
        """The camera of this state: lens f/N on a crop of the paper's sensor, focused at s_f."""
        return Camera(Lens(float(self.focal_length_mm), float(self.f_number)),
                      pixel_pitch_mm=SENSOR_PITCH_MM, width_px=int(self.width_px),
                      height_px=int(self.height_px), focus_mm=float(self.focus_mm))

    @property
    def approach_mm(self) -> np.ndarray:
        """Ranges of the approach (mm): ``start_mm`` down to ``stop_mm`` in ``speed_mm`` steps."""
        n = int(math.floor((self.start_mm - self.stop_mm) / self.speed_mm + 1e-9)) + 1
        return self.start_mm - self.speed_mm * np.arange(n)


@dataclass(frozen=True, eq=False)
class DefocusView:
    """Everything the explorer shows for one :class:`DefocusState` (see :func:`explore`).

    Attributes
    ----------
    state : DefocusState
    camera : blurlib.simulate.optics.Camera
    optics : dict
        Thin-lens numbers of the state: ``aperture_mm`` (A = f/N), ``sensor_mm`` (v_f, the
        lens-to-sensor distance: the image of the focus plane), ``image_mm`` (v, where the
        target's image forms), ``blur_circle_mm`` and ``blur_circle_px`` (c), ``sigma_px``
        (the Gaussian model sigma with the in-focus floor), ``blur_at_infinity_px`` (c_f),
        ``dof_near_mm`` and ``dof_far_mm`` (where c <= 1 px), ``magnification``, ``side``
        (``"near"``, ``"far"`` or ``"focus"``: the target relative to the focus plane) and, at
        the current range after one step of ``speed_mm``, ``looming_true``,
        ``looming_paper`` and ``looming_finite`` (1/frame).
    frame : blurlib.simulate.camera.Frame
        The rendered checkerboard at ``range_mm`` (its ground truth included).
    bmap : blurlib.estimate.BlurMap
        Its blur map.
    measured : blurlib.estimate.WindowStats
        The blur map's statistics in the central window (px).
    curves : pandas.DataFrame
        Along the approach, one row per range: ``range_mm``, ``blur_circle_px`` (c),
        ``sigma_px`` (model, with floor), ``looming_true``, ``looming_paper`` (``dc / c``),
        ``looming_finite`` (``dc / (c + c_f)`` nearer than focus, ``dc / (c - c_f)`` beyond).
    """

    state: DefocusState
    camera: Camera
    optics: dict
    frame: Frame = field(repr=False)
    bmap: BlurMap = field(repr=False)
    measured: WindowStats
    curves: pd.DataFrame = field(repr=False)

    def table(self) -> pd.DataFrame:
        """The curves plus one row for the current range (``current`` True), for a CSV.

        Columns: the state's ``focal_length_mm``, ``f_number``, ``focus_mm``; ``range_mm``,
        ``current``, ``blur_circle_px``, ``sigma_px``, ``looming_true``, ``looming_paper``,
        ``looming_finite`` and, on the current row only, ``blur_measured_px`` (the window mean
        of the blur map) and ``n_valid_blocks``.
        """
        o = self.optics
        cur = pd.DataFrame([{
            "range_mm": float(self.state.range_mm), "blur_circle_px": o["blur_circle_px"],
            "sigma_px": o["sigma_px"], "looming_true": o["looming_true"],
            "looming_paper": o["looming_paper"], "looming_finite": o["looming_finite"],
            "blur_measured_px": self.measured.mean, "n_valid_blocks": self.measured.n_valid}])
        curves = self.curves.assign(blur_measured_px=np.nan, n_valid_blocks=np.nan)
        out = pd.concat([curves.assign(current=False), cur.assign(current=True)], ignore_index=True)
        out.insert(0, "focus_mm", float(self.state.focus_mm))
        out.insert(0, "f_number", float(self.state.f_number))
        out.insert(0, "focal_length_mm", float(self.state.focal_length_mm))
        cols = ["focal_length_mm", "f_number", "focus_mm", "range_mm", "current", "blur_circle_px",
                "sigma_px", "looming_true", "looming_paper", "looming_finite", "blur_measured_px",
                "n_valid_blocks"]
        return out[cols]


def _signed_blur_px(camera: Camera, range_mm) -> np.ndarray:
    """``K (1/s - 1/s_f) / p`` (px): the blur circle, negative beyond focus."""
    s = np.asarray(range_mm, float)
    return blur_constant_mm2(camera) * (1.0 / s - 1.0 / camera.focus_mm) / camera.pixel_pitch_mm


def _loomings(camera: Camera, ranges: np.ndarray) -> dict:
    """True, paper-form and finite-focus-form looming of the model blur along ``ranges``."""
    c = np.asarray(blur_circle_px(camera, ranges), float)
    signed = _signed_blur_px(camera, ranges)
    c_f = blur_at_infinity_mm(camera) / camera.pixel_pitch_mm
    # c + c_f = K/s nearer than focus; beyond it c_f - c = K/s: looming of -c with offset c_f
    return {"looming_true": true_looming(ranges),
            "looming_paper": looming(c),
            "looming_finite": looming(signed, offset=c_f)}


@lru_cache(maxsize=16)
def _frame_and_map(camera: Camera, range_mm: float, square_mm: float, seed: int):
    """Render and measure one frame; cached, since a widget redraws the same state often.

    The frame is rendered with the defocus disc and measured with the same PSF model
    (``psf=frame.psf``): read as a Gaussian, a disc-blurred edge reads about 10-20 % high
    (docs/psf-models.md)."""
    frame = render(camera, Checkerboard(square_mm=square_mm), range_mm, seed=seed)
    frame.image.setflags(write=False)
    return frame, blur_map(frame.image, psf=frame.psf)


def explore(state: DefocusState | None = None, **changes) -> DefocusView:
    """The thin-lens geometry, a rendered frame and its blur map, and the looming of one state.

    Parameters
    ----------
    state : DefocusState, optional
        The state; default :class:`DefocusState` ().
    **changes
        Fields of :class:`DefocusState` to change (the sliders: ``focal_length_mm``,
        ``f_number``, ``focus_mm``, ``range_mm``; or any other field).

    Returns
    -------
    DefocusView

    Notes
    -----
    The model blur is the thin lens of :mod:`blurlib.simulate.optics` (docs/theory.md, "Thin lens and the
    circle of confusion"): ``v = 1 / (1/f - 1/s)``, ``c = A |v - v_f| / v`` on the sensor, which
    is ``A f |s - s_f| / (s (s_f - f))``. Along the approach the paper's looming ``dc / c`` is
    exact only for a lens focused at infinity; with finite focus ``c + c_f = K / s`` nearer
    than focus, so ``dc / (c + c_f)`` is the true looming there (and ``dc / (c - c_f)``
    beyond focus, where the blur shrinks as the target approaches); docs/theory.md, "Looming".
    The rendered frame is measured by the estimator, which never sees the geometry.

    Examples
    --------
    >>> v = explore(range_mm=700.0)
    >>> round(v.optics["blur_circle_px"], 2), v.optics["side"]
    (13.26, 'near')
    """
    if state is None:
        state = DefocusState()
    elif not isinstance(state, DefocusState):
        raise TypeError(f"state must be a DefocusState or None, got {type(state).__name__}")
    if changes:
        unknown = sorted(set(changes) - set(DefocusState.__dataclass_fields__))
        if unknown:
            raise TypeError(f"explore got unknown fields {unknown}; expected fields of DefocusState")
        state = replace(state, **changes)
    cam = state.camera
    f, s, sf = cam.lens.focal_length_mm, float(state.range_mm), cam.focus_mm
    A = cam.lens.aperture_mm
    v = 1.0 / (1.0 / f - 1.0 / s)
    vf = 1.0 / (1.0 / f - 1.0 / sf)
    near, far = depth_of_field(cam, 1.0)
    pair = np.array([s + state.speed_mm, s])
    now = {k: float(val[-1]) for k, val in _loomings(cam, pair).items()}
    optics = {
        "aperture_mm": A, "sensor_mm": vf, "image_mm": v,
        "blur_circle_mm": float(blur_circle_mm(cam, s)), "blur_circle_px": float(blur_circle_px(cam, s)),
        "sigma_px": float(blur_sigma_px(cam, s)),
        "blur_at_infinity_px": blur_at_infinity_mm(cam) / cam.pixel_pitch_mm,
        "dof_near_mm": near, "dof_far_mm": far, "magnification": float(magnification(cam.lens, s)),
        "side": "focus" if s == sf else ("near" if s < sf else "far"), **now,
    }
    ranges = state.approach_mm
    curves = pd.DataFrame({"range_mm": ranges,
                           "blur_circle_px": np.asarray(blur_circle_px(cam, ranges), float),
                           "sigma_px": np.asarray(blur_sigma_px(cam, ranges), float),
                           **_loomings(cam, ranges)})
    frame, bmap = _frame_and_map(cam, s, float(state.square_mm), int(state.seed))
    return DefocusView(state, cam, optics, frame, bmap, bmap.stats(state.window), curves)


# --- an approach, for the animation -------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ApproachMovie:
    """A rendered approach measured frame by frame, as a robot would see it (:func:`approach_movie`).

    Attributes
    ----------
    name : str
        The sequence's label.
    table : pandas.DataFrame
        One row per frame: ``frame``, ``range_mm``, ``blur_mean`` (px), ``blur_valid``,
        ``looming_raw``, ``looming_ma`` (trailing moving average), ``looming_true``
        (1/frame), ``warning`` (``looming_ma > v / R_min`` once the average holds ``ma_window`` values, as the monitor) and ``shown`` (the frame is in
        the animation).
    shown : tuple of int
        Indices of the frames the animation shows, in order.
    images : tuple of numpy.ndarray
        Those frames.
    bmaps : tuple of blurlib.estimate.BlurMap
        Their blur maps.
    first_warning : int
        Index of the first frame where the warning fires; -1 if it never does.
    speed_mm, r_min_mm, threshold : float
        Approach speed v (mm/frame), minimum safe range R_min (mm) and ``v / R_min`` (1/frame).
    offset_px : float
        Finite-focus offset c_f (px) used in the looming (0: the paper's ``dr / r``).
    ma_window : int
        Trailing moving-average window (frames).
    window : float
        The averaging window (fraction of each side).
    """

    name: str
    table: pd.DataFrame = field(repr=False)
    shown: tuple
    images: tuple = field(repr=False)
    bmaps: tuple = field(repr=False)
    first_warning: int
    speed_mm: float
    r_min_mm: float
    threshold: float
    offset_px: float
    ma_window: int
    window: float


def approach_movie(sequence: ImageSequence, *, r_min_mm: float = 400.0, offset_px: float = 0.0,
                   ma_window: int = 15, every: int = 2, window: float = 0.5,
                   blur: pd.DataFrame | None = None) -> ApproachMovie:
    """Measure an approach online and pick the frames of its animation.

    Each frame's blur is averaged over the central window (:func:`blurlib.analysis.experiment.sequence_blur`),
    the looming ``L = dr / (r + c_f)`` is formed and smoothed by a *trailing* moving average
    (only past frames, what a robot can run: :func:`blurlib.analysis.experiment.looming_table` with
    ``ma_mode="trailing"``) and the warning fires where it exceeds ``v / R_min``
    (:func:`blurlib.collision.looming.collision_warning`, paper section 2.1).

    Parameters
    ----------
    sequence : blurlib.io.datasets.ImageSequence
        The frames in approach order with their ``range_mm`` (mm) at a constant step, e.g.
        :func:`blurlib.io.datasets.load_synthetic`. The range gives the speed and the true
        looming only; the blur and the warning come from the images.
    r_min_mm : float
        Minimum safe range R_min (mm), > 0. Default 400.
    offset_px : float
        Finite-focus offset c_f (px), finite; e.g. from :func:`blurlib.analysis.calibrate.calibrate_focus_offset`
        on another run of the same camera. Default 0, the paper's form.
    ma_window : int
        Trailing moving-average window (frames), 1-100. Default 15 (the paper's).
    every : int
        Show every ``every``-th frame (1-20), always including the last frame and the first
        frame with a warning. Default 2.
    window : float
        Central averaging window (fraction of each side, (0, 1]). Default 0.5.
    blur : pandas.DataFrame, optional
        The sequence's :func:`~blurlib.analysis.experiment.sequence_blur` table if already measured
        (e.g. rows of :func:`blurlib.analysis.experiment.paper_results`); measured here if None.

    Returns
    -------
    ApproachMovie

    Raises
    ------
    TypeError
        ``sequence`` is not an ImageSequence, or an argument has the wrong type.
    ValueError
        Fewer than 3 frames, ranges unknown or not at a constant decreasing step, ``blur``
        with another number of rows, or an argument out of range.
    """
    if not isinstance(sequence, ImageSequence):
        raise TypeError(f"sequence must be a blurlib.io.datasets.ImageSequence, got {type(sequence).__name__}")
    n = len(sequence)
    if n < 3:
        raise ValueError(f"sequence must have at least 3 frames, got {n}")
    rng = sequence.range_mm
    if rng is None or not np.all(np.isfinite(rng)):
        raise ValueError(f"sequence must carry a finite range_mm per frame (mm), got {_abbrev(rng)}")
    step = -np.diff(np.asarray(rng, float))
    if not (step[0] > 0 and np.allclose(step, step[0], rtol=1e-6, atol=1e-9)):
        raise ValueError(f"sequence.range_mm must decrease at a constant step (mm/frame), "
                         f"got steps {_abbrev(step.tolist())}")
    speed = float(step[0])
    r_min = _positive("r_min_mm", r_min_mm)
    off = _number("offset_px", offset_px, "a finite number (px)")
    if not math.isfinite(off):
        raise ValueError(f"offset_px must be a finite number (px), got {offset_px!r}")
    ma_window = _int("ma_window", ma_window, 1, 100)
    every = _int("every", every, 1, 20)
    w = _positive("window", window)
    if w > 1:
        raise ValueError(f"window must be a fraction in (0, 1], got {window!r}")
    if blur is None:
        blur = sequence_blur(sequence, window=w, progress=False)
    elif not isinstance(blur, pd.DataFrame):
        raise TypeError(f"blur must be a pandas.DataFrame from sequence_blur or None, got {type(blur).__name__}")
    elif len(blur) != n:
        raise ValueError(f"blur must have one row per frame ({n}), got {len(blur)} rows")
    cols = ["frame", "range_mm", "blur_mean", "blur_std", "blur_median", "n_valid_blocks",
            "n_window_blocks", "n_beyond_range"]
    missing = [c for c in cols if c not in blur.columns]
    if missing:
        raise ValueError(f"blur must have columns {missing} (sequence_blur's table), "
                         f"got columns {list(blur.columns)}")
    base = blur[cols].reset_index(drop=True).copy()
    base["range_mm"] = np.asarray(rng, float)
    tab = looming_table(base, ma_window=ma_window, ma_mode="trailing", offset=off)
    # as the monitor: no warning before the trailing average holds its window (warmed_up)
    warn = (np.asarray(collision_warning(tab["looming_ma"].to_numpy(float), speed, r_min), bool)
            & warmed_up(tab["looming_raw"].to_numpy(float), ma_window))
    first = int(np.flatnonzero(warn)[0]) if warn.any() else -1
    shown = set(range(0, n, every)) | {n - 1} | ({first} if first >= 0 else set())
    shown = tuple(sorted(shown))
    out = tab[["frame", "range_mm", "blur_mean", "blur_valid", "looming_raw", "looming_ma",
               "looming_true"]].copy()
    out["warning"] = warn
    out["shown"] = np.isin(np.arange(n), shown)
    images = tuple(np.asarray(sequence.frames[i]) for i in shown)
    bmaps = tuple(blur_map(im, **sequence.settings) for im in images)
    return ApproachMovie(sequence.name, out, shown, images, bmaps, first, speed, r_min,
                         looming_threshold(speed, r_min), off, ma_window, w)
