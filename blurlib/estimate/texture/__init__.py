"""The opt-in texture model (``blur_map(texture=True)``): blur from dense texture.

:mod:`.model` reads blur from how a texture's gradient energy falls across scales;
:mod:`.window` reads it over a whole window and tracks it from frame to frame
(:func:`~.window.window_texture`, :class:`~.window.TextureTracker`).
docs/lines_and_texture.md describes the model and where it fails.
"""

from . import model, window  # noqa: F401
