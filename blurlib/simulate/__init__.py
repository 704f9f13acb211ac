"""The world the estimator looks at: lenses, the camera that renders a frame, test patterns.

Stage 0 of the data flow (docs/CONTRIBUTING.md): :mod:`.optics` (lenses, the thin lens, the
circle of confusion), :mod:`.camera` (a frame of a scene at a range: defocus, pixel
integration, noise) and :mod:`.patterns` (analytic test images). Nothing here is used to
*measure* a frame: the estimator and the monitor never import this subpackage.
"""

from . import optics, camera, patterns  # noqa: F401  (in this order: each uses the ones before)
