"""The estimator's door: a frame checked and converted once (:class:`Frame`), and the frame
ready for the levels under a set of settings (:func:`_prepare`).

Part of :mod:`blurlib.estimate`. Every way in (:func:`blurlib.estimate.blur_map`,
:func:`blurlib.estimate.mean_blur`, the monitor's frames) makes one :class:`Frame` of the
image it is given: the camera's defective pixels repaired, the dtype rule of
:func:`blurlib.io.images.estimator_input` applied, the luminance and the clipped pixels
computed, the user's noise std put in luminance units. What is passed on is that frame,
never the raw image again. :func:`_prepare` then adds what the settings need (the levels,
the block grid, the noise estimate and the grey-level span): stage 0 of the method
(:mod:`blurlib.estimate`, docs/theory.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.images import estimator_input
from .luminance import _check_block, _contrast, _image_noise, _luminance
from .sensor.defects import check_defects, repair_defects
from .sensor.noise import noise_in_luminance
from .settings import EstimatorSettings


@dataclass(frozen=True)
class Frame:
    """A frame at the estimator's door (:func:`prepare_frame`).

    Attributes
    ----------
    image : numpy.ndarray
        The frame in :func:`blurlib.io.images.estimator_input`'s form (uint8, uint16 or a
        native float array; defective pixels repaired).
    lum : numpy.ndarray
        Its float32 luminance ``(H, W)`` (:func:`blurlib.estimate.as_luminance`).
    clipped : numpy.ndarray or None
        Its clipped pixels; None when there is none (or for a float frame).
    given_noise : float or None
        The noise std the user gave (``noise=``), in luminance units; None: the frame's own
        estimate is used.
    """

    image: np.ndarray
    lum: np.ndarray
    clipped: np.ndarray | None
    given_noise: float | None

    @property
    def shape(self) -> tuple:
        """``(H, W)`` (px)."""
        return self.lum.shape

    def noise(self, *, check_jpeg: bool = True) -> float:
        """The noise std (luminance units) the estimator uses: the given one, else the frame's
        own estimate (``check_jpeg``: warn if the frame is a decoded JPEG, whose noise that
        estimate cannot read)."""
        if self.given_noise is not None:
            return self.given_noise
        return _image_noise(self.image, self.lum, self.clipped, check_jpeg=check_jpeg)


def prepare_frame(image, *, defects=None, noise=None) -> Frame:
    """An image made a :class:`Frame`: repaired, converted and checked once.

    Parameters
    ----------
    image : numpy.ndarray
        Any image :func:`blurlib.estimate.blur_map` takes.
    defects : DefectMap or numpy.ndarray, optional
        The camera's defective pixels, repaired first (:func:`blurlib.estimate.repair_defects`).
    noise : float, optional
        The frame's noise std in its own grey levels (see :func:`blurlib.estimate.blur_map`).

    Raises
    ------
    TypeError, ValueError
        An image the estimator cannot read, a mask of another shape, a bad ``noise``; the
        message names the argument, the value and what was expected.
    """
    if isinstance(image, Frame):
        if defects is not None or noise is not None:
            raise TypeError("prepare_frame: a Frame is prepared already; give defects= and noise= "
                            "with the raw image")
        return image
    if defects is not None:
        image = repair_defects(image, defects)
    converted = estimator_input(image)
    lum, clipped, anyc = _luminance(converted)
    given = None if noise is None else noise_in_luminance(image, converted, noise)
    return Frame(converted, lum, clipped if anyc else None, given)


def check_camera_options(defects=None, noise=None) -> None:
    """The camera's options checked before any frame arrives (a monitor, a tracker): the
    defect mask's type and that it is one 2-D mask (its shape is each frame's to match), the
    noise a non-negative number. TypeError / ValueError naming the argument otherwise."""
    if defects is not None:
        check_defects(defects)
    if noise is not None:
        noise_in_luminance(np.zeros(1, np.uint8), np.zeros(1, np.uint8), noise)


@dataclass(frozen=True)
class _Prepared:
    """A frame ready for the per-level measurement under a set of settings."""

    lum: np.ndarray
    sat: np.ndarray | None
    pairs: tuple
    scales: list
    shape: tuple
    nby: int
    nbx: int
    noise: float
    contrast: float
    inversion: str


def _prepare(frame: Frame, settings: EstimatorSettings, *, noise=None, contrast=None) -> _Prepared:
    """Stage 0: the frame's size against the settings, the levels, the noise and grey-level span.

    ``noise`` and ``contrast`` (luminance units) override the frame's own (a crop measured as
    part of a larger image takes that image's, so that its blocks come out exactly as in the
    whole map).
    """
    H, W = frame.shape
    if min(H, W) < 8:
        raise ValueError(
            f"image must be at least 8 x 8 px to hold an edge and its re-blur kernels, got {H} x {W}"
        )
    block = settings.block
    _check_block(block, (H, W))
    sig_n = frame.noise() if noise is None else float(noise)
    if contrast is None:
        contrast = _contrast(frame.lum)
    sat = None if frame.clipped is None else frame.clipped.astype(np.uint8)
    return _Prepared(frame.lum, sat, settings.pairs, settings.scales, (H, W), H // block, W // block, sig_n,
                     contrast, settings.inversion)
