"""Thin-lens optics: lenses, cameras, the blur circle and the paper's three lenses.

All lengths are in millimetres measured from the lens, image quantities in pixels.
The formulas are those of docs/theory.md, "Thin lens and the circle of confusion" (thin lens, circle of confusion):

* aperture diameter ``A = f / N``;
* blur-circle diameter on the sensor ``c = A f |s - s_f| / (s (s_f - f))``;
* for an object nearer than focus, ``c = K (1/s - 1/s_f)`` with ``K = A f s_f / (s_f - f)``
  and ``c_f = K / s_f = A f / (s_f - f)`` the blur an object at infinity would have;
* magnification ``m = f / (s - f)``;
* Gaussian model of the defocus PSF ``sigma = k (c / 2) / p`` pixels, plus an in-focus floor
  ``sigma_0`` that adds in quadrature.

References
----------
.. [1] E. Hecht, *Optics*, 4th ed., Addison-Wesley, 2002, ch. 5 (thin lenses).
.. [2] A. P. Pentland, "A new sense for depth of field", IEEE TPAMI 9(4), 1987,
       doi:10.1109/TPAMI.1987.4767940 (blur circle as a Gaussian, sigma proportional to c).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = [
    "Lens",
    "Camera",
    "LENS_25MM",
    "LENS_8MM",
    "LENS_4_3MM",
    "LENS_50MM",
    "PAPER_LENSES",
    "LENS_PRESETS",
    "SENSOR_PITCH_MM",
    "SENSOR_SHAPE_PX",
    "paper_camera",
    "aperture_mm",
    "blur_circle_mm",
    "blur_circle_px",
    "blur_sigma_px",
    "blur_at_infinity_mm",
    "magnification",
    "depth_of_field",
    "blur_constant_mm2",
]


def _positive(name: str, value, *, allow_inf: bool = False) -> float:
    """Return ``value`` as float, or raise naming the argument if it is not > 0."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a positive number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not (v > 0) or (math.isinf(v) and not allow_inf) or math.isnan(v):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class Lens:
    """A thin lens.

    Parameters
    ----------
    focal_length_mm : float
        Focal length f (mm).
    f_number : float
        Relative aperture N (dimensionless); the aperture diameter is f / N (mm).
    name : str, optional
        A label for tables and plots.
    """

    focal_length_mm: float
    f_number: float
    name: str = ""

    def __post_init__(self):
        _positive("focal_length_mm", self.focal_length_mm)
        _positive("f_number", self.f_number)

    @property
    def aperture_mm(self) -> float:
        """Aperture diameter A = f / N (mm)."""
        return self.focal_length_mm / self.f_number


@dataclass(frozen=True)
class Camera:
    """A lens on a sensor, focused at a distance, with its noise model.

    Parameters
    ----------
    lens : Lens
        The lens.
    pixel_pitch_mm : float
        Pixel pitch p (mm). Default 0.0074 (7.4 um, a 1/3-inch VGA machine-vision CCD).
    width_px, height_px : int
        Sensor size (pixels). Default 640 x 480.
    focus_mm : float
        Distance s_f from the lens at which the lens is focused (mm). Default 1000.
    psf_factor : float
        k in sigma = k (c/2) / p: the Gaussian sigma of a defocus disc of diameter c. 0.5 matches
        the second moment of a uniform disc (docs/theory.md, "Thin lens and the circle of confusion"). Default 0.5.
    sigma0_px : float
        In-focus blur floor of the optics (aberrations and diffraction), a Gaussian sigma in
        pixels that adds in quadrature to the defocus blur. Pixel integration is not included:
        the renderer integrates over each pixel's area. Default 0.4 px, a typical C-mount lens
        near f/2-f/2.8 on 7.4 um pixels (diffraction alone is about 0.1 px).
    full_well_e : float
        Full-well capacity (electrons); the white level of the 8-bit output. Default 20000.
    exposure : float
        Fraction of the full well reached by a white (reflectance 1) target. Default 0.8.
    read_noise_e : float
        Read noise (electrons, rms). Default 12.
    """

    lens: Lens
    pixel_pitch_mm: float = 0.0074
    width_px: int = 640
    height_px: int = 480
    focus_mm: float = 1000.0
    psf_factor: float = 0.5
    sigma0_px: float = 0.4
    full_well_e: float = 20000.0
    exposure: float = 0.8
    read_noise_e: float = 12.0

    def __post_init__(self):
        if not isinstance(self.lens, Lens):
            raise TypeError(f"lens must be a blurlib.simulate.optics.Lens, got {self.lens!r}")
        _positive("pixel_pitch_mm", self.pixel_pitch_mm)
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        f = _positive("focus_mm", self.focus_mm, allow_inf=True)
        if f <= self.lens.focal_length_mm:
            raise ValueError(
                f"focus_mm must exceed the focal length {self.lens.focal_length_mm} mm, got {f!r}"
            )
        _positive("psf_factor", self.psf_factor)
        if not (self.sigma0_px >= 0 and math.isfinite(self.sigma0_px)):
            raise ValueError(f"sigma0_px must be >= 0 and finite, got {self.sigma0_px!r}")
        _positive("full_well_e", self.full_well_e)
        _positive("exposure", self.exposure)
        if not (self.read_noise_e >= 0 and math.isfinite(self.read_noise_e)):
            raise ValueError(f"read_noise_e must be >= 0 and finite, got {self.read_noise_e!r}")

    def focused_at(self, focus_mm: float) -> "Camera":
        """The same camera refocused at ``focus_mm`` (mm)."""
        return replace(self, focus_mm=float(focus_mm))


