"""The ``blurlib`` program: the parser of every subcommand, and running one.

Each subcommand is a module of this package (``add_parser`` and ``run``); this module puts
them together and turns what they raise into one line on stderr and an exit status.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from .._version import __version__
from . import blur, calibrate, defects, dev, loom, noise, scene, simulate
from . import range as range_
from ._run import EXIT_BUG, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_USAGE, PROG, one_line, quiet_opencv, say, show_warning
from ._args import Formatter, Parser

#: The subcommands, in the order ``blurlib --help`` lists them.
COMMANDS = (simulate, blur, loom, calibrate, range_, defects, noise, scene, dev)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``blurlib`` (subcommands ``simulate``, ``blur``, ``loom``, ``defects``,
    ``noise``, ``scene``)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show the full traceback of any error (for reporting bugs)")
    bars = common.add_mutually_exclusive_group()
    bars.add_argument("--progress", dest="progress", action="store_true", default=argparse.SUPPRESS,
                      help="always show progress bars on stderr (default: when stderr is a terminal)")
    bars.add_argument("--no-progress", dest="progress", action="store_false", default=argparse.SUPPRESS,
                      help="never show progress bars")

    p = Parser(prog=PROG, parents=[common], formatter_class=Formatter,
               description="Optical blur and visual looming for obstacle avoidance (blurlib).",
               epilog="run 'blurlib COMMAND --help' for a command's options and examples; "
                      "docs/cli.md has a walk-through")
    p.add_argument("--version", action="version", version=f"blurlib {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for command in COMMANDS:
        command.add_parser(sub, common)
    return p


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
            restore = quiet_opencv()
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = show_warning
            return int(args.func(args))
    except KeyboardInterrupt:
        if debug:
            raise
        say("interrupted")
        return EXIT_INTERRUPTED
    except (TypeError, ValueError, OSError) as exc:
        if debug:
            raise
        say(f"error: {one_line(exc)}")
        return EXIT_INPUT
    except Exception as exc:  # a bug: say so, in one line, and how to see more
        if debug:
            raise
        say(f"internal error: {type(exc).__name__}: {one_line(exc)} "
             "(this is a bug in blurlib: re-run with --debug for the traceback and report it)")
        return EXIT_BUG
    finally:
        warnings.showwarning = old
        restore()
