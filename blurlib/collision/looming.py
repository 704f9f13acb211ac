"""Visual looming: from any image cue, from known range, and what a robot does with it.

Looming is ``L = -(dR/dt) / R`` (units 1/time), positive while the object approaches
(docs/theory.md, "Looming", eq. 1 of the paper). An image quantity ``g`` that is a power of the
range, ``g ∝ R**(-p)``, gives ``L = (dg/dt) / (p g)`` with no camera calibration:

* ``p = 1``: blur-circle size with the lens focused at infinity, ``c = A f / s``; the paper's
  ``L = Δr / r``;
* ``p = 2``: projected area, Sahin & Gaudiano's ``L = Ȧ / (2A)``;
* ``p = -1``: any cue proportional to range.

With the lens focused at a finite distance ``s_f`` and the object nearer than focus,
``c + c_f = K / s`` (``c_f`` the blur of an object at infinity, :mod:`blurlib.simulate.optics`), so
``looming(c, offset=c_f)`` is exact, while the paper's form ``offset=0`` overestimates by
``s_f / (s_f - s)``.

All functions work on frame series: ``dt`` is the sampling interval in whatever time unit
the caller uses (the paper's ``Δt = 1`` per frame); looming comes out in 1/that unit, ranges
are in millimetres and speeds in mm per time unit.

References
----------
.. [1] D. Raviv and K. Joarder, "The visual looming navigation cue: a unified approach",
       Computer Vision and Image Understanding 79(3), 2000, doi:10.1006/cviu.2000.0868.
.. [2] P. Sahin and P. Gaudiano, "Visual looming as a range-sensing cue for mobile robot
       obstacle avoidance", Proc. Int. Symp. Computational Intelligence in Robotics and
       Automation, 1998, doi:10.1109/CIRA.1998.680461.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import _abbrev, _number, _positive, _series

__all__ = [
    "looming",
    "true_looming",
    "focus_looming",
    "FOCUS_MARGIN",
    "looming_threshold",
    "collision_warning",
    "time_to_contact",
]


def _out(arr: np.ndarray, scalar: bool):
    return arr.item() if scalar else arr


# --- looming from a cue ---------------------------------------------------------------------
def looming(g, dt=1.0, *, power=1.0, offset=0.0) -> np.ndarray:
    """Looming from a series of an image cue that is a power law of range.

    The cue is modelled as ``g + offset ∝ R**(-power)``. The discrete estimate

    ``L[k] = ((h[k] / h[k-1])**(1/power) - 1) / dt``,  with ``h = g + offset``,

    is exact for such a cue: it equals ``(R[k-1] - R[k]) / (dt R[k])``, which is
    :func:`true_looming`, to rounding. For ``power=1`` it is ``Δg / (dt g[k-1])``, the paper's
    ``L = Δr / r`` (eq. 1 with ``g`` the blur radius ``r``).

    Parameters
    ----------
    g : array_like, shape (n,)
        The cue per frame (any unit: blur in pixels or mm, area in pixels², ...). NaN marks a
        frame where the cue could not be measured.
    dt : float, optional
        Sampling interval (time units; default 1, one frame).
    power : float, optional
        The exponent ``p`` in ``g + offset ∝ R**(-p)``, nonzero: 1 for blur with the lens
        focused at infinity (default), 2 for projected area, -1 for a cue proportional to
        range.
    offset : float, optional
        Added to ``g`` before the ratio (same unit as ``g``). For blur with the lens focused
        at ``s_f`` and the object nearer than focus, pass ``c_f``, the blur of an object at
        infinity (:func:`blurlib.simulate.optics.blur_at_infinity_mm` in the unit of ``g``): then
        ``L = ċ / (c + c_f)`` exactly. Default 0, the paper's form ``L = ċ / c``, which
        overestimates by the factor ``s_f / (s_f - s)`` (large near focus).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Looming (1/time unit); ``L[0]`` is NaN (no previous frame). Empty in, empty out.

    Raises
    ------
    TypeError
        ``g`` is not numeric (None, str, bool, complex, object), or ``dt``, ``power`` or
        ``offset`` is not a real number.
    ValueError
        ``g`` is not 1-D, ``dt`` is not positive and finite, ``power`` is zero or not
        finite, ``offset`` is not finite.

    Notes
    -----
    ``L[k]`` is NaN, silently, wherever it cannot be formed:

    * a NaN (or ±inf) in ``g[k]`` makes ``L[k]`` and ``L[k+1]`` NaN, the two differences it
      enters, and nothing else: a dropped frame costs two looming values;
    * ``h[k-1] <= 0`` or ``h[k] <= 0``: a power-law cue is positive, so a non-positive value
      (a blur estimate of zero at focus, a cue below the offset) has no looming.

    The ratio is evaluated as ``expm1(log1p(Δh / h[k-1]) / power)``, which keeps full relative
    precision when successive frames differ little.

    Examples
    --------
    Blur ∝ 1/R on a 20 mm approach from 1000 mm: looming 20/980 at the second frame.

    >>> R = np.array([1000.0, 980.0, 960.0])
    >>> L = looming(5000.0 / R)
    >>> bool(np.isnan(L[0])), round(float(L[1]), 6), round(20 / 980, 6)
    (True, 0.020408, 0.020408)
    """
    h = _series("g", g)
    dt = _positive("dt", dt)
    p = _number("power", power, "a nonzero finite number")
    if p == 0 or not math.isfinite(p):
        raise ValueError(f"power must be a nonzero finite number, got {_abbrev(power)}")
    off = _number("offset", offset, "a finite number")
    if not math.isfinite(off):
        raise ValueError(f"offset must be a finite number, got {_abbrev(offset)}")

    h = h + off
    out = np.full(h.shape, np.nan)
    if h.size < 2:
        return out
    prev, cur = h[:-1], h[1:]
    ok = np.isfinite(prev) & np.isfinite(cur) & (prev > 0) & (cur > 0)
    rel = np.divide(cur - prev, prev, out=np.zeros_like(prev), where=ok)
    if p != 1.0:
        with np.errstate(all="ignore"):
            rel = np.expm1(np.log1p(rel) / p)
    out[1:] = np.where(ok, rel / dt, np.nan)
    return out


# --- ground truth ---------------------------------------------------------------------------
def true_looming(range_mm, dt=1.0, *, zero_at_mm=None) -> np.ndarray:
    """Looming from known range: ``L[k] = (R[k-1] - R[k]) / (dt R[k])``.

    The discrete form that :func:`looming` reproduces exactly for a power-law cue. With a
    20 mm step and ``dt = 1`` it is ``20 / R`` per frame: 0.02 at 1000 mm, 0.1 at 200 mm.

    Parameters
    ----------
    range_mm : array_like, shape (n,)
        Range to the object per frame (mm): positive, finite and strictly monotone, either
        decreasing (approach, positive looming) or increasing (retreat, negative looming).
    dt : float, optional
        Sampling interval (time units; default 1, one frame).
    zero_at_mm : float, optional
        Range (mm) at which to "zero" the curve, as the paper did at its focus distance
        (1 m). Our interpretation: subtract the looming the same approach speed would give at
        this range, ``L[k] - (R[k-1] - R[k]) / (dt zero_at_mm)``, so the zeroed curve crosses
        zero where the object is at ``zero_at_mm``. The paper gives no formula; this is
        ``v (1/R - 1/R_0)``, the natural reading of a looming curve zeroed at ``R_0``.
        Default None: no zeroing.

    Returns
    -------
    numpy.ndarray, shape (n,)
        True looming (1/time unit); ``L[0]`` is NaN. Empty in, empty out.

    Raises
    ------
    TypeError
        ``range_mm`` is not numeric, or ``dt`` / ``zero_at_mm`` is not a real number.
    ValueError
        ``range_mm`` is not 1-D, or holds a value that is not positive and finite, or is not
        strictly monotone (the message gives the first offending index); ``dt`` or
        ``zero_at_mm`` is not positive and finite.

    Examples
    --------
    >>> L = true_looming([1000.0, 980.0, 960.0])
    >>> round(float(L[1]), 6) == round(20 / 980, 6)
    True
    >>> round(float(true_looming([220.0, 200.0])[1]), 12)
    0.1
    """
    R = _series("range_mm", range_mm)
    dt = _positive("dt", dt)
    z0 = None if zero_at_mm is None else _positive("zero_at_mm", zero_at_mm)
    bad = np.flatnonzero(~(np.isfinite(R) & (R > 0)))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"range_mm must be positive and finite (mm), got {float(R[i])!r} at index {i} "
            f"in {_abbrev(range_mm)}"
        )
    out = np.full(R.shape, np.nan)
    if R.size < 2:
        return out
    step = R[:-1] - R[1:]  # > 0 while approaching
    sign = np.sign(step[0])
    wrong = np.flatnonzero(np.sign(step) != sign) if sign != 0 else np.array([0])
    if wrong.size:
        i = int(wrong[0]) + 1
        raise ValueError(
            f"range_mm must be strictly monotone (mm), got {float(R[i - 1])!r} then "
            f"{float(R[i])!r} at index {i} in {_abbrev(range_mm)}"
        )
    out[1:] = step / (dt * R[1:])
    if z0 is not None:
        out[1:] -= step / (dt * z0)
    return out


#: :func:`focus_looming` is given where the object is at least this fraction of the focus
#: distance away from the focus plane (nearer or farther); closer to focus it diverges.
FOCUS_MARGIN = 0.2


def focus_looming(range_mm, focus_mm, dt=1.0, *, margin=FOCUS_MARGIN) -> np.ndarray:
    """Looming of the inverse range measured from the focus plane: what blur looms at.

    Blur is proportional to ``g = |1/R - 1/R_f|`` with the lens focused at ``R_f`` (the thin
    lens, docs/theory.md, "Two readings of the truth"), as it is to ``1/R`` focused at infinity.
    Its looming, ``L_f = -(dg/dt) / g = L R_f / (R_f - R)`` near side, is the truth the paper's
    ``L = Δr / r`` measures without an offset. The discrete form mirrors :func:`true_looming`:
    ``L_f[k] = (g[k] / g[k-1] - 1) / dt``, so a cue exactly proportional to ``g`` gives it to
    rounding through :func:`looming`.

    Parameters
    ----------
    range_mm : array_like, shape (n,)
        Range to the object per frame (mm), positive, finite, strictly monotone.
    focus_mm : float
        Focus distance ``R_f`` (mm), > 0: where the lens is focused (the paper: 1 m).
    dt : float, optional
        Sampling interval (time units; default 1, one frame).
    margin : float, optional
        ``L_f`` diverges at focus (``g = 0``). It is given only at frames at least
        ``margin * R_f`` from the focus plane (``|R - R_f| >= margin R_f``), NaN elsewhere;
        0 gives every frame whose step does not start at or cross focus. Default
        :data:`FOCUS_MARGIN` (the paper's approach from 1 m: frames at 800 mm and nearer).

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``L_f`` (1/time unit): positive while the blur grows (object nearer than focus and
        approaching), negative while it shrinks (farther than focus, approaching). ``L_f[0]``
        is NaN, and so is every step inside the margin or across focus.

    Raises
    ------
    TypeError, ValueError
        As :func:`true_looming` for ``range_mm`` and ``dt``; ``focus_mm`` not positive and
        finite; ``margin`` not in [0, 1).

    Examples
    --------
    >>> L = focus_looming([820.0, 800.0], 1000.0)
    >>> g = lambda r: 1 / r - 1 / 1000.0
    >>> round(float(L[1]), 12) == round(g(800.0) / g(820.0) - 1, 12)
    True
    """
    true_looming(range_mm, dt)  # checks range_mm and dt as it does (same errors)
    R = _series("range_mm", range_mm)
    rf = _positive("focus_mm", focus_mm)
    dt = _positive("dt", dt)
    m = _number("margin", margin, "a fraction in [0, 1)")
    if not 0 <= m < 1:
        raise ValueError(f"margin must be in [0, 1) (a fraction of focus_mm), got {margin!r}")
    out = np.full(R.shape, np.nan)
    if R.size < 2:
        return out
    g = 1.0 / R - 1.0 / rf
    a, b = g[:-1], g[1:]
    ok = (np.abs(R[1:] - rf) >= m * rf) & (a != 0) & (np.sign(a) == np.sign(b))
    with np.errstate(divide="ignore", invalid="ignore"):
        step = (np.abs(b) / np.abs(a) - 1.0) / dt
    out[1:] = np.where(ok, step, np.nan)
    return out


# --- using looming --------------------------------------------------------------------------
def looming_threshold(speed, r_min) -> float:
    """The looming at which an object at the minimum safe range is reached: ``v / R_min``.

    Parameters
    ----------
    speed : float
        Approach speed v (mm per time unit), > 0.
    r_min : float
        Minimum safe range R_min (mm), > 0.

    Returns
    -------
    float
        Threshold looming (1/time unit).

    Examples
    --------
    >>> looming_threshold(20.0, 400.0)
    0.05
    """
    return _positive("speed", speed) / _positive("r_min", r_min)


def collision_warning(L, speed, r_min):
    """Warn where looming exceeds ``v / R_min``: the object is nearer than the safe range.

    At constant speed ``v`` the looming is ``v / R``, so ``L > v / R_min`` exactly when
    ``R < R_min`` (paper section 2.1). No range is measured: only the cue's looming, the
    known speed and the chosen safe range enter.

    Parameters
    ----------
    L : float or array_like, shape (n,)
        Looming (1/time unit), raw or filtered.
    speed : float
        Approach speed v (mm per time unit, the time unit of ``L``), > 0.
    r_min : float
        Minimum safe range R_min (mm), > 0.

    Returns
    -------
    bool or numpy.ndarray of bool
        True where ``L > speed / r_min``. A NaN looming value gives False: no evidence, no
        warning (filter the series first if dropped frames must not silence the warning).
        A scalar ``L`` gives a Python bool.

    Examples
    --------
    >>> collision_warning([0.02, 0.04, np.nan, 0.06], speed=20.0, r_min=400.0)
    array([False, False, False,  True])
    """
    arr = _series("L", L, allow_scalar=True)
    thr = looming_threshold(speed, r_min)
    return _out(arr > thr, arr.ndim == 0)


def time_to_contact(L):
    """Time to contact ``τ = 1 / L`` (time units) at the current approach speed.

    For the discrete looming of :func:`true_looming`, ``τ[k] = dt R[k] / (R[k-1] - R[k])``:
    the time the last step's speed needs to cover the remaining range ``R[k]``.

    Parameters
    ----------
    L : float or array_like, shape (n,)
        Looming (1/time unit).

    Returns
    -------
    float or numpy.ndarray
        ``1 / L`` where ``L > 0``; ``+inf`` where ``L <= 0`` (not approaching: no contact);
        NaN where ``L`` is NaN. A scalar in gives a float.

    Examples
    --------
    >>> time_to_contact([0.1, 0.0, -0.05, np.nan])
    array([10., inf, inf, nan])
    """
    arr = _series("L", L, allow_scalar=True)
    tau = np.full(arr.shape, np.inf)
    pos = arr > 0
    np.divide(1.0, arr, out=tau, where=pos)
    tau[np.isnan(arr)] = np.nan
    return _out(tau, arr.ndim == 0)
