"""``python -m blurlib``: the command line (:mod:`blurlib.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":  # not when pytest's doctest collection imports this module
    sys.exit(main())
