"""Before the estimator: what a real sensor adds to a frame.

:mod:`.defects` finds and repairs defective (hot, dead, stuck) pixels; :mod:`.noise`
measures a camera's noise from still frames, which a JPEG frame hides from its own estimate
(docs/own-camera.md).
"""

from . import defects, noise  # noqa: F401
