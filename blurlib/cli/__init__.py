"""The ``blurlib`` command line: simulate an approach, measure blur, get looming and a warning.

Eight subcommands (and ``dev``), each a thin layer over the library (docs/cli.md shows what a user types
and sees)::

    blurlib simulate --lens 25mm --out run/          # render an approach: PNG frames + metadata.csv
    blurlib blur run/frame_000.png run/frame_010.png  # mean blur (px) and valid blocks per image
    blurlib loom run/ --speed 20 --r-min 300          # looming.csv, looming.png, the first warning
    blurlib defects run/ --out defects.png            # the camera's hot/dead pixels, for --defects
    blurlib noise still/                              # the camera's noise, for --noise (JPEG frames)
    blurlib scene my_scene.jpg                        # how the estimator reads your scene at known blurs
    blurlib calibrate fpd.csv --out cal.json          # the lens: measured PSF, K, R_f, sigma0, a held-out test
    blurlib range fpd2.csv --calibration cal.json     # range from blur per frame (range.csv)

``python -m blurlib`` is the same program; the console script ``blurlib`` is installed with
the package (``[project.scripts]`` in pyproject.toml).

Errors. A problem with what the user gave (a missing file, an empty folder, an unknown lens,
a negative speed, an unreadable image or video, a bad window) is reported as one line on
stderr, ``blurlib: error: ...``, and a non-zero exit status: 2 for a command line argparse
refuses, 1 for an input the library refuses (its ``TypeError``, ``ValueError`` or
``OSError``, which name the argument, the value and what was expected). Any other exception
is a bug in blurlib: it is reported as one line ``blurlib: internal error: ...`` with exit
status 70 (``EX_SOFTWARE``); ``--debug`` (anywhere on the line) lets every exception through
with its traceback instead. Ctrl-C exits with status 130. Library warnings (a frame with no
valid block, a frame skipped) are printed as one line each, ``blurlib: warning: ...``.

Progress bars (tqdm) go to stderr when stderr is a terminal; ``--progress`` forces them,
``--no-progress`` hides them.

The package: one module per subcommand (``simulate``, ``blur``, ``loom``, ``defects``,
``noise``, ``scene``: each an ``add_parser`` and a ``run``), the options and frame sources
they share (``_args``, ``_frames``), how a command is run and its errors reported (``_run``),
and the program that puts them together (``program``).
"""

from . import blur, calibrate, defects, dev, loom, noise, program, scene, simulate  # noqa: F401
from . import range as range_  # noqa: F401  (the module of 'blurlib range'; not the builtin)
from ._run import EXIT_BUG, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from .program import build_parser, main

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_INPUT", "EXIT_USAGE", "EXIT_BUG", "EXIT_INTERRUPTED"]
