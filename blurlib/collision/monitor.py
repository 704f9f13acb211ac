"""The online looming monitor: one frame in, one looming state out, as a robot runs it.

:class:`LoomingMonitor` is the offline pipeline of the paper run one frame at a time, in the
spirit of filterpy's ``predict``/``update`` objects: each :meth:`LoomingMonitor.update`
measures the frame's mean blur over a central window (:func:`blurlib.estimate.mean_blur`; or,
with ``statistic="median"``, the median of the window's valid blocks),
forms the looming against the previous frame (:func:`blurlib.collision.looming.looming`, ``L = Δr / r``
or, with ``offset``, the finite-focus form ``Δr / (r + r_f)``), smooths it with the trailing
moving average (:func:`blurlib.collision.filters.moving_average` with ``mode="trailing"``, only past
frames) and, optionally, the Kalman filter (:func:`blurlib.collision.filters.kalman_filter`, one
filterpy ``predict``/``update`` per frame), and raises the collision warning
``L > v / R_min`` (:func:`blurlib.collision.looming.collision_warning`) with the time to contact
``1 / L`` (:func:`blurlib.collision.looming.time_to_contact`).

The states equal the offline functions run on the whole series, bit for bit, including the
start-up (the first frame has no looming; the first ``ma_window - 1`` averages are over the
frames so far) and dropped frames (a NaN blur costs two looming values and shrinks the
average's count). Memory and time per frame are constant: the monitor keeps the previous
blur, the last ``ma_window`` running sums and, if asked, a bounded history of states.

Warming up. A filter that has not started says nothing: the average of the first one or two
looming values is that value, as noisy as the raw looming, and near focus the paper's form
reads it several times too high (a warning at frame 1 that then goes off). So the warning is
held off until the filter has taken ``warmup`` finite looming values since the start (or
the last :meth:`LoomingMonitor.reset`), by default ``ma_window``, the moving average's full
window; ``MonitorState.warming_up`` says so. :func:`warmed_up` is the same rule offline. An
approach that starts inside ``r_min`` is therefore warned at the end of the warm-up, not
before: ``warming_up`` means *no verdict yet*, never *clear*, and a robot should not move
faster than it could stop within the warm-up (``warmup`` frames) until it ends. Set
``warmup=1`` for the old behaviour (a warning from the first looming value).

See docs/realtime.md (a robot's loop, a live camera, videos) and docs/theory.md
("Looming", "Filters").

References
----------
.. [1] D. Raviv and K. Joarder, "The visual looming navigation cue: a unified approach",
       Computer Vision and Image Understanding 79(3), 2000, doi:10.1006/cviu.2000.0868.
.. [2] H. Hu and G. de Haan, "Low cost robust blur estimator", Proc. IEEE International
       Conference on Image Processing, 2006, doi:10.1109/ICIP.2006.312411.
.. [3] R. Labbe, ``filterpy``, https://github.com/rlabbe/filterpy (the predict/update style).
"""

from __future__ import annotations

import math
import os
import warnings
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import cv2
import numpy as np

from .._checks import _abbrev, _choice, _int, _number, _positive
from ..io.datasets import read_image
from ..estimate import BlockStatus, blur_map
from ..estimate.blurmap import _resolve_window
from ..estimate.derivatives import using_workers
from ..estimate.frame import check_camera_options, prepare_frame
from ..estimate.pipeline import window_blur_map
from ..estimate.sensor.defects import DefectMap
from ..estimate.settings import EstimatorSettings, settings_of
from .filters import KALMAN_Q, KALMAN_R, _initial_cov
from .looming import collision_warning, looming, looming_threshold, time_to_contact
from ..estimate.texture import model as _texture
from ..io.datasets import ImageSequence

__all__ = ["LoomingMonitor", "MonitorState", "BlurMeasurement", "ON_ERROR", "STATISTICS", "warmed_up"]

#: Exceptions that make one frame unusable (an unreadable file, an array that is not an image)
#: rather than the run: what ``on_error="nan"`` turns into a NaN state with its reason.
_FRAME_ERRORS = (OSError, ValueError, TypeError, cv2.error)

