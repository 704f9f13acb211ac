"""The line model's shipped tables: build them, say what they hold (:mod:`.model`).

``blurlib dev line-tables --build`` measures the disc's bar and grating tables (a few
seconds) and writes ``blurlib/estimate/tables/disc_lines.npz``; without ``--build`` it prints
what they hold. See docs/lines_and_texture.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..models import DISC
from .model import BAR, LINE_TABLE_DIR, load_line_tables, save_line_tables

__all__ = ["build_line_tables", "describe_line_tables"]


def build_line_tables(out=None) -> Path:
    """Measure the disc's line tables and write them to ``out`` (default: the shipped file)."""
    return Path(save_line_tables(DISC, out))


def describe_line_tables(path=None) -> list[str]:
    """One line per table of the disc's line model in ``path`` (default: the shipped file)."""
    path = LINE_TABLE_DIR / "disc_lines.npz" if path is None else Path(path)
    lines = []
    for (sc, kd), (sig, tab, d0, _, _) in load_line_tables(path, DISC.name).items():
        rows = np.isfinite(tab).any(axis=1)
        lines.append(f"disc {'bar' if kd == BAR else 'grating'} at plane scales {sc}: sigma "
                     f"{sig[rows].min():.2f}-{sig[rows].max():.2f} px, spacing from {np.nanmin(d0):.2f} px, "
                     f"{int(np.isfinite(tab).sum())} entries")
    return lines
