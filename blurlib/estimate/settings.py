"""The estimator's settings, listed and checked in one place: :class:`EstimatorSettings`.

Part of :mod:`blurlib.estimate`. Every function that measures blur takes these settings, as
keyword arguments named like the fields (``blur_map(image, psf="disc")``) or as one object
(``blur_map(image, EstimatorSettings(psf="disc"))``): :func:`blurlib.estimate.blur_map`,
:func:`blurlib.estimate.mean_blur`, :func:`blurlib.estimate.psf_fit`,
:class:`blurlib.collision.monitor.LoomingMonitor` and
:func:`blurlib.analysis.experiment.sequence_blur`. Either way they become one
:class:`EstimatorSettings` at the door (:func:`settings_of`), checked there once, and that
object is what the stages and the planned window path (:mod:`._window`) read.

What is not a setting of the estimator but of the camera or of the run stays a keyword of
its own: ``defects`` (the camera's defective pixels), ``noise`` (the camera's noise std) and
``workers`` (threads for one frame).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .models import PSFModel, _check_psf
from .scales import _resolve_levels

__all__ = ["EstimatorSettings", "settings_of", "SETTING_NAMES"]

_NUMBER = (int, float, np.integer, np.floating)


def _bool(name, v) -> bool:
    if not isinstance(v, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {v!r}")
    return bool(v)


@dataclass(frozen=True)
class EstimatorSettings:
    """The settings of the re-blur estimator (all lengths in pixels), checked when made.

    Parameters
    ----------
    sigma_a, sigma_b : float, optional
        Re-blur scales (px), ``0 < sigma_a < sigma_b``. ``None`` (default) blends the levels
        of :data:`blurlib.estimate.DEFAULT_LEVELS` per block
        (:data:`blurlib.estimate.TABULATED_LEVELS` for a tabulated ``psf``), measuring blur
        from below 0.5 px to :data:`blurlib.estimate.MAX_SIGMA_PX`.
    block : int
        Block size (px) of the output grid. Default 16.
    inversion : {"exact", "approx"}
        Exact inversion of the edge model (default) or Hu & de Haan's closed form.
    presmooth : float, optional
        Gaussian pre-smoothing (px) of the image before the ratio; default ``sigma_a / 2``
        per level with the exact inversion, 0 (the original image, differentiated by
        central differences, as published) with the approximate one.
    snr : float
        Edge pixels need a gradient (at ``sigma_a``) of at least ``snr`` times the noise std
        of that gradient; the noise is estimated from the image. Default 8.
    min_edge_pixels : int
        Edge pixels a block needs to be measured. Default 4.
    precision : float
        Scale selection: each block takes the finest level whose predicted relative std
        (from the image's noise and the block's edge strength) is at most ``precision``,
        else the most precise level if within four times that. Default 0.05.
    pyramid : bool
        Run each level whose sigma_a is 4 px or more on a Gaussian pyramid plane (halved
        until sigma_a is 2 plane px), where the same small kernels serve: the estimator is
        scale invariant and the pyramid's own blur is removed in the inversion. Default
        True; False filters the full image at every scale (slower; the same model).
    psf : {"gaussian", "disc"} or PSFModel
        The point-spread function the edges are inverted for: ``"gaussian"`` (default, the
        edge model of Hu & de Haan, inverted in closed form), ``"disc"`` (the uniform
        circle of confusion of a defocused lens, seen through square pixels) or a
        :class:`PSFModel` (a measured lens: :func:`blurlib.estimate.psf_measure.measure_psf`,
        or :meth:`PSFModel.from_kernel`). Non-Gaussian models are inverted by tables
        measured with this estimator (docs/psf-models.md): shipped for the disc and the
        default settings, built once per session otherwise (seconds to minutes). Whatever
        the model, a map's ``sigma`` is its moment-matched sigma.
    lines : bool
        Also measure edges that have an opposite edge within reach (bars, thin lines,
        gratings) with the line model of :mod:`blurlib.estimate.lines.model`, instead of
        marking them ``AMBIGUOUS``; ``BlurMap.model`` says which model each block used.
        Default False: on a real lens thin lines far from focus read as wide sharp bars, too
        little blur, and the window's mean stops following defocus
        (docs/lines_and_texture.md).
    texture : bool
        Measure the blocks no edge model fits (``AMBIGUOUS``, ``TOO_FINE``: dense texture,
        junctions) with the texture model of :mod:`blurlib.estimate.texture.model`: the
        ratio of the log gradient energies at the level's three scales, pooled over about
        80 px, which depends on the blur alone for a texture of power-law spectrum
        (docs/lines_and_texture.md, "The texture model"). Such blocks say
        ``BlockModel.TEXTURE``; every block an edge model reads keeps its value. Default
        False: it also reads some checkerboard corners (a little more error there), reads
        textures with a size of their own (bricks) and small blur (below about 1.5 px)
        high, costs extra time (docs/realtime.md), and under a disc-like lens holds only to
        about 4 px (docs/lines_and_texture.md, "Where it fails"). With ``lines=True`` too,
        the map is ``lines=True``'s, and a block it leaves without a value takes the
        texture model's reading of the step-model-only map (docs/lines_and_texture.md,
        "With the line model on").

    Raises
    ------
    TypeError, ValueError
        A setting of the wrong type or value; the message names it, the value and what was
        expected. (Whether ``block`` fits an image is checked with the image.)

    Notes
    -----
    Numbers are kept as Python ``float`` / ``int`` and switches as ``bool``, so two settings
    objects made from equal values are equal (and hash alike) whatever NumPy scalar types
    they were given. The PSF is kept as given (a name or a model object). ``pairs`` and
    ``scales`` are the resolved levels (``(sigma_a, sigma_b)`` pairs and their
    ``(t0, sigma_a, sigma_b)`` scales), ``model`` the resolved :class:`PSFModel`.

    Examples
    --------
    >>> s = EstimatorSettings(psf="disc", block=32)
    >>> s.model.name, s.block, len(s.pairs) > 1
    ('disc', 32, True)
    >>> EstimatorSettings(block=0)
    Traceback (most recent call last):
    ...
    ValueError: block must be a positive integer number of pixels, got 0
    """

    sigma_a: float | None = None
    sigma_b: float | None = None
    block: int = 16
    inversion: str = "exact"
    presmooth: float | None = None
    snr: float = 8.0
    min_edge_pixels: int = 4
    precision: float = 0.05
    pyramid: bool = True
    psf: str | PSFModel = "gaussian"
    lines: bool = False
    texture: bool = False

    def __post_init__(self):
        put = object.__setattr__
        # the switches first: cheap, and a bad one fails before anything is built
        for name in ("lines", "texture", "pyramid"):
            put(self, name, _bool(name, getattr(self, name)))
        model = _check_psf(self.psf)
        if self.inversion not in ("exact", "approx"):
            raise ValueError(f"inversion must be 'exact' or 'approx', got {self.inversion!r}")
        b = self.block
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)):
            raise TypeError(f"block must be an integer number of pixels, got {b!r}")
        if b < 1:
            raise ValueError(f"block must be a positive integer number of pixels, got {b!r}")
        put(self, "block", int(b))
        m = self.min_edge_pixels
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ValueError(f"min_edge_pixels must be a positive integer, got {m!r}")
        put(self, "min_edge_pixels", int(m))
        s = self.snr
        if isinstance(s, bool) or not (isinstance(s, _NUMBER) and math.isfinite(s) and s >= 0):
            raise ValueError(f"snr must be a non-negative number, got {s!r}")
        put(self, "snr", float(s))
        p = self.precision
        if isinstance(p, bool) or not (isinstance(p, _NUMBER) and math.isfinite(p) and p > 0):
            raise ValueError(f"precision must be a positive finite number, got {p!r}")
        put(self, "precision", float(p))
        presmooth = self.presmooth
        if presmooth is None and self.inversion == "approx":
            presmooth = 0.0  # the published method works on the original image
        # the levels: sigma_a, sigma_b and presmooth checked together (scales._resolve_levels)
        pairs, scales = _resolve_levels(self.sigma_a, self.sigma_b, presmooth, not model.analytic)
        for name in ("sigma_a", "sigma_b", "presmooth"):
            v = getattr(self, name)
            if v is not None:
                put(self, name, float(v))
        # derived, not fields: they take no part in equality or in repr
        put(self, "_model", model)
        put(self, "_presmooth", None if presmooth is None else float(presmooth))
        put(self, "_pairs", tuple(pairs))
        put(self, "_scales", list(scales))

    def __reduce__(self):
        # pickled as its fields and made anew (checked again): a worker process then resolves
        # a PSF name to the package's own model object, whose shipped tables are found by
        # identity, instead of receiving a copy of it (whose tables would be measured again)
        return (EstimatorSettings, tuple(getattr(self, name) for name in SETTING_NAMES))

    @property
    def model(self) -> PSFModel:
        """The PSF model ``psf`` names (or ``psf`` itself)."""
        return self._model

    @property
    def pairs(self) -> tuple:
        """The ``(sigma_a, sigma_b)`` pairs (px) measured, finest first."""
        return self._pairs

    @property
    def scales(self) -> list:
        """Each level's ``(t0, sigma_a, sigma_b)`` (px): the pre-smoothing and the re-blurs."""
        return list(self._scales)

    @property
    def presmooth_used(self) -> float | None:
        """``presmooth`` as the levels use it: 0 for the approximate inversion when not given."""
        return self._presmooth

    def as_dict(self) -> dict:
        """The settings as keyword arguments (every field)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def replace(self, **changes) -> "EstimatorSettings":
        """A copy with some settings changed (checked again)."""
        return settings_of(dict(self.as_dict(), **changes), "EstimatorSettings.replace")


#: The names of the estimator's settings (the fields of :class:`EstimatorSettings`).
SETTING_NAMES = tuple(f.name for f in dataclasses.fields(EstimatorSettings))


def settings_of(kwargs: dict, caller: str, settings: EstimatorSettings | None = None) -> EstimatorSettings:
    """The one :class:`EstimatorSettings` a call gives, as an object or as keyword arguments.

    Parameters
    ----------
    kwargs : dict
        Keyword arguments named like the settings' fields.
    caller : str
        The function's name, for the error messages.
    settings : EstimatorSettings, optional
        The settings as one object; then ``kwargs`` must be empty.

    Raises
    ------
    TypeError
        A keyword that is not a setting (naming it and the settings there are), ``settings``
        that is not an :class:`EstimatorSettings`, or both ``settings`` and keywords.
    ValueError
        A setting's value (see :class:`EstimatorSettings`).
    """
    if settings is not None:
        if not isinstance(settings, EstimatorSettings):
            raise TypeError(f"{caller}: settings must be a blurlib.EstimatorSettings or None, "
                            f"got {type(settings).__name__} {settings!r}")
        if kwargs:
            raise TypeError(f"{caller}: give the estimator's settings either as settings= or as keyword "
                            f"arguments, not both; got settings= and {sorted(kwargs)}")
        return settings
    unknown = sorted(set(kwargs) - set(SETTING_NAMES))
    if unknown:
        raise TypeError(f"{caller} got unexpected keyword argument(s) {unknown}: the estimator's settings "
                        f"are {list(SETTING_NAMES)} (blurlib.EstimatorSettings)")
    return EstimatorSettings(**kwargs)
