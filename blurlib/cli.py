"""The ``blurlib`` command line: simulate an approach, measure blur, get looming and a warning.

Six subcommands, each a thin layer over the library (docs/cli.md shows what a user types
and sees)::

    blurlib simulate --lens 25mm --out run/          # render an approach: PNG frames + metadata.csv
    blurlib blur run/frame_000.png run/frame_010.png  # mean blur (px) and valid blocks per image
    blurlib loom run/ --speed 20 --r-min 300          # looming.csv, looming.png, the first warning
    blurlib defects run/ --out defects.png            # the camera's hot/dead pixels, for --defects
    blurlib noise still/                              # the camera's noise, for --noise (JPEG frames)
    blurlib scene my_scene.jpg                        # how the estimator reads your scene at known blurs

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
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import tempfile
import warnings
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from ._version import __version__
from .analysis import coverage
from .analysis.experiment import ApproachConfig, simulate_approach, write_sequence
from .collision.looming import true_looming
from .collision.monitor import LoomingMonitor
from .estimate import (
    PSF_NAMES,
    BlockStatus,
    EstimatorSettings,
    blur_map,
    jpeg_steps,
    measure_noise,
    psf_fit,
)
from .estimate import repair_defects as blurlib_repair
from .estimate.luminance import _image_noise, as_luminance
from .estimate.sensor.defects import DEFECT_THRESHOLD, check_defects, find_defects
from .estimate.sensor.noise import _grey_scale
from .io.atomic import atomic_open
from .io.datasets import load_image_folder, load_video, natural_sort_key, read_image
from .io.images import estimator_input
from .simulate import optics

__all__ = ["main", "build_parser", "EXIT_OK", "EXIT_INPUT", "EXIT_USAGE", "EXIT_BUG", "EXIT_INTERRUPTED",
           "IMAGE_SUFFIXES"]

#: Exit status: success.
EXIT_OK = 0
#: Exit status: an input the library refused (missing file, unreadable image, ...).
EXIT_INPUT = 1
#: Exit status: a command line that argparse refused (unknown option, bad number, ...).
EXIT_USAGE = 2
#: Exit status: an unexpected exception, i.e. a bug (``EX_SOFTWARE`` of sysexits.h).
EXIT_BUG = 70
#: Exit status: interrupted by Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 130
#: File suffixes ``blurlib loom`` reads from a folder when no ``--pattern`` is given.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm")

_PROG = "blurlib"


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line on stderr (exit status 2)."""

    def error(self, message):  # noqa: D401 - argparse's hook
        self.exit(EXIT_USAGE, f"{_PROG}: error: {message} (see '{self.prog} --help')\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keep the examples' line breaks; show the default of every option that has one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.option_strings and action.default not in (None, False, argparse.SUPPRESS)
                and "%(default)" not in text and not action.required):
            text += " (default: %(default)s)"
        return text


