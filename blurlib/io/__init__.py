"""Frames in and files out: the image rule, folders and videos, atomic writes.

:mod:`.images` is the door every frame passes (dtypes, colour, bit depth: docs/inputs.md),
:mod:`.datasets` reads sequences of frames (folders, videos, the real and synthetic
sequences), :mod:`.atomic` writes files so that nothing is ever half-written.
"""

from . import atomic, images, datasets  # noqa: F401
