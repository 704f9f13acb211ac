"""The opt-in line model (``blur_map(lines=True)``): bars, thin lines and gratings.

:mod:`.model` measures and inverts the ambiguous edge pixels the step model leaves out;
:mod:`.tables` builds the shipped tables of the disc (``python -m blurlib.estimate.lines.tables
build-tables``). docs/lines_and_texture.md describes the model and where it fails.
"""

# tables is an entry point (python -m ... build-tables), so not imported here
from . import model  # noqa: F401
