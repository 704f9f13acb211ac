"""Any NumPy image as the blur estimator's input: the dtype rule, in one place.

:func:`estimator_input` turns every array NumPy makes into one of the three forms the
estimator reads (uint8, uint16 or a native float), or raises a clear error. The rule
(also stated in :func:`blurlib.blur_map`'s docstring and in ``docs/inputs.md``):

* **uint8 and uint16** keep their full-scale meaning: 0 is black, 255 (65535) is white, and a
  pixel at 0 or at the maximum counts as clipped (saturated) in any channel.
* **Every other integer dtype** (int8-int64, uint32, uint64, either byte order) is read *by
  value*: its pixels are grey levels. They must lie in 0..65535; they are then read exactly
  as the smallest of uint8 (values 0..255) and uint16 (values 256..65535) that holds them,
  so ``np.array(pixels)`` built from Python ints (int64) gives the same blur map as the same
  pixels in uint8, bit for bit. A negative value or one above 65535 is a ValueError naming
  the dtype, the range found and the range expected.
* **Floats** (float16, float32, float64, either byte order) are used as they are: any finite
  values on any scale (the estimator measures the noise from the image, so 0..1 and 0..255
  read alike, up to rounding). No float pixel counts as clipped and there is no quantisation
  floor on the noise. NaN or inf is a ValueError. An image whose largest magnitude lies
  outside :data:`FLOAT_SAFE` (2^-16 .. 2^32, far from any grey scale) is first multiplied by
  a power of two that brings it to [0.5, 1): exact, and it keeps such an image (1e-20 or
  1e300) from underflowing the estimator's floors or overflowing float32.
* Byte order, memory layout (strides, Fortran order, views) and subclasses that are plain
  arrays underneath (``numpy.memmap``) never change the result. bool, complex, object,
  string, datetime and structured dtypes are a TypeError; so is a masked array (fill the
  masked pixels first: ``image.filled(value)``), since the estimator has no notion of a mask.

Shapes: ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA; the alpha channel is
dropped before anything else, so it never decides the integer range nor the clipped pixels.

This module also names the exceptions that mark a frame as unusable when a sequence is
measured with ``on_error="nan"`` (:data:`FRAME_ERRORS`, :func:`frame_error_reason`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["estimator_input", "FRAME_ERRORS", "frame_error_reason", "FLOAT_SAFE"]

#: Float images whose largest magnitude lies outside this band are multiplied by a power of
#: two that brings it to [0.5, 1) (exact); inside it they are used as they are.
FLOAT_SAFE = (2.0**-16, 2.0**32)
_UINT8_MAX = 255
_UINT16_MAX = 65535


def _describe(x) -> str:
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"  # big-endian shows as '>u2'
    s = repr(x)
    return s if len(s) < 60 else s[:57] + "..."


def estimator_input(image) -> np.ndarray:
    """``image`` as uint8, uint16 or a native-order float array the estimator can read.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)``, ``(H, W, 3)`` or ``(H, W, 4)`` (alpha dropped), any integer or float
        dtype, any byte order or memory layout (see the module docstring for the rule).

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` or ``(H, W, 3)``: uint8 or uint16 (native order) for integer input, the
        input's float dtype in native order for float input (float32 for a rescaled
        float16, see :data:`FLOAT_SAFE`); always C-contiguous. An input
        that is already a C-contiguous uint8 or uint16 (or native float) array with no
        alpha to drop is returned as it is, not copied.

    Raises
    ------
    TypeError
        Not a numpy array, a masked array, or a dtype that is not integer or float.
    ValueError
        Wrong number of dimensions or channels, empty, an integer image outside 0..65535
        (other than uint8/uint16), a float image with NaN or inf.
    """
    if image is None or not isinstance(image, np.ndarray):
        raise TypeError(
            f"image must be a numpy array (H, W) or (H, W, 3|4), got {_describe(image)}"
        )
    if isinstance(image, np.ma.MaskedArray):
        raise TypeError(
            f"image must be a plain numpy array, got a masked array ({_describe(image)}); "
            "the estimator has no notion of a mask: fill the masked pixels first "
            "(image.filled(value))"
        )
    dt = image.dtype
    if dt.kind not in "uif" or dt == np.bool_:
        raise TypeError(
            f"image must have an integer or float dtype, got {_describe(image)} "
            "(bool, complex, object, string, datetime and structured dtypes cannot be an image)"
        )
    if image.ndim == 3 and image.shape[2] in (3, 4):
        arr = image[..., :3]
    elif image.ndim == 2:
        arr = image
    else:
        raise ValueError(
            f"image must be 2-D (H, W) or 3-D (H, W, 3|4), got {_describe(image)}"
        )
    if image.size == 0:
        raise ValueError(f"image must not be empty, got {_describe(image)}")
    # a plain, C-ordered, native array: a subclass (numpy.memmap) becomes its data, and the
    # layout cannot change the float32 sums of the luminance (a strided RGB matmul can)
    if type(arr) is not np.ndarray or not arr.flags.c_contiguous or not dt.isnative:
        arr = np.ascontiguousarray(arr, dtype=dt.newbyteorder("="))
    if dt.kind == "f":
        finite = np.isfinite(arr)
        if not finite.all():
            raise ValueError(
                f"image must hold finite values; got NaN or inf pixels in {_describe(image)}"
            )
        big = float(np.max(np.abs(arr)))
        if big > 0 and not (FLOAT_SAFE[0] <= big <= FLOAT_SAFE[1]):
            # far outside any grey scale, the estimator's tiny absolute floors (1e-12 on a
            # gradient) or float32 would bite: a power of two brings the largest magnitude to
            # [0.5, 1), exactly (it only changes exponents), so the blur is the same
            if arr.dtype == np.float16:
                arr = arr.astype(np.float32)
            arr = np.ldexp(arr, -math.frexp(big)[1]).astype(arr.dtype, copy=False)
        return arr
    if arr.dtype in (np.uint8, np.uint16):
        return arr
    lo, hi = int(arr.min()), int(arr.max())
    if lo < 0 or hi > _UINT16_MAX:
        raise ValueError(
            f"image of dtype {dt} is read by value (grey levels) and must lie in "
            f"0..{_UINT16_MAX}, got values {lo}..{hi}; only uint8 and uint16 keep a "
            "full-scale meaning: convert to float to use another scale "
            "(e.g. image.astype(float))"
        )
    return arr.astype(np.uint8 if hi <= _UINT8_MAX else np.uint16)


def frame_sequence(frames, one_image_hint: str, command: str):
    """An iterator over ``frames`` (a sequence, an ``(N, H, W)`` stack or any iterable of
    images), refusing one image (``one_image_hint`` says what to do instead) and a path
    (``command`` is the CLI subcommand that reads files), each with a TypeError that says so.
    The frames themselves are not checked here."""
    import os

    if isinstance(frames, np.ndarray) and (frames.ndim == 2 or (frames.ndim == 3 and frames.shape[2] in (3, 4))):
        raise TypeError(f"frames must be a sequence of frames (a list of images, or an (N, H, W) stack), "
                        f"got one image of shape {frames.shape}: {one_image_hint}")
    if isinstance(frames, (str, bytes, os.PathLike)):
        raise TypeError(f"frames must be a sequence of images (arrays), got the path {str(frames)!r}: read "
                        f"them first (blurlib.load_image_folder, blurlib.read_image), or use 'blurlib {command}'")
    try:
        return iter(frames)
    except TypeError:
        raise TypeError(f"frames must be a sequence or iterable of images, got {type(frames).__name__}") from None


# --- frames that cannot be measured ------------------------------------------------------------
def _frame_errors() -> tuple:
    import cv2

    return (OSError, ValueError, TypeError, cv2.error)


#: Exceptions that make one frame unusable (unreadable file, invalid image) rather than the
#: whole run: what ``on_error="nan"`` turns into a row of NaN with its reason. Anything else
#: (KeyboardInterrupt, MemoryError, a bug) propagates.
FRAME_ERRORS: tuple = _frame_errors()


def frame_error_reason(exc: BaseException) -> str:
    """One line saying why a frame was skipped: ``"<ExceptionType>: <message>"``."""
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def bit_depth(image) -> int:
    """The bit depth a 16-bit image's data were recorded with: 10, 12, 14 or 16.

    A 10-, 12- or 14-bit camera stores its values in a 16-bit file; judged from the image's
    largest grey or colour value (an alpha channel left out): the smallest of 10, 12, 14, 16
    bits that holds it. A dark photograph of full 16-bit depth reads as fewer bits too, so a
    caller that rescales by it should say so. The estimator itself never rescales
    (:func:`estimator_input`: 65535 is white); :func:`blurlib.analysis.coverage.load_texture`
    does, to print a photograph as a scene.

    Raises
    ------
    TypeError
        ``image`` is not a uint16 array.
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint16:
        raise TypeError(f"image must be a uint16 array, got {_describe(image)}")
    top = int((arr[..., :3] if arr.ndim == 3 else arr).max()) if arr.size else 0
    return next(b for b in (10, 12, 14, 16) if top < 2**b)