# --- argument types: each refuses a bad value with a message naming it ------------------------
def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _noise_level(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a noise std in grey levels (a number >= 0), got {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a noise std in grey levels (a finite number >= 0), got {text!r}")
    return v


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {text!r}")
        return v

    parse.__name__ = f"integer >= {lo}"
    return parse


def _nonnegative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v


def _sigma_list(text: str) -> tuple:
    """Four or more distinct positive blurs (px), comma-separated."""
    expected = "four or more distinct positive blur sigmas in px, comma-separated (e.g. 0.5,1,2,4)"
    try:
        vals = tuple(sorted({float(v) for v in text.split(",")}))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if len(vals) < 4 or not all(v > 0 and math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected {expected} (the rank correlation needs four), got {text!r}")
    return vals


def _amount_radius(text: str) -> tuple:
    """``A,R``: an unsharp mask's amount (>= 0) and radius (px, > 0)."""
    try:
        a, r = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AMOUNT,RADIUS (two numbers), got {text!r}") from None
    if not (a >= 0 and r > 0 and math.isfinite(a) and math.isfinite(r)):
        raise argparse.ArgumentTypeError(f"expected AMOUNT >= 0 and RADIUS > 0, got {text!r}")
    return a, r


def _jpeg_quality(text: str) -> int:
    """A JPEG quality, 1-100."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a JPEG quality, an integer 1-100, got {text!r}") from None
    if not 1 <= v <= 100:
        raise argparse.ArgumentTypeError(f"expected a JPEG quality, an integer 1-100, got {text!r}")
    return v


def _window(text: str):
    """``F`` (a fraction of each side, in (0, 1]) or ``x0,y0,x1,y1`` (a rectangle in px)."""
    expected = "a fraction in (0, 1] of each image side, or x0,y0,x1,y1 in pixels"
    parts = [p.strip() for p in text.split(",")]
    if len(parts) == 1:
        try:
            f = float(parts[0])
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not 0 < f <= 1:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return f
    if len(parts) == 4:
        try:
            x0, y0, x1, y1 = (int(p) for p in parts)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not (0 <= x0 < x1 and 0 <= y0 < y1):
            raise argparse.ArgumentTypeError(
                f"expected a non-empty rectangle x0,y0,x1,y1 with 0 <= x0 < x1 and 0 <= y0 < y1 (px), got {text!r}")
        return (x0, y0, x1, y1)
    raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")


def _psf(text: str) -> str:
    if text not in PSF_NAMES:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(PSF_NAMES)}, got {text!r}")
    return text


# --- the parser ---------------------------------------------------------------------------------
_SIMULATE_EXAMPLES = """\
examples:
  blurlib simulate --lens 25mm --out run25
      the paper's approach (1000 mm to 200 mm in 20 mm steps): 41 VGA frames, the same
      bytes as `make data` writes to data/synthetic/25mm/test1
  blurlib simulate --lens 8mm --out quick --start-mm 1000 --stop-mm 600 --step-mm 40 --focus-settings 5
      a short run (11 frames) with a coarse hand focus

writes DIR/frame_000.png ... (8-bit grey), DIR/metadata.csv (range, focus, true blur per
frame) and DIR/focus_sweep.csv (the hand-focus sweep). Every file is written to a temporary
name and renamed, so an interrupted run leaves no half-written file and a re-run gives the
same bytes (the rendering is seeded).
"""

_BLUR_EXAMPLES = """\
examples:
  blurlib blur run25/frame_000.png run25/frame_020.png
  blurlib blur photos/*.jpg --window 0.8 --csv blur.csv
  blurlib blur frame.png --window 100,80,540,400 --map-png frame_map.png
  blurlib blur run25/frame_015.png run25/frame_025.png run25/frame_035.png --fit-psf

prints one line per image: its mean blur sigma (px) over the valid blocks of the central
window and how many of the window's blocks are valid; an image with no valid block shows
"nan" and the blocks' reasons (NO_EDGE, BEYOND_RANGE, ...). An image that cannot be read is
reported on stderr and the others are still measured (exit status 1).
"""

_LOOM_EXAMPLES = """\
examples:
  blurlib loom run25 --speed 20 --r-min 300 --out loom25
  blurlib loom my_frames --pattern 'img_*.jpg' --speed 5 --r-min 150 --offset-px 1.2
  blurlib loom approach.avi --speed 20 --r-min 400 --out loom_video
  blurlib loom frames.txt --speed 2 --r-min 30

SOURCE is a folder of frames in approach order (natural sort: img_2 before img_10; by
default every .png/.jpg/.jpeg/.tif/.tiff/.bmp/.pgm/.ppm file), a frame list (.txt: one image
path a line; .csv: a "frame" column and optionally "range_mm"; paths relative to the list's
folder) or a video file. Frames go one by one through blurlib.LoomingMonitor: mean blur in
the window, looming L = dr/r (or dr/(r + r_f) with --offset-px), its trailing moving average
(what a robot can run online) and the warning L_ma > speed / r_min. Writes OUT/looming.csv
and OUT/looming.png and prints the first frame where the warning fires. A frame that cannot
be read becomes a NaN row (it costs two looming values) and is counted as skipped. If the
folder holds a metadata.csv with frame and range_mm columns (as `blurlib simulate` writes),
or a .csv list has range_mm, the true range and looming are added.
"""


_DEFECTS_EXAMPLES = """\
examples:
  blurlib defects my_frames --out defects.png
  blurlib defects dark/ --out defects.png          # a few frames with the lens capped
  blurlib loom my_frames --speed 5 --r-min 150 --defects defects.png

finds the pixels that stand out from nearly all their eight neighbours frame after frame
(the scene moves, a defect does not) and writes them as a mask image: 255 at a defective
pixel. --defects MASK on blur and loom repairs each such pixel from its
neighbours before measuring (docs/own-camera.md, "Hot, dead and stuck pixels"). SOURCE is
a folder, a frame list, a video or one image (a dark frame). A frame that cannot be read,
or of another size than the first, is reported and replaced by another.
"""


_NOISE_EXAMPLES = """\
examples:
  blurlib noise still/                              # 5-20 frames of a still scene, tripod
  blurlib loom my_jpeg_frames --speed 5 --r-min 150 --noise 1.3

measures how much each pixel's gradient fluctuates from one frame to the next (the scene
does not move, the noise does) and prints it as a noise std in grey levels. A JPEG frame's
own noise estimate reads far too low (the compression removes the finest noise but leaves
its own errors): pass the measured value as --noise to blur and loom (docs/own-camera.md,
"JPEG frames"). Frames of a moving scene read high, and a warning says so.
"""


_SCENE_EXAMPLES = """\
examples:
  blurlib scene my_scene.jpg                       # a sharp photograph of what the robot will see
  blurlib scene moon cell --psf disc --own-psf     # images bundled with scikit-image
  blurlib scene my_scene.jpg --jpeg 90 --noise-measured --csv patches.csv

prints, per photograph and PSF, what blur_map(texture=True) reads at each known blur (the
share of 64 px patches with an estimate, their median and median relative error against the
truth) and, over the sweep, the per-patch rank correlation of the estimate with the blur:
the stand-in for a focal sweep of that scene, with the targets for a real scene (>= 80 % of
the patch estimates finite, median rho >= 0.9). The photograph's own blur (focus, processing)
is in every reading and makes the small blurs read high: "own floor" is it, read at the
smallest blur (docs/own-camera.md, "Will it read your scene?"). A photograph that cannot be read
is reported and the others are still measured (exit status 1).
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``blurlib`` (subcommands ``simulate``, ``blur``, ``loom``, ``defects``,
    ``noise``, ``scene``)."""

    lenses = getattr(optics, "LENS_PRESETS", optics.PAPER_LENSES)  # every preset the camera knows

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the full traceback of any error (for reporting bugs)")
    bars = common.add_mutually_exclusive_group()
    bars.add_argument("--progress", dest="progress", action="store_true", default=argparse.SUPPRESS,
                      help="always show progress bars on stderr (default: when stderr is a terminal)")
    bars.add_argument("--no-progress", dest="progress", action="store_false", default=argparse.SUPPRESS,
                      help="never show progress bars")

    p = _Parser(prog=_PROG, parents=[common], formatter_class=_Formatter,
                description="Optical blur and visual looming for obstacle avoidance (blurlib).",
                epilog="run 'blurlib COMMAND --help' for a command's options and examples; "
                       "docs/cli.md has a walk-through")
    p.add_argument("--version", action="version", version=f"blurlib {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    s = sub.add_parser("simulate", parents=[common], formatter_class=_Formatter, epilog=_SIMULATE_EXAMPLES,
                       help="render a simulated approach to a checkerboard (PNG frames + metadata.csv)",
                       description="Render the paper's approach with one lens: hand focus at the start "
                                   "range, then one frame per step towards the checkerboard.")
    s.add_argument("--lens", required=True, choices=sorted(lenses), help="lens preset (blurlib.simulate.optics)")
    s.add_argument("--out", required=True, metavar="DIR", help="folder for the frames (created)")
    s.add_argument("--start-mm", type=_positive_float, default=1000.0, metavar="MM",
                   help="first range, where the camera is focused by hand (mm)")
    s.add_argument("--stop-mm", type=_positive_float, default=200.0, metavar="MM", help="closest range (mm)")
    s.add_argument("--step-mm", type=_positive_float, default=20.0, metavar="MM", help="approach step (mm per frame)")
    s.add_argument("--seed", type=_nonnegative_int, default=2026, metavar="N",
                   help="base seed (the run's seed is derived from it, the lens and --test)")
    s.add_argument("--test", type=_positive_int, default=1, metavar="K",
                   help="test number: an independent hand focus and noise draw")
    s.add_argument("--focus-settings", type=_int_at_least(2), default=25, metavar="N",
                   help="focus positions tried by the hand focus")
    s.add_argument("--psf", dest="render_psf", choices=("disc", "gaussian"), default="disc",
                   help="defocus PSF of the simulated lens")
    s.set_defaults(func=_cmd_simulate)

    b = sub.add_parser("blur", parents=[common], formatter_class=_Formatter, epilog=_BLUR_EXAMPLES,
                       help="measure the mean blur (px) of images",
                       description="Measure each image's blur with the re-blur estimator "
                                   "(blurlib.blur_map) and average it over a window.")
    b.add_argument("images", nargs="+", metavar="IMAGE", help="image files (PNG, JPEG, TIFF, ...)")
    _measure_options(b)
    b.add_argument("--csv", metavar="FILE", help="also write a table: one row per image")
    b.add_argument("--fit-psf", action="store_true",
                   help="also say which PSF model fits the images best (blurlib.psf_fit: the model "
                        "whose re-blur levels agree; blurred images tell the models apart best)")
    b.add_argument("--map-png", metavar="FILE",
                   help="also draw the image beside its blur map; with several images, each "
                        "image's name is added: FILE 'map.png' gives map_<image>.png")
    b.set_defaults(func=_cmd_blur)

    lo = sub.add_parser("loom", parents=[common], formatter_class=_Formatter, epilog=_LOOM_EXAMPLES,
                        help="looming and the collision warning of an approach (folder or video)",
                        description="Looming from blur, frame by frame, and the collision warning.")
    lo.add_argument("source", metavar="SOURCE", help="a folder of frames, a frame list (.txt, .csv) or a video file")
    lo.add_argument("--pattern", metavar="GLOB", default=None,
                    help="glob of the frame files in a folder (default: every image file)")
    lo.add_argument("--speed", required=True, type=_positive_float, metavar="MM_PER_FRAME",
                    help="approach speed v (mm per frame)")
    lo.add_argument("--r-min", required=True, type=_positive_float, metavar="MM",
                    help="minimum safe range R_min (mm): the warning fires when L > v / R_min")
    lo.add_argument("--out", default=".", metavar="DIR", help="folder for looming.csv and looming.png")
    lo.add_argument("--ma-window", type=_positive_int, default=15, metavar="FRAMES",
                    help="trailing moving-average window (frames)")
    lo.add_argument("--offset-px", type=_finite_float, default=0.0, metavar="PX",
                    help="finite-focus correction r_f (px): L = dr / (r + r_f); 0 is the paper's dr/r")
    _measure_options(lo)
    lo.set_defaults(func=_cmd_loom)

    d = sub.add_parser("defects", parents=[common], formatter_class=_Formatter, epilog=_DEFECTS_EXAMPLES,
                       help="find the camera's hot, dead and stuck pixels (a mask for --defects)",
                       description="Find the pixels that stand out from their neighbours in most "
                                   "frames (blurlib.find_defects) and write them as a mask image.")
    d.add_argument("source", metavar="SOURCE",
                   help="a folder of frames, a frame list (.txt, .csv), a video file or one image: frames "
                        "in which the scene moves, or dark frames (lens capped)")
    d.add_argument("--pattern", metavar="GLOB", default=None,
                   help="glob of the frame files in a folder (default: every image file)")
    d.add_argument("--out", required=True, metavar="FILE",
                   help="the mask image to write (PNG: 255 at a defective pixel, 0 elsewhere)")
    d.add_argument("--max-frames", type=_positive_int, default=50, metavar="N",
                   help="use at most N frames, evenly spaced over SOURCE")
    d.add_argument("--threshold", type=_positive_float, default=None, metavar="K",
                   help="defect threshold in local robust standard deviations (default 6, "
                        "blurlib.estimate.sensor.defects.DEFECT_THRESHOLD)")
    d.set_defaults(func=_cmd_defects)

    nz = sub.add_parser("noise", parents=[common], formatter_class=_Formatter, epilog=_NOISE_EXAMPLES,
                        help="measure the camera's noise from still frames (for --noise on JPEG frames)",
                        description="Measure the camera's noise std (grey levels) from frames of a still "
                                    "scene (blurlib.measure_noise), compression included.")
    nz.add_argument("source", metavar="SOURCE",
                    help="a folder of frames, a frame list (.txt, .csv) or a video file: two or more frames "
                         "of a scene that does not move, at one exposure (a tripod)")
    nz.add_argument("--pattern", metavar="GLOB", default=None,
                    help="glob of the frame files in a folder (default: every image file)")
    nz.add_argument("--max-frames", type=_positive_int, default=20, metavar="N",
                    help="use at most N frames, evenly spaced over SOURCE")
    nz.set_defaults(func=_cmd_noise)

    sc = sub.add_parser("scene", parents=[common], formatter_class=_Formatter, epilog=_SCENE_EXAMPLES,
                        help="how the estimator reads your scene: a sharp photograph of it rendered at known blurs",
                        description="Render a sharp photograph of a scene through the paper's 25 mm camera at a "
                                    "sweep of known blurs and measure each render (blurlib.analysis.coverage.texture_rows): "
                                    "coverage, error and per-patch rank correlation, against the targets for a "
                                    "real scene.")
    sc.add_argument("photos", nargs="+", metavar="PHOTO",
                    help="a sharp photograph of the scene (an image file: grey or colour, 8 or 16 bit, or "
                         "floats in [0, 1]; 16-bit values below 1024/4096/16384 are read as 10/12/14-bit data, "
                         "with a warning), or an image bundled with scikit-image (moon, cell, brick, ...)")
    sc.add_argument("--sigmas", type=_sigma_list, default=(0.5, 1.0, 1.5, 2.0, 3.0, 4.0), metavar="LIST",
                    help="the blurs to render (moment-matched sigma, px)")
    sc.add_argument("--psf", choices=("gaussian", "disc", "both"), default="both",
                    help="the PSF the renders are blurred by (a disc is a real lens' defocus)")
    sc.add_argument("--own-psf", action="store_true",
                    help="measure the disc renders with psf='disc' (default: the estimator's Gaussian model)")
    sc.add_argument("--lines", action="store_true", help="also use the line model (blur_map(lines=True))")
    sc.add_argument("--edges-only", action="store_true",
                    help="without the texture model (blur_map's default; the texture model is on here)")
    sc.add_argument("--jpeg", type=_jpeg_quality, default=None, metavar="Q",
                    help="store each render as a JPEG of quality Q first, as a phone does")
    sc.add_argument("--noise-measured", action="store_true",
                    help="measure each render with noise= as blurlib.measure_noise reads it from still frames "
                         "(what to do with JPEG frames)")
    sc.add_argument("--sharpen", type=_amount_radius, default=None, metavar="A,R",
                    help="sharpen each render first (unsharp mask of amount A, radius R px), as a phone does")
    sc.add_argument("--max-side", type=_int_at_least(128), default=1024, metavar="PX",
                    help="use at most PX pixels of each side of the photograph, the centre (two of them "
                         "make one camera pixel)")
    sc.add_argument("--seed", type=_nonnegative_int, default=0, metavar="N", help="seed of the sensor noise")
    sc.add_argument("--csv", metavar="FILE", default=None,
                    help="write every patch estimate (texture, psf, sigma, truth, patch, est, structured)")
    sc.set_defaults(func=_cmd_scene)
    return p


def _measure_options(parser) -> None:
    parser.add_argument("--window", type=_window, default=0.5, metavar="F",
                        help="averaging window: a fraction of each side, centred (the paper's central "
                             "rectangle), or x0,y0,x1,y1 in px")
    parser.add_argument("--psf", type=_psf, default=None, metavar="MODEL",
                        help=f"PSF model the estimator inverts: {', '.join(PSF_NAMES)} (default: "
                             f"{EstimatorSettings().psf}); docs/own-camera.md says which to pick")
    parser.add_argument("--lines", action="store_true",
                        help="also measure bars, thin lines and gratings (the line model, off by default: "
                             "docs/lines_and_texture.md says when it misleads)")
    parser.add_argument("--texture", action="store_true",
                        help="also read dense texture no edge model fits (the texture model; about 1.6-2.2x "
                             "slower; docs/lines_and_texture.md)")
    parser.add_argument("--noise", type=_noise_level, default=None, metavar="DN",
                        help="the camera's noise std in grey levels, instead of each frame's own estimate: "
                             "give it for JPEG frames ('blurlib noise' measures it; docs/own-camera.md)")
    parser.add_argument("--defects", metavar="MASK", default=None,
                        help="the camera's defective pixels (a mask image as 'blurlib defects' writes it: "
                             "nonzero is defective, or above half the grey scale in a lossy copy): each "
                             "is repaired from its neighbours first")


# --- running a command ------------------------------------------------------------------------
def _say(msg: str) -> None:
    print(f"{_PROG}: {msg}", file=sys.stderr, flush=True)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    _say(f"warning: {text}")


def main(argv=None) -> int:
    """Run the command line; returns the exit status (0 on success).

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        0 success, 1 an input the library refused, 2 a bad command line, 70 a bug (an
        unexpected exception), 130 interrupted. See the module docstring.
    """
    args_list = sys.argv[1:] if argv is None else list(argv)
    try:
        args = build_parser().parse_args(args_list)
    except SystemExit as exc:  # --help, --version, a usage error: argparse has printed
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    args.debug = debug = bool(getattr(args, "debug", False))
    if getattr(args, "progress", None) is None:
        args.progress = sys.stderr.isatty()
    restore = lambda: None  # noqa: E731
    old = warnings.showwarning
    try:
        if not args.debug:
            restore = _quiet_opencv()
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            return int(args.func(args))
    except KeyboardInterrupt:
        if debug:
            raise
        _say("interrupted")
        return EXIT_INTERRUPTED
    except (TypeError, ValueError, OSError) as exc:
        if debug:
            raise
        _say(f"error: {_one_line(exc)}")
        return EXIT_INPUT
    except Exception as exc:  # a bug: say so, in one line, and how to see more
        if debug:
            raise
        _say(f"internal error: {type(exc).__name__}: {_one_line(exc)} "
             "(this is a bug in blurlib: re-run with --debug for the traceback and report it)")
        return EXIT_BUG
    finally:
        warnings.showwarning = old
        restore()


def _quiet_opencv():
    """Silence OpenCV's and FFmpeg's own log lines: blurlib's error names the file and the problem.

    FFmpeg reads ``OPENCV_FFMPEG_LOGLEVEL`` when OpenCV opens the first video (-8 is
    ``AV_LOG_QUIET``); a value the user set is kept. ``--debug`` leaves both logs alone.
    Returns a function that restores both (for callers of :func:`main` in a running program).
    """
    had_env = "OPENCV_FFMPEG_LOGLEVEL" in os.environ
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    try:
        from cv2.utils import logging as cvlog

        level = cvlog.getLogLevel()
        cvlog.setLogLevel(cvlog.LOG_LEVEL_SILENT)
    except (ImportError, AttributeError):  # an OpenCV build without the logging module
        cvlog = None

    def restore():
        if cvlog is not None:
            cvlog.setLogLevel(level)
        if not had_env:
            os.environ.pop("OPENCV_FFMPEG_LOGLEVEL", None)

    return restore


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.strerror}: {exc.filename!r}"
    return " ".join(text.split()) or type(exc).__name__


# --- writing files atomically -----------------------------------------------------------------
def _replace_into(src: Path, dst: Path) -> None:
    """Move ``src`` onto ``dst`` in one rename (same filesystem), readable like a normal file."""
    os.chmod(src, 0o644)
    os.replace(src, dst)


def _atomic_write(path, write, mode: str = "wb") -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it onto ``path``.

    A reader (or a re-run after an interruption) never sees a half-written ``path``: it is
    either the old file, absent, or the complete new one (:func:`blurlib.io.atomic.atomic_open`).
    """

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, mode, **({"newline": ""} if "b" not in mode else {})) as fh:
        write(fh)
    return path


# --- simulate -----------------------------------------------------------------------------------
def _written_files(folder: Path):
    """The files write_sequence produced in ``folder`` (it may build a folder of its own there)."""
    return [q for q in folder.iterdir() if q.is_file()]


def _cmd_simulate(args) -> int:
    config = ApproachConfig(start_mm=args.start_mm, step_mm=args.step_mm, stop_mm=args.stop_mm,
                            lenses=(args.lens,), tests=args.test, focus_settings=args.focus_settings,
                            psf=args.render_psf, seed=args.seed)
    out = Path(args.out).expanduser()
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {str(out)!r}")
    n = len(config.ranges_mm)
    frames, info = simulate_approach(config, args.lens, args.test, progress=args.progress)
    out.mkdir(parents=True, exist_ok=True)
    # render into a temporary folder beside DIR, then rename each file into DIR (metadata last)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
        write_sequence(frames, info, tmp)
        # frames first, then the tables, then any completeness marker (a dot file) last
        order = {"focus_sweep.csv": 1, "metadata.csv": 2}
        names = sorted((q.name for q in _written_files(Path(tmp))),
                       key=lambda x: (x.startswith("."), order.get(x, 0), x))
        for name in names:
            _replace_into(Path(tmp) / name, out / name)
    fresh = {f"frame_{i:03d}.png" for i in range(n)}
    stale = sorted(q for q in out.glob("frame_*.png") if q.name not in fresh)
    for q in stale:  # frames of an earlier, longer run: they would not match metadata.csv
        q.unlink()
    print(f"{args.lens} lens, hand focus {info['focus_mm']:.1f} mm (seed {info['seed']}): "
          f"{n} frames from {config.ranges_mm[0]:g} mm to {config.ranges_mm[-1]:g} mm "
          f"in {config.step_mm:g} mm steps")
    print(f"wrote {out}/frame_000.png .. frame_{n - 1:03d}.png, metadata.csv, focus_sweep.csv"
          + (f" (removed {len(stale)} stale frames)" if stale else ""))
    return EXIT_OK


# --- blur ---------------------------------------------------------------------------------------
def _settings(args) -> dict:
    """The estimator's keyword arguments from the measuring options (only those given)."""
    settings = {} if args.psf is None else {"psf": args.psf}
    for name in ("lines", "texture"):
        if getattr(args, name, False):
            settings[name] = True
    if getattr(args, "defects", None) is not None:
        settings["defects"] = _read_defects(Path(args.defects).expanduser())
    if getattr(args, "noise", None) is not None:
        settings["noise"] = args.noise
    return settings


def _read_defects(path: Path):
    """A defect mask written by ``blurlib defects``, or any mask image: with two grey levels
    at most (0/1, 0/255, any bit depth) nonzero is defective, with more (a lossy copy's
    ringing) above half the grey scale; an alpha channel is ignored."""

    if not path.is_file():
        raise FileNotFoundError(f"--defects file not found: {str(path)!r} (write one with 'blurlib defects')")
    try:
        mask = np.asarray(read_image(path))
    except (TypeError, ValueError, OSError) as exc:
        raise type(exc)(f"--defects: {exc}") from None
    if mask.ndim == 3:
        mask = mask[..., :3].max(axis=2)  # an alpha channel says nothing about the pixels
    if np.unique(mask).size <= 2:
        out = mask > 0
    else:  # a mask saved lossy (JPEG) rings around its pixels
        out = mask > ((np.iinfo(mask.dtype).max // 2) if mask.dtype.kind in "ui" else 0.5)
    try:
        return check_defects(out)
    except ValueError as exc:
        raise ValueError(f"--defects {str(path)!r}: {exc}") from None


def _reasons(bm, window) -> str:
    m = bm.block_mask(window)
    codes, counts = np.unique(bm.status[m], return_counts=True)
    return ", ".join(f"{BlockStatus(int(c)).name}: {int(k)}" for c, k in zip(codes, counts))


#: ``blur`` suggests ``--texture`` when, in an image's window, more than this share of the
#: blocks with structure (not ``NO_EDGE``) are ones only the texture model could read.
TEXTURE_HINT_SHARE = 0.5


def _texture_share(bm, window) -> float:
    """Share of the window's blocks with structure that are AMBIGUOUS or TOO_FINE."""

    st = bm.status[bm.block_mask(window)]
    structured = st != BlockStatus.NO_EDGE
    if not structured.any():
        return 0.0
    dense = np.isin(st, (BlockStatus.AMBIGUOUS, BlockStatus.TOO_FINE))
    return float(dense.sum() / structured.sum())


def _map_png_path(template: str, image: Path, several: bool) -> Path:
    t = Path(template).expanduser()
    if not several:
        return t
    return t.with_name(f"{t.stem}_{image.stem}{t.suffix or '.png'}")


def _cmd_blur(args) -> int:
    paths = [Path(p).expanduser() for p in args.images]
    _check_csv(args.csv)
    if args.map_png is not None and not Path(args.map_png).suffix:
        raise ValueError(f"--map-png must be a file name with an image suffix such as .png, got {args.map_png!r}")
    settings = _settings(args)
    rows, failed, readable, dense = [], 0, [], 0
    width = max(len(str(p)) for p in paths)
    it = paths
    if args.progress and len(paths) > 1:

        it = tqdm(paths, desc="blur", unit="image", leave=False, file=sys.stderr)
    for p in it:
        try:
            image = read_image(p)
            if "defects" in settings and settings["defects"].shape != image.shape[:2]:
                raise ValueError(f"--defects mask {args.defects!r} is {settings['defects'].shape[0]} x "
                                 f"{settings['defects'].shape[1]} px, but {str(p)!r} is {image.shape[0]} x "
                                 f"{image.shape[1]} px: find the defects on this camera's frames")
            bm = blur_map(image, **settings)
            st = bm.stats(args.window)
        except (TypeError, ValueError, OSError) as exc:
            if args.debug:
                raise
            _say(f"error: {_one_line(exc)}")
            failed += 1
            rows.append({"image": str(p), "blur_mean_px": math.nan, "blur_std_px": math.nan,
                         "blur_median_px": math.nan, "n_valid_blocks": 0, "n_window_blocks": 0,
                         "reason": _one_line(exc)})
            continue
        if args.fit_psf:  # the PSF is fitted on what was measured: the repaired image
            d = settings.get("defects")
            readable.append(image if d is None else blurlib_repair(image, d))
        if not settings.get("texture", False) and _texture_share(bm, args.window) > TEXTURE_HINT_SHARE:
            dense += 1
        reason = "" if st.n_valid else f"no valid block ({_reasons(bm, args.window)})"
        rows.append({"image": str(p), "blur_mean_px": st.mean, "blur_std_px": st.std,
                     "blur_median_px": st.median, "n_valid_blocks": st.n_valid,
                     "n_window_blocks": st.n_blocks, "reason": reason})
        line = f"{str(p):<{width}}  {st.mean:7.3f} px  {st.n_valid:4d}/{st.n_blocks} valid blocks"
        print(line + (f"  {reason}" if reason else ""), flush=True)
        if args.map_png is not None:
            dst = _map_png_path(args.map_png, p, len(paths) > 1)
            _draw_blur_map(image, bm, args.window, dst)
    if dense:
        _say(f"hint: in {dense} of {len(paths)} image{'s' if len(paths) != 1 else ''} most blocks with "
             "structure are AMBIGUOUS or TOO_FINE (fine texture, thin lines, junctions), which the edge "
             "models do not read: try --texture (docs/lines_and_texture.md, 'The texture model')")
    if args.fit_psf and readable:

        fit = psf_fit(readable, models=PSF_NAMES)
        print(f"PSF models on {len(readable)} image{'s' if len(readable) != 1 else ''} "
              "(misfit: how much the re-blur levels disagree; the smaller fits better):")
        print(fit.table())
    if args.csv is not None:

        table = pd.DataFrame(rows)
        _atomic_write(Path(args.csv).expanduser(),
                      lambda fh: table.to_csv(fh, index=False, float_format="%.6g"), mode="w")
    if failed:
        if len(paths) > 1:
            _say(f"error: {failed} of {len(paths)} images could not be measured")
        return EXIT_INPUT
    return EXIT_OK


def _draw_blur_map(image, bm, window, path: Path) -> None:
    import matplotlib  # lazily: only when a drawing is asked for (heavy, and the only GUI-capable import)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import plotting

    plotting.use_style()
    fig, _ = plotting.fig02_blur_map(image, bm, window=window)
    try:
        _atomic_write(path, lambda fh: fig.savefig(fh, dpi=plotting.DPI, format=path.suffix.lstrip(".") or "png"))
    finally:
        plt.close(fig)


# --- loom ---------------------------------------------------------------------------------------
def _folder_frames(folder: Path, pattern):
    """The frame files of ``folder`` in natural order (every image file, or those matching)."""

    if pattern is not None:
        return list(load_image_folder(folder, pattern).paths)
    files = sorted((q for q in folder.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES),
                   key=lambda q: natural_sort_key(q.name))
    if not files:
        n = sum(1 for _ in folder.iterdir())
        raise FileNotFoundError(
            f"no image files in folder {str(folder)!r} (it holds {n} entries; looked for "
            f"{', '.join(IMAGE_SUFFIXES)}; choose files with --pattern)")
    return files


def _known_ranges(folder: Path, files) -> "list[float] | None":
    """Ranges (mm) of ``files`` from ``folder/metadata.csv`` (frame, range_mm), if it covers them."""
    meta = folder / "metadata.csv"
    if not meta.is_file():
        return None
    try:
        with open(meta, newline="") as fh:
            table = {row["frame"]: float(row["range_mm"]) for row in csv.DictReader(fh)}
    except (KeyError, ValueError, TypeError, OSError, csv.Error):
        return None
    if not all(f.name in table for f in files):
        return None
    return [table[f.name] for f in files]


#: Suffixes of a frame list (one frame a line, or a CSV table with a frame column).
LIST_SUFFIXES = (".txt", ".csv", ".lst")
_FRAME_COLUMNS = ("frame", "file", "path", "image")


def _listed_frames(path: Path):
    """Frames (and ranges, mm, when given) of a frame list, in its order.

    A ``.txt``/``.lst`` file holds one image path a line (blank lines and ``#`` comments are
    skipped); a ``.csv`` file has a column ``frame`` (or ``file``, ``path``, ``image``) and
    optionally ``range_mm``, as ``blurlib simulate`` writes ``metadata.csv``. Relative paths
    are relative to the list's folder.
    """
    base = path.parent
    ranges = None
    with open(path, newline="") as fh:
        if path.suffix.lower() == ".csv":
            reader = csv.DictReader(fh)
            cols = reader.fieldnames or []
            col = next((c for c in _FRAME_COLUMNS if c in cols), None)
            if col is None:
                raise ValueError(f"frame list {str(path)!r} needs a column named one of "
                                 f"{', '.join(_FRAME_COLUMNS)}, got columns {cols}")
            rows = list(reader)
            names = [r[col].strip() for r in rows]
            if "range_mm" in cols:
                try:
                    ranges = [float(r["range_mm"]) for r in rows]
                except (TypeError, ValueError):
                    raise ValueError(f"frame list {str(path)!r}: column range_mm must hold a number "
                                     "(mm) on every row") from None
        else:
            names = [ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    if not names:
        raise ValueError(f"frame list {str(path)!r} lists no frame")
    files = [q if q.is_absolute() else base / q for q in (Path(n).expanduser() for n in names)]
    if not any(f.is_file() for f in files):
        raise FileNotFoundError(f"none of the {len(files)} files listed in {str(path)!r} exists "
                                f"(relative paths are relative to {str(base)!r}), e.g. {str(files[0])!r}")
    return files, ranges


def _source_frames(src: Path, pattern):
    """``(frames, labels, ranges, video)`` of a SOURCE: a folder, a frame list or a video.

    ``frames`` are file paths (each read where it is used, so an unreadable one costs only
    itself) or a video's lazy frames; ``ranges`` (mm) where the folder's metadata.csv or the
    list gives them, else None; ``video`` the :class:`blurlib.VideoFrames`, or None.
    """
    if not src.exists():
        raise FileNotFoundError(f"SOURCE not found: {str(src)!r} (expected a folder of frames, a frame list "
                                "or a video file)")
    if src.is_dir():
        files = _folder_frames(src, pattern)
        return files, [f.name for f in files], _known_ranges(src, files), None
    if src.suffix.lower() in LIST_SUFFIXES:
        if pattern is not None:
            raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is a frame list")
        files, ranges = _listed_frames(src)
        return files, [f.name for f in files], ranges, None
    if pattern is not None:
        raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is a file (a video)")

    video = load_video(src)
    return video.frames, [f"{src.name}#{i}" for i in range(len(video.frames))], None, video


def _check_defects_shape(mask, frames, video, name) -> None:
    """A --defects mask of another shape than the frames fails once, not as a NaN per frame."""

    for i in range(min(len(frames), 5)):  # the first readable frame decides
        try:
            f = frames[i] if video is not None else read_image(frames[i])
        except (TypeError, ValueError, OSError):
            continue
        if tuple(f.shape[:2]) != tuple(mask.shape):
            raise ValueError(f"--defects mask {name!r} is {mask.shape[0]} x {mask.shape[1]} px, but the "
                             f"frames are {f.shape[0]} x {f.shape[1]} px: find the defects on this camera's "
                             "frames ('blurlib defects')")
        return


def _cmd_loom(args) -> int:
    src = Path(args.source).expanduser()
    frames, labels, ranges, video = _source_frames(src, args.pattern)
    n = len(frames)
    kwargs = _settings(args)
    if "defects" in kwargs and n:
        _check_defects_shape(kwargs["defects"], frames, video, args.defects)
    # min_valid_blocks and max_beyond_fraction as in experiment.looming_table, so the numbers
    # are those of the offline pipeline (sequence_blur + looming_table with a trailing average)
    monitor = LoomingMonitor(args.speed, args.r_min, ma_window=args.ma_window, offset=args.offset_px,
                             window=args.window, min_valid_blocks=3, max_beyond_fraction=0.5,
                             on_error="nan", history=0, **kwargs)
    rows = []
    it = range(n)
    if args.progress:

        it = tqdm(it, desc="loom", unit="frame", leave=False, file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # skipped frames are listed below
        for i in it:
            if video is None:
                state = monitor.update(frames[i])
            else:
                try:
                    frame = frames[i]
                except (ValueError, OSError) as exc:
                    state = monitor.update_cue(math.nan, reason=f"cannot decode frame {i}: {_one_line(exc)}")
                else:
                    state = monitor.update(frame)
            rows.append({
                "frame": i, "file": labels[i], "blur_mean": state.blur,
                "n_valid_blocks": state.n_valid_blocks, "n_window_blocks": state.n_window_blocks,
                "n_beyond_range": state.n_beyond_range, "blur_valid": state.blur_valid,
                "looming_raw": state.looming_raw, "looming_ma": state.looming,
                "warning": bool(state.warning), "time_to_contact": state.time_to_contact,
                "reason": state.reason,
            })
    table = pd.DataFrame(rows)
    if ranges is not None:
        try:
            truth = true_looming(np.asarray(ranges, float))
        except ValueError:  # not a monotone approach: give the ranges, not a looming
            truth = np.full(n, np.nan)
        table.insert(2, "range_mm", ranges)
        table["looming_true"] = truth
    out = Path(args.out).expanduser()
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {str(out)!r}")
    csv_path = _atomic_write(out / "looming.csv",
                             lambda fh: table.to_csv(fh, index=False, float_format="%.9g"), mode="w")
    png_path = out / "looming.png"
    _draw_looming(table, monitor.threshold, f"{src.name}: v = {args.speed:g} mm/frame, "
                                             f"R_min = {args.r_min:g} mm", png_path)
    # unreadable: no image to measure (no block at all), as opposed to an image without a valid blur
    skipped = table.index[table["blur_mean"].isna() & (table["n_window_blocks"] <= 0)].tolist()
    no_blur = int((~table["blur_valid"]).sum()) - len(skipped)
    print(f"{n} frame{'s' if n != 1 else ''} from {src}; threshold v / R_min = {args.speed:g} / {args.r_min:g} = "
          f"{monitor.threshold:.4g} per frame")
    fired = table.index[table["warning"]].tolist()
    if fired:
        k = fired[0]
        where = f", true range {table.loc[k, 'range_mm']:g} mm" if ranges is not None else ""
        print(f"warning first fires at frame {k} ({labels[k]}{where}): looming_ma "
              f"{table.loc[k, 'looming_ma']:.4g} > {monitor.threshold:.4g}")
    else:
        ma = table["looming_ma"].to_numpy(float)
        top = f"largest looming_ma {np.nanmax(ma):.4g}" if np.isfinite(ma).any() else "no looming value"
        print(f"warning never fires ({top}, threshold {monitor.threshold:.4g})")
    if skipped:
        first = table.loc[skipped[0], "reason"]
        print(f"skipped {len(skipped)} unreadable frame{'s' if len(skipped) != 1 else ''} (NaN rows): "
              f"{', '.join(labels[k] for k in skipped[:5])}{' ...' if len(skipped) > 5 else ''}; first: {first}")
    else:
        print("skipped 0 frames")
    if no_blur > 0:
        print(f"{no_blur} frame{'s' if no_blur != 1 else ''} read but without a valid blur "
              "(too few valid blocks or most edges beyond range): NaN looming there")
    print(f"wrote {csv_path} and {png_path}")
    return EXIT_OK


def _pick_frames(frames, labels, video, max_frames: int, source, min_side: int = 3):
    """Up to ``max_frames`` readable frames of one shape, evenly spaced over ``frames``; an
    unreadable one (or one of another size, or smaller than ``min_side``) is reported and
    replaced by the next frame not yet used. Returns ``(used arrays, skipped indices)``."""

    n = len(frames)
    picks = np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int)).tolist()
    order = picks + [i for i in range(n) if i not in set(picks)]
    used, skipped, shape = [], [], None
    for i in order:
        if len(used) == max_frames:
            break
        try:
            f = frames[i] if video is not None else read_image(frames[i])
        except (TypeError, ValueError, OSError) as exc:
            _say(f"warning: frame {labels[i]} left out: {_one_line(exc)}")
            skipped.append(i)
            continue
        if min(f.shape[:2]) < min_side:
            _say(f"warning: frame {labels[i]} left out: {f.shape[0]} x {f.shape[1]} px, smaller than "
                 f"{min_side} x {min_side}")
            skipped.append(i)
            continue
        if shape is None:
            shape = (f.shape, f.dtype)
        elif (f.shape, f.dtype) != shape:
            _say(f"warning: frame {labels[i]} left out: {_frame_kind(f.shape, f.dtype)}, the first frame is "
                 f"{_frame_kind(*shape)}")
            skipped.append(i)
            continue
        used.append(f)
    if not used:
        raise ValueError(f"no frame of SOURCE {source!r} could be used ({len(skipped)} tried, each left out above)")
    return used, skipped


def _frame_kind(shape, dtype) -> str:
    chans = f", {shape[2]} channels" if len(shape) == 3 else ", grey"
    return f"{shape[0]} x {shape[1]} px{chans}, {dtype}"


# --- noise --------------------------------------------------------------------------------------
#: Video codecs that code every frame alone (what ``blurlib noise`` can read the noise of).
_INTRA_CODECS = ("MJPG", "MJPEG", "FFV1", "HFYU", "PNG", "MPNG", "RAW", "I420", "IYUV", "YUY2", "Y800", "GREY",
                 "RGBA", "DIB", "TIFF")


def _cmd_noise(args) -> int:
    src = Path(args.source).expanduser()
    if src.is_file() and src.suffix.lower() in IMAGE_SUFFIXES:
        raise ValueError(f"SOURCE {args.source!r} is one image: the noise is measured from two or more frames of "
                         "a still scene (a folder, a frame list or a video)")
    frames, labels, _, video = _source_frames(src, args.pattern)
    if len(frames) < 2:
        raise ValueError(f"SOURCE {args.source!r} holds {len(frames)} frame{'s' if len(frames) != 1 else ''}: "
                         "the noise is measured from two or more frames of a still scene")
    fourcc = str(getattr(video.frames, "fourcc", "") or "") if video is not None else ""
    if video is not None and fourcc.upper() not in _INTRA_CODECS:
        _say(f"warning: the video's codec ({fourcc or 'unknown'}) may predict frames from the last one and "
             "copy unchanged blocks, and the noise then reads low: use still images or an intra-frame codec "
             "(MJPG, FFV1)")
    used, skipped = _pick_frames(frames, labels, video, args.max_frames, args.source, min_side=11)
    if len(used) < 2:
        raise ValueError(f"only {len(used)} frame of SOURCE {args.source!r} could be read ({len(skipped)} left "
                         "out): the noise is measured from two or more frames of a still scene")
    sigma = measure_noise(used)
    if not math.isfinite(sigma):
        raise ValueError(f"the noise of SOURCE {args.source!r} could not be measured (the warning above says why)")
    if sigma == 0:
        raise ValueError(f"the frames of SOURCE {args.source!r} are identical: copies of one frame, not a camera's "
                         "successive frames; no noise measured")
    own = []
    for f in used:  # the estimate blur and loom make of each frame (_prepare's), in grey levels
        img = estimator_input(f)
        lum, clipped = as_luminance(img)
        own.append(_image_noise(img, lum, clipped, check_jpeg=False) * _grey_scale(f, img))
    steps = jpeg_steps(used[0])
    print(f"noise std {sigma:.2f} grey levels, frame to frame at the 1 px gradient scale, from {len(used)} frames "
          f"of {args.source}" + (f" ({len(skipped)} left out)" if skipped else ""))
    print(f"each frame's own estimate (what blur and loom use without --noise): {float(np.median(own)):.2f} "
          "grey levels (median)")
    if steps:
        low = steps.get((0, 1), steps.get((1, 0), max(steps.values())))
        print(f"the frames are JPEG (quantiser step {low} at the lowest frequency), whose own estimate reads "
              f"too low: pass --noise {sigma:.2f} to blur and loom (docs/own-camera.md, 'JPEG frames')")
    else:
        print(f"pass --noise {sigma:.2f} to blur and loom to use it (needed for JPEG frames; for others the "
              "frame's own estimate serves)")
    return EXIT_OK


# --- scene --------------------------------------------------------------------------------------
def _check_csv(value) -> None:
    """Refuse a ``--csv`` that cannot be a file before any work is done."""
    if value is not None and Path(value).expanduser().is_dir():
        raise ValueError(f"--csv {value!r} is a folder: give a file name, such as {str(Path(value) / 'out.csv')!r}")


def _cmd_scene(args) -> int:
    _check_csv(args.csv)
    for photo in args.photos:
        if photo in coverage.BUNDLED_TEXTURES and Path(photo).exists():
            _say(f"warning: {photo!r} is the name of an image bundled with scikit-image, which is what is "
                 f"measured; for the file of that name write './{photo}'")
    psfs = ("gaussian", "disc") if args.psf == "both" else (args.psf,)
    setting = ("lines=True, " if args.lines else "") + ("texture=False" if args.edges_only else "texture=True")
    tables, failed = [], 0
    it = args.photos
    if args.progress and len(args.photos) > 1:

        it = tqdm(args.photos, desc="scene", unit="photo", leave=False, file=sys.stderr)
    for photo in it:
        try:
            tex = coverage.load_texture(photo, max_side=args.max_side)
            with warnings.catch_warnings():  # its bit depth is said once, above
                warnings.filterwarnings("ignore", message=r"image .* is 16-bit with values up to")
                df = coverage.texture_rows((photo,), args.sigmas, psfs, seed=args.seed, lines=args.lines,
                                           texture=not args.edges_only, own_psf=args.own_psf, jpeg=args.jpeg,
                                           measured_noise=args.noise_measured, sharpen=args.sharpen,
                                           max_side=args.max_side)
        except (TypeError, ValueError, OSError) as exc:
            if args.debug:
                raise
            _say(f"error: {photo}: {_one_line(exc)}")
            failed += 1
            continue
        tables.append(df)
        by_sigma, by_scene = coverage.scene_summary(df)
        n = int(df["patch"].max()) + 1
        side = int(coverage.PATCH * coverage.TEXELS_PER_PX)
        used = (tex.shape[1] // side * side, tex.shape[0] // side * side)
        print(f"{photo}: {used[0]} x {used[1]} px used (of {tex.shape[1]} x {tex.shape[0]}), "
              f"{n} patch{'es' if n != 1 else ''} of {coverage.PATCH} camera px ({side} px of the photograph); "
              f"blur_map({setting}"
              + (", psf='disc' on the disc renders" if args.own_psf and "disc" in psfs else "") + ")"
              + (f"; JPEG quality {args.jpeg}" if args.jpeg is not None else "")
              + ("; noise= measured" if args.noise_measured else "")
              + (f"; sharpened {args.sharpen[0]:g},{args.sharpen[1]:g}" if args.sharpen else ""))
        print(f"  {'psf':>8} {'sigma':>5} {'truth':>5} | {'finite':>6} {'median':>6} {'err':>6}")
        for _, r in by_sigma.iterrows():
            fin = "   nan" if not math.isfinite(r.finite) else f"{100 * r.finite:5.1f}%"
            err = "   nan" if not math.isfinite(r.err) else f"{100 * r.err:5.1f}%"
            print(f"  {r.psf:>8} {r.sigma:5.2f} {r.truth:5.2f} | {fin:>6} {r.median_est:6.2f} {err:>6}")
        for _, r in by_scene.iterrows():
            rho = (f"median {r.rho_median:.2f}, min {r.rho_min:.2f} over {r.n_patches} patches"
                   if r.n_patches else "no patch finite at 4 or more blurs")
            floor = f"{r.floor_px:.2f} px" if math.isfinite(r.floor_px) else "unknown"
            verdict = "meets" if r.meets else "misses"
            n_st = int(df[(df["psf"] == r.psf) & (df["sigma"] == df["sigma"].min())]["structured"].sum())
            where = (f"{100 * r.finite_structured:.0f} % on the {n_st} patches with a contrast above 4 grey levels"
                     if math.isfinite(r.finite_structured) else "no patch has a contrast above 4 grey levels")
            print(f"  {r.psf}: {100 * r.finite:.0f} % of the patch estimates finite ({where}), own floor {floor}; "
                  f"rank correlation with the blur {rho}\n"
                  f"    -> {verdict} the targets for a real scene (>= {100 * coverage.SCENE_FINITE:.0f} % "
                  f"finite, median rho >= {coverage.SCENE_RHO})")
    if args.csv is not None and tables:
        table = pd.concat(tables, ignore_index=True)
        _atomic_write(Path(args.csv).expanduser(),
                      lambda fh: table.to_csv(fh, index=False, float_format="%.6g"), mode="w")
    if failed:
        if len(args.photos) > 1:
            _say(f"error: {failed} of {len(args.photos)} photographs could not be measured")
        return EXIT_INPUT
    return EXIT_OK


# --- defects ------------------------------------------------------------------------------------
def _cmd_defects(args) -> int:
    out = Path(args.out).expanduser()
    if out.suffix.lower() not in (".png", ".tif", ".tiff", ".bmp", ".pgm"):
        raise ValueError(f"--out must be a lossless image file (.png, .tif, .bmp, .pgm), got {args.out!r}")
    src = Path(args.source).expanduser()
    if src.is_file() and src.suffix.lower() in IMAGE_SUFFIXES:  # one image: a dark frame
        if args.pattern is not None:
            raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is an image")
        frames, labels, video = [src], [src.name], None
    else:
        frames, labels, _, video = _source_frames(src, args.pattern)
        if video is None:  # the mask must not become a frame of SOURCE (here, or in a later run)
            frames, labels = zip(*[(f, lab) for f, lab in zip(frames, labels)
                                   if Path(f).resolve() != out.resolve()]) if frames else ([], [])
            frames, labels = list(frames), list(labels)
            if src.is_dir() and out.resolve().parent == src.resolve() and out.suffix.lower() in IMAGE_SUFFIXES:
                _say(f"warning: {out} is in SOURCE: it is not read as a frame here, but 'loom' on SOURCE "
                     "would read it; write the mask elsewhere")
    n = len(frames)
    if n == 0:
        raise ValueError(f"SOURCE {args.source!r} holds no frame")
    used, skipped = _pick_frames(frames, labels, video, args.max_frames, args.source)
    threshold = DEFECT_THRESHOLD if args.threshold is None else args.threshold
    dm = find_defects(used, threshold=threshold)
    ok, buf = cv2.imencode(out.suffix.lower(), np.where(dm.mask, 255, 0).astype(np.uint8))
    if not ok:  # pragma: no cover - OpenCV encodes every suffix accepted above
        raise OSError(f"cannot encode the mask as {out.suffix}")
    _atomic_write(out, lambda fh: fh.write(buf.tobytes()))
    hot = int((dm.mask & (dm.residual > 0)).sum())
    used = dm.n_frames
    print(f"{dm.count} defective pixel{'s' if dm.count != 1 else ''} of {dm.mask.size} "
          f"({100.0 * dm.count / dm.mask.size:.3g} %): {hot} hot, {dm.count - hot} dead, "
          f"from {used} frame{'s' if used != 1 else ''} of {args.source}"
          + (f" ({len(skipped)} left out)" if skipped else ""))
    if used < 5:
        print("fewer than 5 frames: unless they are dark frames, a still scene's sharp points can be "
              "taken for defects (use frames in which the scene moves)")
    print(f"wrote {out}")
    return EXIT_OK


def _draw_looming(table, threshold: float, title: str, path: Path) -> None:
    import matplotlib  # lazily: only when a drawing is asked for (heavy, and the only GUI-capable import)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import plotting

    plotting.use_style()
    fig, _ = plotting.looming_warning(table, threshold, title=title)
    try:
        _atomic_write(path, lambda fh: fig.savefig(fh, dpi=plotting.DPI, format="png"))
    finally:
        plt.close(fig)


if __name__ == "__main__":  # pragma: no cover - python -m blurlib runs blurlib/__main__.py
    sys.exit(main())
