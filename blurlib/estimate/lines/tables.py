"""Command line of the line model's shipped tables (:mod:`blurlib.estimate.lines.model`).

``python -m blurlib.estimate.lines.tables build-tables`` measures the disc's bar and grating
tables (a few seconds) and writes ``blurlib/estimate/tables/disc_lines.npz``;
``show-tables`` prints what they hold. See docs/lines_and_texture.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    """``python -m blurlib.estimate.lines.tables build-tables``: measure and write the disc's line
    tables (a few seconds); ``show-tables`` prints what they hold."""
    import argparse

    from .model import BAR, LINE_TABLE_DIR, load_line_tables, save_line_tables
    from ..models import DISC

    ap = argparse.ArgumentParser(prog="python -m blurlib.estimate.lines.tables",
                                 description="Build the line-model tables shipped with blurlib.")
    ap.add_argument("command", choices=["build-tables", "show-tables"])
    ap.add_argument("--out", default=None, help="file (default: the package's tables/disc_lines.npz)")
    args = ap.parse_args(argv)
    if args.command == "build-tables":
        print(f"wrote {save_line_tables(DISC, args.out)}")
    path = LINE_TABLE_DIR / "disc_lines.npz" if args.out is None else Path(args.out)
    for (sc, kd), (sig, tab, d0, _, _) in load_line_tables(path, DISC.name).items():
        rows = np.isfinite(tab).any(axis=1)
        print(f"disc {'bar' if kd == BAR else 'grating'} at plane scales {sc}: sigma "
              f"{sig[rows].min():.2f}-{sig[rows].max():.2f} px, spacing from {np.nanmin(d0):.2f} px, "
              f"{int(np.isfinite(tab).sum())} entries")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
