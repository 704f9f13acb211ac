"""Blur estimation by re-blurring (Hu & de Haan): exact inversions, PSF models, scale selection.

The method
----------
A step edge of amplitude ``a`` blurred by a Gaussian of std ``sigma`` is re-blurred with
``sigma_a < sigma_b``.  Hu & de Haan [1]_ form the ratio of differences
``r = (I - I_a) / (I_a - I_b)``, independent of ``a`` and of the offset, and largest at the
edge, where (docs/theory.md, "The re-blur estimator")

    r_0(sigma) = (1/sigma - 1/sqrt(sigma^2 + sigma_a^2))
                 / (1/sqrt(sigma^2 + sigma_a^2) - 1/sqrt(sigma^2 + sigma_b^2)).

At the edge centre numerator and denominator of the intensity ratio both vanish; their limit
is the same ratio of the *gradients*, since the gradient of a blurred step peaks at
``a / (sqrt(2 pi) sigma)``. blurlib evaluates the ratio in that well-defined form:

1. Three derivative images at the total scales ``t = (presmooth, sigma_a, sigma_b)``: the
   image is pre-smoothed by ``presmooth = sigma_a / 2`` (so the finest derivative is well
   sampled; the inversion removes it exactly). Each derivative is a sampled Gaussian
   derivative *across* the edge's dominant axis and a fixed 1 px Gaussian *along* it, the
   same at every scale: a modulation along the edge (a checkerboard corner, a junction)
   then multiplies the three measurements alike and cancels in the ratio.
2. Edge pixels are the local maxima of the middle derivative along the dominant axis above a
   noise-adaptive threshold (the noise is estimated from the image, so the result does not
   depend on the grey-level scale).
   An edge pixel with an opposite-signed edge within ``2.5 sigma_b`` along the profile
   (the other side of a thin line, fine texture) is not used at that level: the step model
   does not hold there, and the coarse gradient would fall faster than the fine one and read
   as a large blur. With a tabulated PSF model (below) an edge pixel must also lie on a
   straight, unbroken stretch of edge. A block whose edges all fail this is ``AMBIGUOUS``.
3. Each derivative's peak is read at the sub-pixel edge position by a three-point
   log-quadratic interpolation (exact for the Gaussian profile of a blurred step).
4. Per block, ``r = sum(g_0 - g_a) / sum(g_a - g_b)`` over its edge pixels.
5. ``inversion="exact"`` inverts ``r(sigma)`` (the formula above with the pre-smoothing
   included, :func:`reblur_ratio`) by a monotone lookup table; an oblique edge's profile
   along the axis is stretched by ``1/cos(theta)``, which is undone with the edge direction.
   ``inversion="approx"`` uses the published closed form
   ``sigma ~ sigma_a sigma_b / ((sigma_b - sigma_a) r + sigma_b)`` on the original image,
   which assumes ``sigma << sigma_a`` and saturates below ``sigma_a``.

PSF models
----------
The formula above is the Gaussian's (``psf="gaussian"``, the default). A defocused lens
blurs with a disc, the circle of confusion (``psf="disc"``), and a user may have measured
another PSF (a :class:`PSFModel`). Such a model is inverted by a table measured with this
very estimator (:mod:`.psf_tables`): the ratio each level reads on noiseless straight edges
the model draws, over the model's sizes, six orientations and three sub-pixel offsets, so
the inversion is exact for the sampled, decimated measurement too. Whatever the model,
``sigma`` is the PSF's moment-matched sigma (the per-axis std of a point's image, pixel
area included; a disc of radius rho: sqrt(rho^2 / 4 + 1/12)). The disc's tables ship with
the package; see docs/psf-models.md.

Scale selection
---------------
One re-blur pair serves about an octave and a half of blur. By default five levels are
computed, ``(sigma_a, sigma_b) = (2, 4), (4, 8), (8, 16), (16, 32), (32, 64)`` px; the
coarse ones run on a Gaussian pyramid (planes halved by ``cv2.pyrDown``) with the same small
kernels, which the scale invariance of the model allows; the pyramid's own blur is removed
in the inversion (for a tabulated model, the table holds it). A tabulated model (the disc)
uses ``TABULATED_LEVELS``, the same five and the half-octave pairs between them: a disc is
measured by a level only to about 1.45 ``sigma_a``, where its ratio reaches the large-blur
limit of every PSF (:func:`.scales.ratio_limit`). Where a block is smaller than
``MIN_SUPPORT`` plane pixels on a level's plane (16 px blocks on planes 3 and 4), its sums
are pooled with its neighbours' (3 x 3 and 5 x 5 blocks), and it keeps a value only where it
holds an edge pixel itself. For every block and level the estimate's relative std is
predicted from the image noise, the block's edge strength and the slope of the model. The
levels are then blended in log-blur: a level weighs most where the blur is half its
``sigma_a`` (its pre-smoothing scale, where even a non-Gaussian PSF is seen through a kernel
at least as wide as itself), its weight falls to zero two octaves away, it also needs its
*own* estimate inside that band, and it fades out as its predicted precision goes from
``precision`` (default 5 %) to four times that. The weights are taken at the blend itself (a
fixed point). Every part of this is continuous, so the estimate has no steps when the blur
passes from one level to the next. How far the blended levels disagree is
``BlurMap.misfit`` (small when the PSF model fits, :func:`psf_fit`). A block whose blur
exceeds what the coarsest level resolves is ``BEYOND_RANGE`` (NaN): a Gaussian is measured
to about ``3 x 32`` px, a disc to about 46 px (:data:`MAX_SIGMA_PX`; the coarsest table ends at 48 px; a ratio
within its noise of the large-blur limit is beyond a level's range, and a block beyond a
coarser level's range is beyond every finer one's), depending on noise and contrast. A pair given by the caller is used as it is,
as one level.

Layout
------
The subpackage's modules are the stages a frame goes through: :mod:`.luminance` (grey
levels in [0, 1], clipped pixels, noise), :mod:`.derivatives` (kernels, pyramid planes,
sub-pixel peak reading), :mod:`.edges` (edge pixels, the opposite-edge check, per-block
sums), :mod:`.models` (the Gaussian edge model and its inversion, the PSF models),
:mod:`.psf_tables` (the measured inversions of the other models), :mod:`.scales` (per-level
inversion, predicted precision, blending) and :mod:`.blurmap` (the result type and windows);
:mod:`.lines` and :mod:`.texture` are the opt-in models, each a folder (lines: the model and
its tables; texture: the model and its reading over a whole window, tracked from frame to
frame). Before stage 0, :mod:`.sensor` holds what a real sensor needs (:mod:`.sensor.defects`
repairs defective pixels, :mod:`.sensor.noise` measures a camera's noise from still frames,
for ``noise=``, which JPEG frames need), and :mod:`.jpeg` tells a frame decoded from a JPEG.
:mod:`.hu2006` is the paper's estimator as Hu & de Haan published it (one re-blur pair, the
closed form, the block maximum), beside this one for the reproduction's comparison.
:mod:`.pipeline` holds :func:`blur_map`,
:func:`mean_blur` and :func:`psf_fit`, which run the stages in that order; this module only
names what a user calls. The per-pixel work of stages 1-4 (the filters, the edge pixels, their peaks and
the block sums) runs in compiled kernels, :mod:`._kernels` (numba, compiled once by ``make
env``): the derivatives are separable, so the 1 px along-edge smoothing is done once per
plane and each scale is one 1-D pass across; the middle scale is filtered over the plane
(edge pixels are its maxima), the fine and coarse ones are read at the edge pixels only, bit
for bit the values a whole-plane filter would hold there (docs/realtime.md, "How the fast
path works"). :mod:`blurlib.estimate._reference` does the same measurement one pixel at a time.

References
----------
.. [1] H. Hu and G. de Haan, "Low cost robust blur estimator", Proc. IEEE International
       Conference on Image Processing (ICIP), 2006, pp. 617-620,
       doi:10.1109/ICIP.2006.312411.
"""