#: What :meth:`LoomingMonitor.update` does with a frame it cannot read or measure.
ON_ERROR = ("raise", "nan")
_WARN_ON = ("ma", "kalman")
#: The window statistics a frame's blur can be: ``"mean"`` (the paper's measure, the default)
#: or ``"median"`` of the window's valid blocks (:meth:`blurlib.estimate.BlurMap.stats`).
STATISTICS = ("mean", "median")


def warmed_up(looming_raw, warmup: int) -> np.ndarray:
    """Offline form of the monitor's warm-up: True from the frame where ``warmup`` finite
    looming values have been seen (the monitor's ``not warming_up``).

    Parameters
    ----------
    looming_raw : array_like, shape (n,)
        Raw looming per frame (1/time unit), NaN where a frame has none.
    warmup : int
        Finite looming values the filter needs before it may warn (>= 1).

    Returns
    -------
    numpy.ndarray of bool, shape (n,)

    Examples
    --------
    >>> warmed_up([np.nan, 0.1, np.nan, 0.2, 0.3], 2).tolist()
    [False, False, False, True, True]
    """
    n = _int("warmup", warmup, 1)
    raw = np.asarray(looming_raw, dtype=float)
    if raw.ndim != 1:
        raise ValueError(f"looming_raw must be 1-D, got shape {raw.shape}")
    return np.cumsum(np.isfinite(raw)) >= n


class _SettingMismatch(Exception):
    """A setting that does not fit a frame (raised as ``error``, whatever ``on_error``)."""

    def __init__(self, error: Exception):
        super().__init__(str(error))
        self.error = error


def _fits(window, shape) -> bool:
    """Whether a window setting resolves on a frame of this shape (not: let the caller say)."""
    try:
        _resolve_window(window, shape)
    except (TypeError, ValueError):
        return False
    return True


@dataclass(frozen=True)
class BlurMeasurement:
    """One frame's blur over the monitor's window.

    Attributes
    ----------
    blur : float
        Blur sigma (px) of the valid blocks in the window under the monitor's ``statistic``:
        their mean, as :func:`blurlib.estimate.mean_blur` gives it (the default), or their
        median; NaN when the frame is not valid (see ``reason``).
    n_valid_blocks : int
        Valid blocks in the window (0 when the frame could not be measured).
    n_window_blocks : int
        Blocks whose centre lies in the window (0 when the frame could not be measured).
    n_beyond_range : int
        Blocks in the window whose blur is beyond the estimator's range.
    reason : str
        Empty when ``blur`` is a number; else why it is NaN.
    """

    blur: float
    n_valid_blocks: int
    n_window_blocks: int
    n_beyond_range: int
    reason: str = ""


@dataclass(frozen=True)
class MonitorState:
    """The monitor's output for one frame (looming in 1/time unit of ``dt``; 1/frame by default).

    Attributes
    ----------
    frame : int
        Index of the frame since the start or the last :meth:`LoomingMonitor.reset` (0 first).
    blur : float
        The frame's cue: the window's blur (px; its mean, or its median with
        ``statistic="median"``) for :meth:`LoomingMonitor.update`, the value given
        to :meth:`LoomingMonitor.update_cue`; NaN when the frame is not valid.
    n_valid_blocks, n_window_blocks, n_beyond_range : int
        See :class:`BlurMeasurement` (-1 when a cue value was given without them).
    reason : str
        Empty when ``blur`` is a number; else why it is NaN (no valid block and the blocks'
        reasons, too few valid blocks, or the error that kept the frame from being read).
    looming_raw : float
        ``L = Δr / (r + offset)`` against the previous frame; NaN on the first frame and next
        to a NaN blur.
    looming : float
        Trailing moving average of ``looming_raw`` over the last ``ma_window`` frames (NaN
        while the window holds no valid value).
    looming_kalman : float
        The Kalman filter's level (NaN when the monitor runs without Kalman, and before the
        first finite ``looming_raw``).
    warning : bool
        ``looming_used > speed / r_min`` once the filter has warmed up: the object is nearer
        than ``r_min``. NaN looming, and any frame while ``warming_up``, gives False.
    time_to_contact : float
        ``1 / looming_used`` (time units; frames by default); +inf when not approaching, NaN
        when the looming is NaN.
    warming_up : bool
        Fewer than the monitor's ``warmup`` finite looming values so far: no verdict yet (the
        warning is held off; module docstring, "Warming up").
    """

    frame: int
    blur: float
    n_valid_blocks: int
    n_window_blocks: int
    n_beyond_range: int
    reason: str
    looming_raw: float
    looming: float
    looming_kalman: float
    warning: bool
    time_to_contact: float
    warming_up: bool = False

    @property
    def blur_valid(self) -> bool:
        """Whether the frame's blur entered the looming (``blur`` is a number)."""
        return not math.isnan(self.blur)






