"""Smoothing a raw looming series: the paper's moving average and Kalman filter.

Raw blur looming is noisy (docs/theory.md, "Filters"; the paper's Fig. 5): both filters here
take a 1-D series sampled every ``dt`` (one frame by default), treat NaN as a missing sample
(a frame where the cue could not be measured) and return a series of the same length.
The series may be a list, tuple, NumPy array or pandas Series alike; a Series' index is
dropped (values in their order, a NumPy array out) and ``None`` in a list is a missing
sample, NaN (:mod:`blurlib.looming`, ``docs/inputs.md``).

* :func:`moving_average`: the paper's 15-sample window, NaN-aware, trailing (what a robot
  can run online) or centred (what an offline plot of a whole approach uses).
* :func:`kalman_filter`: a constant-velocity Kalman filter on ``x = [L, dL/dt]`` built on
  :class:`filterpy.kalman.KalmanFilter`, with defaults chosen for looming per frame.

References
----------
.. [1] R. E. Kalman, "A new approach to linear filtering and prediction problems",
       Journal of Basic Engineering 82(1), 1960, doi:10.1115/1.3662552.
.. [2] Y. Bar-Shalom, X. R. Li and T. Kirubarajan, *Estimation with Applications to
       Tracking and Navigation*, Wiley, 2001, doi:10.1002/0471221279 (the discrete white-noise
       acceleration model, section 6.3.2).
.. [3] R. Labbe, *Kalman and Bayesian Filters in Python* and ``filterpy``,
       https://github.com/rlabbe/filterpy.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import _abbrev, _number, _positive, _series

__all__ = ["moving_average", "kalman_filter", "KALMAN_Q", "KALMAN_R"]

#: Default process-noise variance q of :func:`kalman_filter` ((1/frame³)²): a white
#: acceleration of the looming with standard deviation 1e-3 per frame².
KALMAN_Q = 1e-6
#: Default measurement-noise variance r of :func:`kalman_filter` ((1/frame)²): raw looming
#: noise with standard deviation about 0.03 per frame.
KALMAN_R = 1e-3


# --- moving average -------------------------------------------------------------------------
_MODES = {"trailing": "trailing", "centred": "centred", "centered": "centred"}


def moving_average(x, window=15, mode="trailing") -> np.ndarray:
    """NaN-aware moving average: the mean of the valid samples within the window.

    Parameters
    ----------
    x : array_like, shape (n,)
        The series (any unit, e.g. looming in 1/frame). NaN or ±inf marks a missing sample.
    window : int, optional
        Window length (samples), >= 1. Default 15, the paper's.
    mode : {"trailing", "centred"}, optional
        ``"trailing"`` (default): ``y[k]`` averages ``x[k-window+1 .. k]``, only past and
        present samples, so a robot can run it online; it lags a trend by
        ``(window - 1) / 2`` samples (7 frames for the paper's window).
        ``"centred"`` (``"centered"`` also accepted): ``y[k]`` averages ``x[k-h .. k+h]``
        with ``h = (window - 1) / 2``; no lag, exact on a straight line in the interior, but
        needs the future; requires an odd window.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The average (unit of ``x``). NaN only where the window holds no valid sample.
        Empty in, empty out.

    Raises
    ------
    TypeError
        ``x`` is not numeric, ``window`` is not an int (a bool or a float is refused), or
        ``mode`` is not a string.
    ValueError
        ``x`` is not 1-D, ``window < 1``, ``mode`` is unknown, or ``mode="centred"`` with an
        even window.

    Notes
    -----
    Near the ends the window is truncated to the samples that exist: the first
    ``window - 1`` trailing values average fewer samples (a warm-up), and the first and last
    ``h`` centred values are one-sided, so they lag or lead a trend. A series shorter than
    the window is averaged over what it has. Missing samples shrink the count, not the
    value: the average is over the valid samples only.

    The sums are differences of cumulative sums of ``x - x_ref`` (``x_ref`` the first valid
    sample), so a constant series is reproduced exactly and there is no loop over samples.

    Examples
    --------
    >>> moving_average([1.0, 2.0, np.nan, 4.0], window=3)
    array([1. , 1.5, 1.5, 3. ])
    >>> moving_average([1.0, 2.0, np.nan, 4.0], window=3, mode="centred")
    array([1.5, 1.5, 3. , 4. ])
    """
    arr = _series("x", x)
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)):
        raise TypeError(
            f"window must be an int >= 1 (samples), got {_abbrev(window)} "
            f"({type(window).__name__})"
        )
    w = int(window)
    if w < 1:
        raise ValueError(f"window must be an int >= 1 (samples), got {w!r}")
    if not isinstance(mode, str):
        raise TypeError(f"mode must be 'trailing' or 'centred', got {_abbrev(mode)}")
    if mode not in _MODES:
        raise ValueError(f"mode must be 'trailing' or 'centred', got {mode!r}")
    mode = _MODES[mode]
    if mode == "centred" and w % 2 == 0:
        raise ValueError(f"window must be odd for mode='centred', got {w!r}")

    n = arr.size
    valid = np.isfinite(arr)
    if not valid.any():
        return np.full(n, np.nan)
    ref = arr[valid][0]
    csum = np.concatenate(([0.0], np.cumsum(np.where(valid, arr - ref, 0.0))))
    ccount = np.concatenate(([0], np.cumsum(valid)))
    k = np.arange(n)
    if mode == "trailing":
        lo, hi = np.maximum(k - w + 1, 0), k + 1
    else:
        h = (w - 1) // 2
        lo, hi = np.maximum(k - h, 0), np.minimum(k + h + 1, n)
    count = ccount[hi] - ccount[lo]
    total = csum[hi] - csum[lo]
    return np.where(count > 0, ref + total / np.maximum(count, 1), np.nan)


# --- Kalman filter --------------------------------------------------------------------------
def _initial_cov(p0, r: float, dt: float) -> np.ndarray:
    if p0 is None:
        return np.diag([r, r / dt**2])
    if isinstance(p0, (int, float, np.integer, np.floating)) and not isinstance(p0, bool):
        return _positive("p0", p0) * np.eye(2)
    expected = "None, a positive number, 2 variances or a 2x2 covariance matrix"
    if isinstance(p0, (str, bytes, bool)):
        raise TypeError(f"p0 must be {expected}, got {_abbrev(p0)}")
    try:
        P = np.asarray(p0)
    except (ValueError, TypeError):
        raise ValueError(f"p0 must be {expected}, got {_abbrev(p0)}") from None
    if P.dtype.kind not in "iuf":
        raise TypeError(f"p0 must be {expected}, got {_abbrev(p0)} (dtype {P.dtype})")
    P = P.astype(float)
    if P.shape == (2,):
        if not np.all(np.isfinite(P) & (P > 0)):
            raise ValueError(f"p0 variances must be positive and finite, got {_abbrev(p0)}")
        return np.diag(P)
    if P.shape != (2, 2):
        raise ValueError(f"p0 must be {expected}, got {_abbrev(p0)} (shape {P.shape})")
    scale = float(np.max(np.abs(P))) if np.all(np.isfinite(P)) else math.nan
    if not (
        math.isfinite(scale)
        and np.allclose(P, P.T, rtol=1e-12, atol=1e-12 * scale)
        and np.all(np.linalg.eigvalsh(P) >= -1e-12 * scale)
    ):
        raise ValueError(
            f"p0 must be a finite symmetric positive semi-definite matrix, got {_abbrev(p0)}"
        )
    return 0.5 * (P + P.T)


def kalman_filter(
    z,
    dt=1.0,
    *,
    q=KALMAN_Q,
    r=KALMAN_R,
    x0=None,
    p0=None,
    return_state=False,
):
    """Constant-velocity Kalman filter of a looming series.

    State ``x = [L, dL/dt]``, transition ``F = [[1, dt], [0, 1]]``, measurement
    ``H = [[1, 0]]`` (docs/theory.md, "Filters"), process noise
    ``Q = Q_discrete_white_noise(dim=2, dt=dt, var=q)`` (a white, piecewise-constant
    acceleration of L, variance ``q`` = q_proc), measurement-noise variance ``r`` = r_meas
    (written so that it cannot be read as the range R; docs/theory.md, "Notation and units"), run with
    :class:`filterpy.kalman.KalmanFilter`.

    Parameters
    ----------
    z : array_like, shape (n,)
        Measured looming per sample (1/time unit; the defaults assume 1/frame). NaN or ±inf
        marks a missing measurement.
    dt : float, optional
        Sampling interval (time units; default 1, one frame).
    q : float, optional
        Process-noise variance, the variance of the acceleration of L per step
        ((1/time³)²), >= 0. Default :data:`KALMAN_Q` = 1e-6 (see Notes).
    r : float, optional
        Measurement-noise variance of ``z`` ((1/time)²), > 0. Default :data:`KALMAN_R` = 1e-3.
    x0 : array_like of 2 floats, optional
        Prior state ``[L, dL/dt]`` at sample 0, before ``z[0]`` is used. Default None: start
        at the first finite measurement ``z[k0]`` with state ``[z[k0], 0]`` (that measurement
        is used once, as the initial value, not again as an update).
    p0 : float, array_like of 2 floats or (2, 2) array_like, optional
        Covariance of the initial state: a number (times the identity), two variances (a
        diagonal) or a full matrix. Default None: ``diag(r, r / dt**2)``, the first
        measurement's variance for L and the same spread per step for its rate (see Notes).
    return_state : bool, optional
        Also return the state means and covariances. Default False.

    Returns
    -------
    L : numpy.ndarray, shape (n,)
        Filtered looming (1/time unit): the posterior mean of L, or the prediction where the
        measurement is missing. NaN before the first finite measurement (unless ``x0`` is
        given). All NaN if there is no finite measurement.
    means : numpy.ndarray, shape (n, 2)
        Only with ``return_state``: the state ``[L, dL/dt]`` per sample (NaN before start).
    covs : numpy.ndarray, shape (n, 2, 2)
        Only with ``return_state``: its covariance per sample (NaN before start).

    Raises
    ------
    TypeError
        ``z`` is not numeric, or ``dt``, ``q``, ``r``, ``x0`` or ``p0`` has the wrong type.
    ValueError
        ``z`` is not 1-D; ``dt`` or ``r`` is not positive and finite; ``q`` is negative or not
        finite; ``x0`` is not 2 finite numbers; ``p0`` is not a valid covariance.

    Notes
    -----
    Recursion: from the start sample on, each later sample is a predict step followed by an
    update when the measurement is finite; a missing measurement leaves the prediction as
    the output, so a dropped frame is bridged by the current rate estimate.

    Why these defaults. The paper calls its Kalman parameters "generous estimates" and found
    the output insensitive to them; these are set from what a raw looming series per frame
    looks like:

    * ``r = 1e-3``: raw blur looming scatters by a few 0.01 per frame (std 0.032 for this r)
      about values of 0.01-0.1 per frame.
    * ``q = 1e-6``: for a constant-speed approach ``L = v / R`` gives ``dL/dt = L**2`` and
      ``d²L/dt² = 2 L**3``: 1.6e-5 per frame² at 1000 mm, 1.3e-4 at 500 mm and 2e-3 at
      200 mm (20 mm steps). An acceleration std of ``sqrt(q) = 1e-3`` per frame² follows the
      true curve down to about 250 mm while smoothing hard.
    * Together, the tracking index ``sqrt(q) dt² / sqrt(r)`` is about 0.03 and the
      steady-state gains are about 0.22 (level) and 0.03 (rate): a memory of roughly
      ``2 / 0.22 ≈ 9`` frames, comparable to the paper's 15-frame moving average. On
      simulated approaches (``20 / R`` plus white noise of std 0.01-0.03, 1000 to 200 mm)
      the rms error changes by at most about a factor 1.5 for q from 1e-8 to 1e-5: the
      insensitivity the paper reports.
    * ``p0 = diag(r, r / dt²)``: the first state is one measurement, so its L variance is r;
      its rate of 0 is a guess whose std ``sqrt(r) / dt`` (0.03 per frame) exceeds any true
      rate of a 20 mm approach beyond 200 mm (``L**2 <= 0.01``), so the data, not the guess,
      set the rate within a few frames.

    The defaults are for looming per frame (``dt = 1``). In other time units, with a frame
    period T, scale ``r`` by ``1 / T**2`` and ``q`` by ``1 / T**6``.

    Examples
    --------
    A constant series is a fixed point once the filter has started:

    >>> kalman_filter([np.nan, 0.05, 0.05, np.nan, 0.05])
    array([ nan, 0.05, 0.05, 0.05, 0.05])
    """
    meas = _series("z", z)
    dt = _positive("dt", dt)
    qv = _number("q", q, "a non-negative finite number")
    if not (qv >= 0 and math.isfinite(qv)):
        raise ValueError(f"q must be a non-negative finite number, got {_abbrev(q)}")
    rv = _positive("r", r)
    P0 = _initial_cov(p0, rv, dt)
    if x0 is not None:
        if isinstance(x0, (str, bytes, bool)):
            raise TypeError(f"x0 must be None or 2 numbers [L, dL/dt], got {_abbrev(x0)}")
        try:
            start_x = np.asarray(x0)
        except (ValueError, TypeError):
            raise ValueError(
                f"x0 must be None or 2 numbers [L, dL/dt], got {_abbrev(x0)}"
            ) from None
        if start_x.dtype.kind not in "iuf":
            raise TypeError(f"x0 must be None or 2 numbers [L, dL/dt], got {_abbrev(x0)}")
        start_x = start_x.astype(float)
        if start_x.shape != (2,) or not np.all(np.isfinite(start_x)):
            raise ValueError(
                f"x0 must be None or 2 finite numbers [L, dL/dt], got {_abbrev(x0)}"
            )
    if not isinstance(return_state, (bool, np.bool_)):
        raise TypeError(f"return_state must be a bool, got {_abbrev(return_state)}")

    n = meas.size
    means = np.full((n, 2), np.nan)
    covs = np.full((n, 2, 2), np.nan)
    finite = np.isfinite(meas)

    # filterpy (through scipy.stats) is imported here, not with blurlib: it costs about a
    # second at start-up, which every command-line call would pay
    from filterpy.common import Q_discrete_white_noise
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=2, dim_z=1)
    kf.F = np.array([[1.0, dt], [0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0]])
    kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=qv)
    kf.R = np.array([[rv]])
    kf.P = P0

    if x0 is not None and n:
        start = 0
        kf.x = start_x.reshape(2, 1)
        if finite[0]:
            kf.update(meas[0])
    elif finite.any():
        start = int(np.argmax(finite))
        kf.x = np.array([[meas[start]], [0.0]])
    else:
        start = n
    if start < n:
        means[start] = kf.x[:, 0]
        covs[start] = kf.P
    for k in range(start + 1, n):
        kf.predict()
        if finite[k]:
            kf.update(meas[k])
        means[k] = kf.x[:, 0]
        covs[k] = kf.P

    level = means[:, 0].copy()
    if return_state:
        return level, means, covs
    return level
