"""The experiment and what is computed from its tables.

:mod:`.experiment` (the paper's approach: hand focus, rendering, measuring, tidy tables),
:mod:`.batch` (many recordings on Dask), :mod:`.avoidance` (a robot in closed loop),
:mod:`.calibrate` (lens constants, range from blur, the corrected looming), :mod:`.report`
(``summary.csv``; ``blurlib dev make-data`` and ``blurlib dev summary`` run it) and :mod:`.coverage` (does the estimator read your scene:
``blurlib scene``, and the studies of docs/lines_and_texture.md).
"""

from . import experiment, batch, avoidance, calibrate, coverage, report  # noqa: F401