def _distance(name: str, s, lens: Lens) -> np.ndarray:
    arr = np.asarray(s, dtype=float)
    if arr.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be numeric (mm), got {s!r}")
    if np.any(~(arr > lens.focal_length_mm)):
        raise ValueError(
            f"{name} must be greater than the focal length {lens.focal_length_mm} mm "
            f"(an object nearer than f forms no real image), got {s!r}"
        )
    return arr


def _out(x: np.ndarray):
    return float(x) if np.ndim(x) == 0 else x


def aperture_mm(lens: Lens) -> float:
    """Aperture diameter A = f / N (mm)."""
    return lens.aperture_mm


def blur_constant_mm2(camera: Camera) -> float:
    """K = A f s_f / (s_f - f) (mm^2), so that c = K |1/s - 1/s_f| (mm)."""
    f, sf = camera.lens.focal_length_mm, camera.focus_mm
    if math.isinf(sf):
        return camera.lens.aperture_mm * f
    return camera.lens.aperture_mm * f * sf / (sf - f)


def blur_circle_mm(camera: Camera, distance_mm):
    """Blur-circle diameter on the sensor (mm) of an object at ``distance_mm``.

    Parameters
    ----------
    camera : Camera
        Lens and focus distance s_f (mm).
    distance_mm : float or array_like
        Object distance s from the lens (mm), > f.

    Returns
    -------
    float or numpy.ndarray
        ``c = A f |s - s_f| / (s (s_f - f))`` (mm); ``A f / s`` when focused at infinity.

    Examples
    --------
    >>> cam = Camera(Lens(25.0, 2.8), focus_mm=1000.0)
    >>> round(blur_circle_mm(cam, 800.0), 4)
    0.0572
    """
    s = _distance("distance_mm", distance_mm, camera.lens)
    K = blur_constant_mm2(camera)
    inv_sf = 0.0 if math.isinf(camera.focus_mm) else 1.0 / camera.focus_mm
    return _out(K * np.abs(1.0 / s - inv_sf))


def blur_circle_px(camera: Camera, distance_mm):
    """Blur-circle diameter in pixels, ``c / p``."""
    return _out(np.asarray(blur_circle_mm(camera, distance_mm)) / camera.pixel_pitch_mm)


def blur_sigma_px(camera: Camera, distance_mm, *, include_floor: bool = True):
    """Moment-matched blur sigma (px) of an object at ``distance_mm``.

    ``sigma_d = k c / 2`` (c the blur-circle diameter in px) for the defocus alone, which for
    the default ``k = 0.5`` is ``c / 4``, the per-axis standard deviation of the defocus disc
    (docs/theory.md, "Notation and units"); with ``include_floor`` the in-focus floor is added
    in quadrature: ``sqrt(sigma_d**2 + sigma0**2)``.
    """
    sd = camera.psf_factor * 0.5 * np.asarray(blur_circle_px(camera, distance_mm))
    if include_floor:
        sd = np.sqrt(sd**2 + camera.sigma0_px**2)
    return _out(sd)


def blur_at_infinity_mm(camera: Camera) -> float:
    """c_f = A f / (s_f - f) (mm): the blur circle of an object at infinity."""
    f, sf = camera.lens.focal_length_mm, camera.focus_mm
    if math.isinf(sf):
        return 0.0
    return camera.lens.aperture_mm * f / (sf - f)


def magnification(lens: Lens, distance_mm):
    """Lateral magnification m = f / (s - f) of an object at ``distance_mm`` (mm)."""
    s = _distance("distance_mm", distance_mm, lens)
    return _out(lens.focal_length_mm / (s - lens.focal_length_mm))


def depth_of_field(camera: Camera, max_blur_px: float = 1.0) -> tuple[float, float]:
    """Near and far limits (mm) where the blur circle stays below ``max_blur_px`` pixels.

    Parameters
    ----------
    camera : Camera
        Lens, pixel pitch and focus distance.
    max_blur_px : float
        Acceptable blur-circle diameter (pixels). Default 1 pixel.

    Returns
    -------
    (near_mm, far_mm) : tuple of float
        ``far_mm`` is ``inf`` beyond the hyperfocal distance.
    """
    cmax = _positive("max_blur_px", max_blur_px) * camera.pixel_pitch_mm
    K = blur_constant_mm2(camera)
    inv_sf = 0.0 if math.isinf(camera.focus_mm) else 1.0 / camera.focus_mm
    near = 1.0 / (inv_sf + cmax / K)
    far_inv = inv_sf - cmax / K
    far = math.inf if far_inv <= 0 else 1.0 / far_inv
    return float(near), float(far)