from __future__ import annotations

from .blurmap import BlockModel, BlockStatus, BlurMap, WindowStats, central_window
from .luminance import as_luminance, noise_sigma
from .models import DISC, GAUSSIAN, PSF_NAMES, PSFModel, invert_ratio, reblur_ratio
from .pipeline import PSFFit, blur_map, mean_blur, psf_fit
from .settings import EstimatorSettings
from .scales import DEFAULT_LEVELS, MAX_SIGMA_PX, TABULATED_LEVELS
from .sensor.defects import DEFECT_THRESHOLD, DefectMap, find_defects, repair_defects
from .jpeg import JPEGWarning, jpeg_steps
from .hu2006 import hu2006_map, hu2006_pixel_map
from .sensor.noise import measure_noise
from .texture.window import TextureTracker, WindowTexture, track_texture, window_texture
from .psf_measure import MeasuredPSF, load_psf, measure_psf, save_psf

__all__ = [
    "BlockStatus",
    "BlockModel",
    "BlurMap",
    "WindowStats",
    "blur_map",
    "mean_blur",
    "central_window",
    "reblur_ratio",
    "invert_ratio",
    "as_luminance",
    "noise_sigma",
    "DEFAULT_LEVELS",
    "TABULATED_LEVELS",
    "MAX_SIGMA_PX",
    "EstimatorSettings",
    "PSF_NAMES",
    "PSFModel",
    "GAUSSIAN",
    "DISC",
    "PSFFit",
    "psf_fit",
    "window_texture",
    "WindowTexture",
    "TextureTracker",
    "track_texture",
    "DefectMap",
    "find_defects",
    "repair_defects",
    "measure_noise",
    "jpeg_steps",
    "hu2006_map",
    "hu2006_pixel_map",
    "JPEGWarning",
    "DEFECT_THRESHOLD",
    "measure_psf",
    "MeasuredPSF",
    "save_psf",
    "load_psf",
]
