"""The opt-in line model (``blur_map(lines=True)``): bars, thin lines and gratings.

:mod:`.model` measures and inverts the ambiguous edge pixels the step model leaves out;
:mod:`.tables` builds the shipped tables of the disc (``blurlib dev line-tables
--build``). docs/lines_and_texture.md describes the model and where it fails.
"""

from . import model, tables  # noqa: F401
