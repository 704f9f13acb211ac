"""The argument types and option groups the subcommands share.

Each type refuses a bad value with a message that names what was expected and what was
given (argparse prints it as a one-line usage error, exit status 2).
"""

from __future__ import annotations

import argparse
import math

from ..collision.monitor import STATISTICS
from ..estimate import PSF_NAMES, EstimatorSettings
from ._run import EXIT_USAGE, PROG

class Parser(argparse.ArgumentParser):
    """argparse, with usage errors as one line on stderr (exit status 2)."""

    def error(self, message):  # noqa: D401 - argparse's hook
        self.exit(EXIT_USAGE, f"{PROG}: error: {message} (see '{self.prog} --help')\n")

class Formatter(argparse.RawDescriptionHelpFormatter):
    """Keep the examples' line breaks; show the default of every option that has one."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (action.option_strings and action.default not in (None, False, argparse.SUPPRESS)
                and "%(default)" not in text and not action.required):
            text += " (default: %(default)s)"
        return text

def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v

def finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v

def noise_level(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a noise std in grey levels (a number >= 0), got {text!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a noise std in grey levels (a finite number >= 0), got {text!r}")
    return v

def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v

def int_at_least(lo: int):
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

def nonnegative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v

def sigma_list(text: str) -> tuple:
    """Four or more distinct positive blurs (px), comma-separated."""
    expected = "four or more distinct positive blur sigmas in px, comma-separated (e.g. 0.5,1,2,4)"
    try:
        vals = tuple(sorted({float(v) for v in text.split(",")}))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if len(vals) < 4 or not all(v > 0 and math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected {expected} (the rank correlation needs four), got {text!r}")
    return vals

def amount_radius(text: str) -> tuple:
    """``A,R``: an unsharp mask's amount (>= 0) and radius (px, > 0)."""
    try:
        a, r = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AMOUNT,RADIUS (two numbers), got {text!r}") from None
    if not (a >= 0 and r > 0 and math.isfinite(a) and math.isfinite(r)):
        raise argparse.ArgumentTypeError(f"expected AMOUNT >= 0 and RADIUS > 0, got {text!r}")
    return a, r

def jpeg_quality(text: str) -> int:
    """A JPEG quality, 1-100."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a JPEG quality, an integer 1-100, got {text!r}") from None
    if not 1 <= v <= 100:
        raise argparse.ArgumentTypeError(f"expected a JPEG quality, an integer 1-100, got {text!r}")
    return v

def window_arg(text: str):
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

def psf_arg(text: str) -> str:
    if text not in PSF_NAMES:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(PSF_NAMES)}, got {text!r}")
    return text

def statistic_arg(text: str) -> str:
    """A window statistic: ``mean`` or ``median`` (:data:`blurlib.collision.monitor.STATISTICS`)."""
    if text not in STATISTICS:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(STATISTICS)} (the window's blur "
                                         f"statistic), got {text!r}")
    return text

def statistic_option(parser, default, extra: str = "") -> None:
    """``--statistic {mean,median}``: the window statistic of each frame's blur."""
    parser.add_argument("--statistic", type=statistic_arg, default=default, metavar="{mean,median}",
                        help="the window's blur of each frame: mean (the paper's) or median of its valid "
                             "blocks; the median is steadier when a few blocks read far too low "
                             "(docs/own-camera.md, 'Mean or median')" + extra)

def measure_options(parser) -> None:
    parser.add_argument("--window", type=window_arg, default=0.5, metavar="F",
                        help="averaging window: a fraction of each side, centred (the paper's central "
                             "rectangle), or x0,y0,x1,y1 in px")
    parser.add_argument("--psf", type=psf_arg, default=None, metavar="MODEL",
                        help=f"PSF model the estimator inverts: {', '.join(PSF_NAMES)} (default: "
                             f"{EstimatorSettings().psf}); docs/own-camera.md says which to pick")
    parser.add_argument("--lines", action="store_true",
                        help="also measure bars, thin lines and gratings (the line model, off by default: "
                             "docs/lines_and_texture.md says when it misleads)")
    parser.add_argument("--texture", action="store_true",
                        help="also read dense texture no edge model fits (the texture model; slower, "
                             "docs/realtime.md says how much; docs/lines_and_texture.md)")
    parser.add_argument("--noise", type=noise_level, default=None, metavar="DN",
                        help="the camera's noise std in grey levels, instead of each frame's own estimate: "
                             "give it for JPEG frames ('blurlib noise' measures it; docs/own-camera.md)")
    parser.add_argument("--defects", metavar="MASK", default=None,
                        help="the camera's defective pixels (a mask image as 'blurlib defects' writes it: "
                             "nonzero is defective, or above half the grey scale in a lossy copy): each "
                             "is repaired from its neighbours first")
