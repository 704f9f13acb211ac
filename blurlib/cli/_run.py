"""Running a command: exit statuses, one-line messages on stderr, files written atomically.

Shared by every subcommand of :mod:`blurlib.cli`; the rules for errors, warnings and exit
statuses are in the package docstring.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..io.atomic import atomic_open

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

PROG = "blurlib"


def say(msg: str) -> None:
    print(f"{PROG}: {msg}", file=sys.stderr, flush=True)

def show_warning(message, category, filename, lineno, file=None, line=None):
    text = " ".join(str(message).split())
    say(f"warning: {text}")

def quiet_opencv():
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

def one_line(exc: BaseException) -> str:
    text = str(exc)
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.strerror}: {exc.filename!r}"
    return " ".join(text.split()) or type(exc).__name__

def replace_into(src: Path, dst: Path) -> None:
    """Move ``src`` onto ``dst`` in one rename (same filesystem), readable like a normal file."""
    os.chmod(src, 0o644)
    os.replace(src, dst)

def atomic_write(path, write, mode: str = "wb") -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it onto ``path``.

    A reader (or a re-run after an interruption) never sees a half-written ``path``: it is
    either the old file, absent, or the complete new one (:func:`blurlib.io.atomic.atomic_open`).
    """

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path, mode, **({"newline": ""} if "b" not in mode else {})) as fh:
        write(fh)
    return path

def check_csv(value) -> None:
    """Refuse a ``--csv`` that cannot be a file before any work is done."""
    if value is not None and Path(value).expanduser().is_dir():
        raise ValueError(f"--csv {value!r} is a folder: give a file name, such as {str(Path(value) / 'out.csv')!r}")