def _check_window(window):
    """Validate a window up front (a rectangle is checked against each frame's size)."""
    if window is None:
        return None
    if isinstance(window, (float, np.floating)) and not isinstance(window, bool):
        if not 0 < float(window) <= 1:
            raise ValueError(f"window must be a fraction in (0, 1], got {window!r}")
        return float(window)
    if isinstance(window, (str, bytes)) or not hasattr(window, "__len__") or len(window) != 4:
        raise TypeError(
            f"window must be None, a fraction in (0, 1] or (x0, y0, x1, y1) in px, got {_abbrev(window)}"
        )
    vals = []
    for v in window:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not float(v).is_integer():
            raise TypeError(f"window must be (x0, y0, x1, y1) in whole px, got {_abbrev(window)}")
        vals.append(int(v))
    x0, y0, x1, y1 = vals
    if not (0 <= x0 < x1 and 0 <= y0 < y1):
        raise ValueError(f"window must be a non-empty rectangle (0 <= x0 < x1, 0 <= y0 < y1), got {tuple(window)!r}")
    return tuple(vals)




class LoomingMonitor:
    """Online looming from blur, one frame at a time, equal to the offline pipeline.

    Parameters
    ----------
    speed : float
        Approach speed v (mm per time unit of ``dt``; mm/frame by default), > 0.
    r_min : float
        Minimum safe range R_min (mm), > 0: the warning fires when ``L > speed / r_min``.
    ma_window : int, optional
        Trailing moving-average window (frames), >= 1. Default 15, the paper's.
    offset : float, optional
        Finite-focus blur offset ``r_f`` (px, the unit of the blur), finite: looming is
        ``Δr / (r + offset)``. Default 0, the paper's ``Δr / r``.
    window : float or (x0, y0, x1, y1), optional
        The blur window (:func:`blurlib.estimate.mean_blur`): a fraction of each side,
        centred, or a rectangle (px). Default 0.5, the central half.
    statistic : {"mean", "median"}, optional
        The window's blur of a frame: ``"mean"`` (default) of its valid blocks, the paper's
        measure and :func:`blurlib.estimate.mean_blur`'s; ``"median"`` is robust to a
        minority of blocks that read far from the rest, whose changing count makes the mean
        step between frames (docs/own-camera.md says when to choose it). Offline, the
        columns ``blur_mean`` / ``blur_median`` of
        :func:`blurlib.analysis.experiment.sequence_blur`.
    floor : float, optional
        The camera's in-focus blur floor sigma0 (px), >= 0. With a floor the looming is taken
        on the defocus part ``c = sqrt(max(blur^2 - floor^2, 0))`` of each blur, the corrected
        form ``L = Δc / (c + offset)`` nearer than focus (docs/theory.md, "The corrected
        form"; ``floor`` and ``offset = K / R_f`` from
        :func:`blurlib.analysis.calibrate.fit_blur_quadrature`), equal to
        ``QuadratureCalibration.looming``. Default 0: the blur itself.
    psf : str or PSFModel, optional
        The point-spread-function model of the blur estimator (one of
        :data:`blurlib.estimate.PSF_NAMES`, or a measured model), one of its settings. Default
        None: ``settings``'s, else ``"gaussian"``, the model of the paper's re-blur estimator.
    dt : float, optional
        Time between frames (time units; default 1, one frame).
    power : float, optional
        Exponent of the cue's power law in range (:func:`blurlib.collision.looming.looming`); 1 for
        blur (default).
    min_valid_blocks : int, optional
        A frame's blur counts only with at least this many valid blocks in the window.
        Default 1 (what :func:`blurlib.estimate.mean_blur` returns); 3 is
        :func:`blurlib.analysis.experiment.looming_table`'s default.
    max_beyond_fraction : float, optional
        ... and with fewer than this fraction of its edge blocks beyond the estimator's range,
        in (0, 1]. Default 1.0 (no such rule); 0.5 is ``looming_table``'s default.
    kalman : bool, optional
        Also run the Kalman filter (filterpy, one predict/update per frame), equal to
        :func:`blurlib.collision.filters.kalman_filter` on the raw looming. Default False.
    kalman_q, kalman_r : float, optional
        Its process- and measurement-noise variances (:data:`blurlib.collision.filters.KALMAN_Q`,
        :data:`blurlib.collision.filters.KALMAN_R`).
    warn_on : {"ma", "kalman"}, optional
        Which smoothed looming the warning and the time to contact use. Default ``"ma"``, the
        paper's; ``"kalman"`` needs ``kalman=True``.
    warmup : int or None, optional
        Finite looming values the filter takes before the warning may fire (>= 1; module
        docstring, "Warming up"). Default None: ``ma_window``, the average's full window.
    on_error : {"raise", "nan"}, optional
        A frame that cannot be read or measured (a missing or corrupt file, ``None`` from a
        camera, an array that is not an image): ``"raise"`` (default) raises the error;
        ``"nan"`` gives a state with NaN blur and the error as its ``reason``, warns
        (``RuntimeWarning`` naming the frame) and keeps going.
    history : int or None, optional
        States kept for :meth:`history` (a bounded deque): the last ``history`` frames
        (default 1000; 0 keeps none). None keeps every state (memory grows with the run).
    settings : EstimatorSettings, optional
        The blur estimator's settings as one object; or give them by name (``**kwargs``).
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective pixels (:func:`blurlib.find_defects`), repaired in every frame.
    noise : float, optional
        The camera's noise std in grey levels (:func:`blurlib.measure_noise`), used instead
        of each frame's own estimate (a JPEG camera needs it).
    workers : int, optional
        Threads measuring each frame (:func:`blurlib.estimate.blur_map`'s ``workers``: the
        same numbers for any count). Default None: one.
    **kwargs
        The estimator's settings by name (``block``, ``snr``, ``min_edge_pixels``,
        ``precision``, ``texture``, ...: :class:`blurlib.EstimatorSettings`).

    Raises
    ------
    TypeError, ValueError
        An argument of the wrong type or value; the message names it, the value and what
        was expected. An unknown blur setting is a TypeError naming it.

    Notes
    -----
    Equality with the offline pipeline: for frames ``f`` the states give

    * ``blur``: ``mean_blur(f, window, settings, defects=defects, noise=noise)`` (NaN for an
      invalid frame), the ``blur_mean`` column of
      :func:`blurlib.analysis.experiment.sequence_blur`; with ``statistic="median"`` its
      ``blur_median`` column (``looming_table(..., statistic="median")``);
    * ``looming_raw``: ``looming(blur, dt, power=power, offset=offset)``;
    * ``looming``: ``moving_average(looming_raw, ma_window, mode="trailing")``;
    * ``looming_kalman``: ``kalman_filter(looming_raw, dt, q=kalman_q, r=kalman_r)``;
    * ``warning``: ``collision_warning(looming, speed, r_min) & warmed_up(looming_raw, warmup)``;
    * ``time_to_contact``: ``time_to_contact(looming)``,

    the same floating-point operations in the same order, so the numbers are identical
    (tests/test_monitor.py). The moving average keeps the offline running sums (of ``L - L_ref``,
    ``L_ref`` the first finite looming) in a deque of ``ma_window`` entries.

    Examples
    --------
    >>> m = LoomingMonitor(speed=20.0, r_min=400.0, ma_window=3)
    >>> [round(m.update_cue(b).looming_raw, 4) for b in (5.0, 5.1, 5.25)][1:]
    [0.02, 0.0294]
    """

    def __init__(self, speed, r_min, ma_window=15, offset=0.0, window=0.5, psf=None, *,
                 statistic="mean", floor=0.0, dt=1.0, power=1.0, min_valid_blocks=1, max_beyond_fraction=1.0, kalman=False,
                 kalman_q=KALMAN_Q, kalman_r=KALMAN_R, warn_on="ma", warmup=None, on_error="raise",
                 history=1000, settings: EstimatorSettings | None = None, defects=None, noise=None,
                 workers=None, **kwargs):
        self.speed = _positive("speed", speed)
        self.r_min = _positive("r_min", r_min)
        self.threshold = looming_threshold(self.speed, self.r_min)
        self.ma_window = _int("ma_window", ma_window, 1)
        off = _number("offset", offset, "a finite number (px)")
        if not math.isfinite(off):
            raise ValueError(f"offset must be a finite number (px), got {_abbrev(offset)}")
        self.offset = off
        self.statistic = _choice("statistic", statistic, STATISTICS)
        fl = _number("floor", floor, "a finite number >= 0 (px)")
        if not (math.isfinite(fl) and fl >= 0):
            raise ValueError(f"floor must be a finite number >= 0 (px), got {_abbrev(floor)}")
        self.floor = fl
        self.window = _check_window(window)
        self.dt = _positive("dt", dt)
        p = _number("power", power, "a nonzero finite number")
        if p == 0 or not math.isfinite(p):
            raise ValueError(f"power must be a nonzero finite number, got {_abbrev(power)}")
        self.power = p
        self.min_valid_blocks = _int("min_valid_blocks", min_valid_blocks, 1)
        mbf = _number("max_beyond_fraction", max_beyond_fraction, "a number in (0, 1]")
        if not 0 < mbf <= 1:
            raise ValueError(f"max_beyond_fraction must be a number in (0, 1], got {_abbrev(max_beyond_fraction)}")
        self.max_beyond_fraction = mbf
        if not isinstance(kalman, (bool, np.bool_)):
            raise TypeError(f"kalman must be a bool, got {_abbrev(kalman)}")
        self.kalman = bool(kalman)
        q = _number("kalman_q", kalman_q, "a non-negative finite number")
        if not (q >= 0 and math.isfinite(q)):
            raise ValueError(f"kalman_q must be a non-negative finite number, got {_abbrev(kalman_q)}")
        self.kalman_q = q
        self.kalman_r = _positive("kalman_r", kalman_r)
        self.warn_on = _choice("warn_on", warn_on, _WARN_ON)
        if self.warn_on == "kalman" and not self.kalman:
            raise ValueError("warn_on='kalman' needs kalman=True, got kalman=False")
        self.warmup = self.ma_window if warmup is None else _int("warmup", warmup, 1)
        self.on_error = _choice("on_error", on_error, ON_ERROR)
        if history is not None:
            history = _int("history", history, 0)
        self._history_len = history
        if psf is not None:
            kwargs["psf"] = psf
        self.settings = settings_of(kwargs, "LoomingMonitor", settings)  # checked here, once
        check_camera_options(defects, noise)  # now, not at frame 0
        self.defects, self.noise = defects, noise
        if workers is not None:
            with using_workers(workers):  # checked now: an int >= 1
                pass
        self.workers = workers
        # the block against a frame, and a tabulated model's tables: now, not at frame 0
        blk = self.settings.block
        side = 2 * blk if 32 <= blk <= 4096 else 64
        blur_map(np.zeros((side, side)), self.settings)
        if self.settings.texture:
            # the texture model's tables are built at first use (seconds): now, not at frame 0
            s = self.settings
            _texture.texture_tables(s.model, _texture.default_levels(
                s.model, s.pyramid, sigma_a=s.sigma_a, sigma_b=s.sigma_b, presmooth=s.presmooth))
        self.reset()

    @property
    def psf(self):
        """The estimator's PSF model (its name, or the model object given)."""
        return self.settings.psf

    # --- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every frame: the next frame is frame 0 again (settings are kept)."""
        self._k = 0
        self._prev = math.nan  # the previous frame's cue (its blur, less the floor)
        # moving average: the running sum of (L - ref) and count of finite L, and the last
        # ma_window of each (the offline cumulative sums at the window's left edge)
        self._ref = None
        self._csum = 0.0
        self._ccount = 0
        self._sums = deque(maxlen=self.ma_window)
        self._counts = deque(maxlen=self.ma_window)
        self._kf = None
        self._states = deque(maxlen=self._history_len)
        self.last = None

    @property
    def n_frames(self) -> int:
        """Frames seen since the start or the last :meth:`reset`."""
        return self._k

    # --- measuring ------------------------------------------------------------------------------
    def measure(self, frame) -> BlurMeasurement:
        """The blur of one frame over the window, without changing the monitor's state.

        Parameters
        ----------
        frame : numpy.ndarray or str or os.PathLike
            An image (see :func:`blurlib.estimate.blur_map`) or a file to read
            (:func:`blurlib.io.datasets.read_image`).

        Returns
        -------
        BlurMeasurement
            With NaN blur and a reason when the window holds no valid block or the frame
            fails the ``min_valid_blocks`` / ``max_beyond_fraction`` rules.

        Raises
        ------
        TypeError, ValueError, OSError
            The frame cannot be read or is not an image (whatever ``on_error``).
        """
        try:
            return self._summarise(self._blur_map(frame))
        except _SettingMismatch as exc:
            raise exc.error from None

    def _blur_map(self, frame):
        """(map, window in its coordinates, frame shape): the map of only the window's blocks
        (as :func:`blurlib.estimate.mean_blur` computes it), or the whole map."""
        if frame is None:
            raise TypeError("frame must be an image array or a file path, got None (no frame)")
        image = read_image(frame) if isinstance(frame, (str, os.PathLike)) else frame
        shape = np.shape(image)[:2]
        mask = self.defects
        if mask is not None and isinstance(image, np.ndarray) and image.ndim in (2, 3):
            mshape = np.shape(mask.mask if isinstance(mask, DefectMap) else mask)
            if tuple(mshape) != tuple(shape):  # a setting's error, whatever on_error
                raise _SettingMismatch(ValueError(
                    f"defects is a mask of {mshape[0]} x {mshape[1]} px, but frame {self._k} is "
                    f"{shape[0]} x {shape[1]} px: find the defects on this camera's frames"))
        prepared = prepare_frame(image, defects=mask, noise=self.noise)  # the door, once
        with using_workers(self.workers):
            if self.settings.lines or not _fits(self.window, shape):
                # the line model measures whole planes; a rectangle that does not fit is refused
                # in _summarise, whatever on_error
                bm = blur_map(prepared, self.settings)
                return bm, self.window, bm.image_shape
            bm, win = window_blur_map(prepared, self.window, self.settings)
        return bm, win, shape

    def _summarise(self, measured) -> BlurMeasurement:
        bm, window, shape = measured
        if isinstance(self.window, tuple):
            _resolve_window(self.window, shape)  # a rectangle must fit this frame
        st = bm.stats(window)
        status = bm.status[bm.block_mask(window)]
        beyond = int(np.count_nonzero(status == BlockStatus.BEYOND_RANGE))
        edge_blocks = st.n_valid + beyond
        reason = ""
        if st.n_valid == 0:
            codes, counts = np.unique(status, return_counts=True)
            why = ", ".join(f"{BlockStatus(int(c)).name}: {int(n)}" for c, n in zip(codes, counts))
            reason = f"no valid block in the window ({st.n_blocks} blocks; {why})"
        elif st.n_valid < self.min_valid_blocks:
            reason = (f"{st.n_valid} valid blocks in the window, fewer than "
                      f"min_valid_blocks={self.min_valid_blocks}")
        elif edge_blocks > 0 and beyond / edge_blocks >= self.max_beyond_fraction:
            reason = (f"{beyond} of {edge_blocks} edge blocks beyond the estimator's range, "
                      f"at least max_beyond_fraction={self.max_beyond_fraction:g}")
        blur = math.nan if reason else float(st.median if self.statistic == "median" else st.mean)
        return BlurMeasurement(blur, st.n_valid, st.n_blocks, beyond, reason)

    # --- updating -------------------------------------------------------------------------------
    def update(self, frame) -> MonitorState:
        """Measure one frame and advance the looming: the state after this frame.

        Parameters
        ----------
        frame : numpy.ndarray, str, os.PathLike or None
            The next frame: an image, a file to read, or None for a frame the camera did not
            deliver (``cap.read()`` returning ``(False, None)``).

        Returns
        -------
        MonitorState

        Raises
        ------
        TypeError, ValueError, OSError
            With ``on_error="raise"``, a frame that cannot be read or measured. With
            ``on_error="nan"`` the state has NaN blur and the error as its reason, and a
            ``RuntimeWarning`` names the frame. A window rectangle that does not fit the
            frame, or a ``defects`` mask of another shape, is a setting's error and raises
            whatever ``on_error``.
        """
        return self._update(lambda: frame, frame)

    def _update(self, get, frame) -> MonitorState:
        try:
            bm = self._blur_map(get())
        except _SettingMismatch as exc:
            raise exc.error from None
        except _FRAME_ERRORS as exc:
            if self.on_error == "raise":
                raise
            # the reason as sequence_blur(on_error="nan") writes it: "<ExceptionType>: <message>"
            msg = " ".join(str(exc).split())
            reason = f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__
            what = f" ({str(frame)!r})" if isinstance(frame, (str, os.PathLike)) else ""
            warnings.warn(f"LoomingMonitor: frame {self._k}{what} cannot be measured, its blur is NaN: "
                          f"{reason}", RuntimeWarning, stacklevel=3)
            return self._step(BlurMeasurement(math.nan, 0, 0, 0, reason))
        return self._step(self._summarise(bm))

    def update_cue(self, value, *, reason: str = "") -> MonitorState:
        """Advance the looming with a cue value measured elsewhere (no image is read).

        Parameters
        ----------
        value : float or BlurMeasurement
            The frame's cue: a blur (px) from :func:`blurlib.estimate.mean_blur` or any
            power-law cue (the projected scale, px); NaN marks a frame without a value. A
            :class:`BlurMeasurement` (from :meth:`measure`) keeps its block counts.
        reason : str, optional
            Why ``value`` is NaN (stored in the state).

        Returns
        -------
        MonitorState
        """
        if isinstance(value, BlurMeasurement):
            return self._step(value)
        v = _number("value", value, "a real number (the cue, e.g. blur in px; NaN if missing)")
        if not math.isfinite(v):
            v = math.nan
            reason = reason or "no cue value"
        return self._step(BlurMeasurement(v, -1, -1, -1, "" if not math.isnan(v) else str(reason)))

    def _step(self, m: BlurMeasurement) -> MonitorState:
        k = self._k
        cue = m.blur
        if self.floor > 0:  # the defocus part, as blurlib.analysis.calibrate computes it
            with np.errstate(invalid="ignore"):
                cue = math.nan if math.isnan(cue) else float(np.sqrt(np.maximum(
                    np.float64(cue) ** 2 - self.floor**2, 0.0)))
        # looming against the previous frame: the offline function on the last two values
        raw = math.nan if k == 0 else float(looming(np.array([self._prev, cue]), self.dt,
                                                   power=self.power, offset=self.offset)[1])
        self._prev = cue
        # trailing moving average: offline cumulative sums of where(valid, L - ref, 0)
        self._sums.append(self._csum)
        self._counts.append(self._ccount)
        finite = math.isfinite(raw)
        if finite:
            if self._ref is None:
                self._ref = raw
            self._csum = self._csum + (raw - self._ref)
            self._ccount += 1
        count = self._ccount - self._counts[0]
        if count > 0:
            total = self._csum - self._sums[0]
            ma = self._ref + total / count
        else:
            ma = math.nan
        kal = self._kalman_step(raw, finite) if self.kalman else math.nan
        used = kal if self.warn_on == "kalman" else ma
        warming = self._ccount < self.warmup
        state = MonitorState(
            frame=k, blur=m.blur, n_valid_blocks=m.n_valid_blocks, n_window_blocks=m.n_window_blocks,
            n_beyond_range=m.n_beyond_range, reason=m.reason, looming_raw=raw, looming=ma,
            looming_kalman=kal, warning=bool(collision_warning(used, self.speed, self.r_min)) and not warming,
            time_to_contact=float(time_to_contact(used)), warming_up=warming,
        )
        self._k = k + 1
        self._states.append(state)
        self.last = state
        return state

    def _kalman_step(self, z: float, finite: bool) -> float:
        if self._kf is None:  # not started: the first finite measurement starts it
            if not finite:
                return math.nan
            from filterpy.common import Q_discrete_white_noise  # only with kalman=True (start-up cost)
            from filterpy.kalman import KalmanFilter

            kf = KalmanFilter(dim_x=2, dim_z=1)
            kf.F = np.array([[1.0, self.dt], [0.0, 1.0]])
            kf.H = np.array([[1.0, 0.0]])
            kf.Q = Q_discrete_white_noise(dim=2, dt=self.dt, var=self.kalman_q)
            kf.R = np.array([[self.kalman_r]])
            kf.P = _initial_cov(None, self.kalman_r, self.dt)
            kf.x = np.array([[z], [0.0]])
            self._kf = kf
            return float(kf.x[0, 0])
        self._kf.predict()
        if finite:
            self._kf.update(z)
        return float(self._kf.x[0, 0])

    # --- many frames and the record -----------------------------------------------------------
    def run(self, frames):
        """Update with every frame of an iterable and return the new states as a DataFrame.

        Parameters
        ----------
        frames : iterable
            Frames (arrays or paths), e.g. a :class:`blurlib.io.datasets.ImageSequence`'s
            ``frames``, a video from :func:`blurlib.io.datasets.load_video` or a generator
            reading a camera. An ``ImageSequence`` itself is accepted. From a sequence
            (``len`` and indexing, such as lazy frames) each frame is read inside the
            ``on_error`` handling, so with ``"nan"`` a frame that cannot be read is a NaN row.

        Returns
        -------
        pandas.DataFrame
            One row per frame of this call (see :meth:`history`).
        """

        if isinstance(frames, ImageSequence):
            frames = frames.frames
        if isinstance(frames, (str, bytes, os.PathLike, np.ndarray)) or not hasattr(frames, "__iter__"):
            raise TypeError(f"frames must be an iterable of frames (arrays or paths), got {_abbrev(frames)}")
        if isinstance(frames, Sequence):  # read each frame inside the error handling
            states = [self._update(lambda k=k: frames[k], "the frame") for k in range(len(frames))]
        else:
            states = [self._update(lambda f=f: f, f) for f in frames]
        return _frame(states)

    @property
    def states(self) -> tuple:
        """The kept states (see ``history``), oldest first."""
        return tuple(self._states)

    def history(self):
        """The kept states as a pandas DataFrame, one row per frame, the fields as columns.

        Columns: ``frame``, ``blur`` (px), ``n_valid_blocks``, ``n_window_blocks``,
        ``n_beyond_range``, ``reason``, ``looming_raw``, ``looming``, ``looming_kalman``
        (1/time unit), ``warning``, ``time_to_contact`` (time units), ``warming_up``.
        """
        return _frame(self._states)

    def __repr__(self) -> str:
        return (f"LoomingMonitor(speed={self.speed:g}, r_min={self.r_min:g}, ma_window={self.ma_window}, "
                f"offset={self.offset:g}, statistic={self.statistic!r}, floor={self.floor:g}, window={self.window!r}, psf={getattr(self.psf, 'name', self.psf)!r}, "
                f"kalman={self.kalman}, warmup={self.warmup}, "
                f"n_frames={self._k})")


def _frame(states):
    import pandas as pd

    cols = [f.name for f in fields(MonitorState)]
    if not states:
        return pd.DataFrame({c: [] for c in cols})
    return pd.DataFrame([asdict(s) for s in states], columns=cols)
