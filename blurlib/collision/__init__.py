"""From blur to a collision warning: looming, its filters, other cues, the online monitor.

:mod:`.looming` (L = dr / r, the true looming, the warning and time to contact),
:mod:`.filters` (moving average, Kalman), :mod:`.cues` (scale and area looming beside blur
looming) and :mod:`.monitor` (:class:`~.monitor.LoomingMonitor`: one frame at a time, as a
robot runs it). None of them sees the simulation or the experiment's ground truth.
"""

from . import looming, filters, cues, monitor  # noqa: F401