# --- the paper's lenses ---------------------------------------------------------------------
#: Pixel pitch of the documented sensor (mm): a 1/3-inch VGA machine-vision CCD (7.4 um).
SENSOR_PITCH_MM = 0.0074
#: Its size (width, height) in pixels.
SENSOR_SHAPE_PX = (640, 480)

#: 25 mm telephoto at f/2.8.
LENS_25MM = Lens(25.0, 2.8, "25mm")
#: 8 mm telephoto at f/2.
LENS_8MM = Lens(8.0, 2.0, "8mm")
#: 4.3 mm standard lens at f/2.
LENS_4_3MM = Lens(4.3, 2.0, "4.3mm")

PAPER_LENSES: dict[str, Lens] = {"25mm": LENS_25MM, "8mm": LENS_8MM, "4.3mm": LENS_4_3MM}

#: 50 mm telephoto at f/2.8: the longer lens the paper asks about ("say a 50mm").
#:
#: Why f/2.8. 50 mm C-mount machine-vision lenses for 1/3-inch to 2/3-inch sensors open to
#: about f/1.4-f/2.8 and stop down to f/16; f/2.8 is a working aperture every such lens has,
#: and it is the 25 mm preset's, so the comparison with the paper's longest lens changes the
#: focal length alone. Blur then scales as f^2 (``K = A f s_f / (s_f - f)``, ``A = f / N``).
#: Hand-worked, focused at 1 m on 7.4 um pixels: A = 17.86 mm, K = 939.8 mm^2; at 800 mm
#: c = 939.8 (1/800 - 1/1000) = 0.235 mm = 31.8 px (the 25 mm lens: 7.7 px), a moment-matched
#: sigma c / 4 of 7.9 px, reaching the estimator's largest measurable disc (about 46 px) near 410 mm; c_f = K / s_f = 127 px (25 mm: 31 px).
LENS_50MM = Lens(50.0, 2.8, "50mm")

#: Every lens preset :func:`paper_camera` knows: the paper's three and the 50 mm lens.
LENS_PRESETS: dict[str, Lens] = {**PAPER_LENSES, "50mm": LENS_50MM}
PAPER_LENSES_DOC = """
Why these presets. The paper names only the focal lengths (25 mm and 8 mm 'telephoto',
4.3 mm 'standard'), a hand focus at 1 m and a 1 m to close-range approach. Its findings fix
the rest qualitatively: blur must grow smoothly for all three, the 25 mm lens must have
distinct 'layers' of blur and pass the point where blur is too large to estimate, and the
4.3 mm lens must barely change. Depth of field scales as f^2 / N, so with the common
machine-vision apertures f/2.8 (25 mm) and f/2 (8 mm, 4.3 mm) on a 1/3-inch VGA CCD with 7.4 um
pixels the blur-circle diameters at the close end are (docs/theory.md, "Thin lens and the circle of confusion"):
25 mm at 800 mm: 7.7 px, at 500 mm: 31 px; 8 mm at 400 mm: 6.5 px; 4.3 mm at 200 mm: 5.0 px.
With k = 0.5 these are Gaussian sigmas of about 1.9, 7.7, 1.6 and 1.25 px: the 25 mm lens
reaches about 31 px at 200 mm (inside the estimator's range for the disc, ``MAX_SIGMA_PX['disc']``
of about 46 px), the 8 mm
lens a few pixels, and the 4.3 mm lens stays near the in-focus floor. No number was chosen to fit a figure.
"""


def paper_camera(lens: str | Lens = "25mm", focus_mm: float = 1000.0, **kwargs) -> Camera:
    """The paper's camera: one of its three lenses (or the 50 mm lens) on the documented VGA sensor.

    Parameters
    ----------
    lens : {"25mm", "8mm", "4.3mm", "50mm"} or Lens
        A preset name (:data:`LENS_PRESETS`: the paper's three lenses and the 50 mm lens of
        its open question, :data:`LENS_50MM`) or a lens.
    focus_mm : float
        Focus distance s_f (mm). Default 1000, the paper's starting range.
    **kwargs
        Other :class:`Camera` fields (noise, floor, PSF factor).

    Notes
    -----
    The choice of sensor and f-numbers:
    """
    if isinstance(lens, str):
        if lens not in LENS_PRESETS:
            raise ValueError(f"lens must be one of {sorted(LENS_PRESETS)} or a Lens, got {lens!r}")
        lens = LENS_PRESETS[lens]
    elif not isinstance(lens, Lens):
        raise TypeError(f"lens must be a preset name or a Lens, got {lens!r}")
    return Camera(
        lens,
        pixel_pitch_mm=SENSOR_PITCH_MM,
        width_px=SENSOR_SHAPE_PX[0],
        height_px=SENSOR_SHAPE_PX[1],
        focus_mm=focus_mm,
        **kwargs,
    )


paper_camera.__doc__ += PAPER_LENSES_DOC
