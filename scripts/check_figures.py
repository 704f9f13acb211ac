"""Check that ``figures/`` is what the code makes, to the precision the README promises.

Run after ``make figures`` (``make check-figures`` does both; ``.ci/run`` calls it)::

    .venv/bin/python scripts/check_figures.py                 # figures/ against the last commit
    .venv/bin/python scripts/check_figures.py --against REV   # ... against another commit
    .venv/bin/python scripts/check_figures.py --reference DIR # ... against another folder
    .venv/bin/python scripts/check_figures.py --exact         # same machine: identical bytes

What "reproducible" means here (README, "Reproducible"):

* **Same machine**: ``make figures`` writes identical bytes (``--exact`` checks that).
* **Another machine** (another CPU, another Python of those supported): floating-point
  results may differ in their last bits (the BLAS kernel, the vector width and the compiled
  kernels are chosen per processor; JPEG decoding and ``libm`` may differ too). Every number
  in every CSV beside a figure (and ``summary.csv``) must then agree within ``RTOL`` relative
  to the value, or within ``RTOL`` of the column's typical (median) magnitude for a
  value near zero; every text cell and every NaN must be where it was. An image (PNG, GIF) is
  not compared byte for byte: it must keep its size, and be pixel-identical where its data
  are byte-identical, or, where its data moved within the tolerance, differ by more than
  ``STRONG`` grey levels in at most ``MAX_PIXEL_SHARE`` of its pixels (a curve shifted by a
  fraction of a pixel changes many pixels a little; a changed curve or label changes pixels
  by much).

A file that is new (not in the reference) or missing fails. The report names each file that
moved, the column, how many values moved, the largest move and the row where it is.
Exit status: 0 when everything holds, 1 when something does not, 2 for a bad argument.
"""

from __future__ import annotations

import argparse
import io
import math
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
# What another CPU moves (docs/notes/2026-12-23-reproducibility.md), each value against
# itself (or the column's median size near zero): up to 9e-5 on another AVX2 CPU; on an
# emulated CPU without AVX2 up to 7.7e-4 (fig. 33's moving-average looming near zero: looming,
# a difference quotient of the blur, amplifies the blur's last bits by about 1/L). 2e-3
# leaves a margin of 2.6 over that and still catches any change a reader could see (it is
# about one pixel of a curve that spans a plot's axis).
RTOL = 2e-3
# An image whose data moved within RTOL may differ in many antialiased pixels by a little (an
# axis whose limit moved by a millionth shifts every curve by a fraction of a pixel: 0.9 % of
# fig. 33's pixels, nearly all by less than 32 grey levels); a changed label, curve or colour
# changes pixels by far more. So: at most MAX_PIXEL_SHARE of the pixels may differ by more
# than STRONG grey levels (0-255, any channel).
STRONG = 64
MAX_PIXEL_SHARE = 0.001
DATA_SUFFIXES = {".csv"}
IMAGE_SUFFIXES = {".png", ".gif"}


@dataclass
class Report:
    """The outcome for one file: ``ok`` and the lines that say what moved."""

    path: str
    ok: bool = True
    identical: bool = True
    lines: list[str] = field(default_factory=list)

    def fail(self, text: str) -> None:
        self.ok = False
        self.lines.append(text)


# --- where the reference comes from -----------------------------------------------------------
class GitReference:
    """The files under ``folder`` as committed at ``rev``."""

    def __init__(self, rev: str, folder: str = "figures", root: Path = ROOT):
        self.rev, self.folder, self.root = rev, folder, root
        out = _git(root, "ls-tree", "-r", "--name-only", rev, "--", folder)
        self._names = {Path(p).relative_to(folder).as_posix() for p in out.decode().splitlines()}

    def names(self) -> set[str]:
        return set(self._names)

    def read(self, name: str) -> bytes:
        return _git(self.root, "show", f"{self.rev}:{self.folder}/{name}")

    def __str__(self) -> str:
        return f"{self.folder}/ at {self.rev}"


class FolderReference:
    """The files of another folder (another run, another machine's output)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def names(self) -> set[str]:
        return {p.relative_to(self.folder).as_posix() for p in self.folder.rglob("*") if p.is_file()}

    def read(self, name: str) -> bytes:
        return (self.folder / name).read_bytes()

    def __str__(self) -> str:
        return str(self.folder)


def _git(root: Path, *args: str) -> bytes:
    try:
        return subprocess.run(["git", *args], cwd=root, check=True, capture_output=True).stdout
    except FileNotFoundError:
        print("check_figures: error: git not found (use --reference DIR)", file=sys.stderr)
        raise SystemExit(2) from None
    except subprocess.CalledProcessError as exc:
        msg = exc.stderr.decode().strip().splitlines()
        print(f"check_figures: error: git {' '.join(args[:2])}: {msg[-1] if msg else exc}", file=sys.stderr)
        raise SystemExit(2) from None


# --- comparing one table -----------------------------------------------------------------------
def compare_tables(ref: pd.DataFrame, new: pd.DataFrame, rtol: float = RTOL) -> list[str]:
    """What differs between two tables beyond ``rtol``; an empty list when they agree.

    Columns and row count must match. A float column agrees where both values are NaN, or
    ``|new - ref| <= rtol * max(|ref|, |new|, typical)`` with ``typical`` the median of the
    column's finite magnitudes in ``ref``: each value is judged against itself, and a value
    near zero (a looming error crossing zero) against the column's typical size, never
    against its largest value (a spike would hide a change of every small value). An integer
    column (a count, a range in mm, a frame number) and any other column must be equal cell
    for cell.
    """
    if list(ref.columns) != list(new.columns):
        return [f"columns differ: {list(ref.columns)} -> {list(new.columns)}"]
    if len(ref) != len(new):
        return [f"row count differs: {len(ref)} -> {len(new)}"]
    found = []
    for col in ref.columns:
        a, b = ref[col], new[col]
        if _is_float(a) or _is_float(b):
            if not (_is_number(a) and _is_number(b)):
                found.append(f"{col}: numbers in one table, text in the other ({a.dtype} -> {b.dtype})")
                continue
            found += _compare_numbers(col, a.to_numpy(float), b.to_numpy(float), rtol)
        else:
            # missing cells are equal to each other (pandas' string dtype keeps them NaN)
            sa = a.astype(object).where(a.notna(), "<NA>").astype(str).to_numpy()
            sb = b.astype(object).where(b.notna(), "<NA>").astype(str).to_numpy()
            bad = np.flatnonzero(sa != sb)
            if bad.size:
                i = bad[0]
                found.append(f"{col}: {bad.size} text cells differ, first at row {i}: "
                             f"{a.iloc[i]!r} -> {b.iloc[i]!r}")
    return found


def _is_number(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def _is_float(s: pd.Series) -> bool:
    return pd.api.types.is_float_dtype(s)


def _typical(a: np.ndarray) -> float:
    """The median finite magnitude of a column (0 if it has none)."""
    fin = np.abs(a[np.isfinite(a)])
    return float(np.median(fin)) if fin.size else 0.0


def _compare_numbers(col: str, a: np.ndarray, b: np.ndarray, rtol: float) -> list[str]:
    na, nb = np.isnan(a), np.isnan(b)
    found = []
    if (na != nb).any():
        i = int(np.flatnonzero(na != nb)[0])
        found.append(f"{col}: {int((na != nb).sum())} values became or stopped being NaN, "
                     f"first at row {i}: {a[i]} -> {b[i]}")
    both = ~na & ~nb
    fin = both & np.isfinite(a) & np.isfinite(b)
    if (both & ~fin).any() and not np.array_equal(a[both & ~fin], b[both & ~fin]):
        found.append(f"{col}: an infinite value changed")
    scale = _typical(a)
    diff = np.abs(b - a)
    limit = rtol * np.maximum(np.maximum(np.abs(a), np.abs(b)), scale)
    moved = fin & (diff > limit)
    if moved.any():
        rel = np.where(fin, diff / np.maximum(np.maximum(np.abs(a), np.abs(b)), scale), 0.0)
        i = int(np.argmax(np.where(moved, rel, -1.0)))
        found.append(f"{col}: {int(moved.sum())} of {int(fin.sum())} values moved beyond rtol {rtol:g}; "
                     f"largest at row {i}: {a[i]:.6g} -> {b[i]:.6g} (relative {rel[i]:.2g})")
    return found


def largest_move(ref: pd.DataFrame, new: pd.DataFrame) -> float:
    """The largest relative move of any number (as :func:`compare_tables` measures it), 0 if none."""
    worst = 0.0
    for col in ref.columns:
        if col in new and _is_number(ref[col]) and _is_number(new[col]):
            a, b = ref[col].to_numpy(float), new[col].to_numpy(float)
            if a.shape != b.shape:
                continue
            fin = np.isfinite(a) & np.isfinite(b)
            if fin.any():
                scale = max(_typical(a), np.finfo(float).tiny)
                den = np.maximum(np.maximum(np.abs(a[fin]), np.abs(b[fin])), scale)
                worst = max(worst, float(np.max(np.abs(b[fin] - a[fin]) / den)))
    return worst


# --- comparing images ----------------------------------------------------------------------------
def _pixels(data: bytes) -> np.ndarray:
    """Decoded pixels (frames x rows x columns x channels) of a PNG or GIF."""
    from PIL import Image, ImageSequence, UnidentifiedImageError  # Pillow: matplotlib's own dependency

    try:
        with Image.open(io.BytesIO(data)) as im:
            return np.stack([np.asarray(f.convert("RGBA")) for f in ImageSequence.Iterator(im)])
    except (UnidentifiedImageError, OSError) as exc:
        raise ValueError(f"the image could not be decoded: {exc}") from None


def compare_images(ref: bytes, new: bytes, data_identical: bool,
                   max_share: float = MAX_PIXEL_SHARE) -> tuple[list[str], float, float]:
    """What is wrong with an image that is not byte-identical to its reference ([] if nothing),
    the share of its pixels that differ by more than :data:`STRONG` grey levels and the share
    that differ at all, in its worst frame (NaN where the two cannot be compared)."""
    try:
        a, b = _pixels(ref), _pixels(new)
    except ValueError as exc:
        return [str(exc)], math.nan, math.nan
    if a.shape != b.shape:
        return [f"size differs: {a.shape} -> {b.shape}"], math.nan, math.nan
    step = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1)  # per pixel of every frame
    # the worst frame of an animation (a change in one frame is not diluted by the others)
    share = float((step > 0).mean(axis=(1, 2)).max())
    strong = float((step > STRONG).mean(axis=(1, 2)).max())
    if data_identical and share > 0:
        return [f"{share:.3%} of the pixels differ although the data beside it are identical"], strong, share
    if strong > max_share:
        return [f"{strong:.3%} of the pixels differ by more than {STRONG} grey levels (at most "
                f"{max_share:.1%} allowed where the data moved; {share:.2%} differ at all)"], strong, share
    return [], strong, share


# --- the whole folder ------------------------------------------------------------------------------
def check(folder: Path, reference, rtol: float = RTOL, exact: bool = False) -> list[Report]:
    """One :class:`Report` per file of ``folder`` or of ``reference``, sorted by name."""
    folder = Path(folder)
    here = {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()}
    there = reference.names()
    reports: dict[str, Report] = {}
    for name in sorted(here | there):
        rep = reports[name] = Report(name)
        if name not in there:
            rep.identical = False
            rep.fail("new: not in the reference (commit what the code makes)")
            continue
        if name not in here:
            rep.identical = False
            rep.fail("missing: the reference has it, the run did not write it")
            continue
        a, b = reference.read(name), (folder / name).read_bytes()
        if a == b:
            continue
        rep.identical = False
        if exact:
            rep.fail("bytes differ (--exact)")
        elif Path(name).suffix in DATA_SUFFIXES:
            try:
                ta, tb = pd.read_csv(io.BytesIO(a)), pd.read_csv(io.BytesIO(b))
            except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
                rep.fail(f"cannot be read as CSV: {exc}")
                continue
            problems = compare_tables(ta, tb, rtol)
            for p in problems:
                rep.fail(p)
            if not problems:
                rep.lines.append(f"within tolerance (largest relative move {largest_move(ta, tb):.2g})")
    for name, rep in reports.items():  # images after their data: they are judged by them
        if exact or rep.ok is False or rep.identical or Path(name).suffix not in IMAGE_SUFFIXES:
            continue
        data = reports.get(str(Path(name).with_suffix(".csv")))
        data_identical = data is None or data.identical
        if data is not None and not data.ok:
            rep.fail("its data moved beyond the tolerance (see the CSV)")
            continue
        problems, strong, share = compare_images(reference.read(name), (folder / name).read_bytes(),
                                                 data_identical)
        for p in problems:
            rep.fail(p)
        if not problems:
            rep.lines.append("the same pixels (only the file's bytes differ)" if share == 0 else
                             f"{strong:.3%} of the pixels differ by more than {STRONG} grey levels "
                             "(its data moved within tolerance)")
    return [reports[k] for k in sorted(reports)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="check_figures.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--figures", type=Path, default=ROOT / "figures", help="the folder to check (default figures/)")
    src = ap.add_mutually_exclusive_group()
    src.add_argument("--against", default="HEAD", metavar="REV", help="compare with this commit (default HEAD)")
    src.add_argument("--reference", type=Path, metavar="DIR", help="compare with this folder instead")
    ap.add_argument("--rtol", type=float, default=RTOL, help=f"relative tolerance (default {RTOL:g})")
    ap.add_argument("--exact", action="store_true", help="demand identical bytes (the same machine)")
    args = ap.parse_args(argv)
    if not args.figures.is_dir():
        ap.error(f"--figures: {str(args.figures)!r} is not a folder")
    if not (0 <= args.rtol < 1):
        ap.error(f"--rtol: {args.rtol!r} is not in [0, 1)")
    if args.reference is not None:
        if not args.reference.is_dir():
            ap.error(f"--reference: {str(args.reference)!r} is not a folder")
        ref = FolderReference(args.reference)
    else:
        rel = args.figures.resolve().relative_to(ROOT) if args.figures.resolve().is_relative_to(ROOT) else None
        if rel is None:
            ap.error(f"--figures: {str(args.figures)!r} is outside the repository; use --reference DIR")
        ref = GitReference(args.against, rel.as_posix())
    reports = check(args.figures, ref, args.rtol, args.exact)
    bad = [r for r in reports if not r.ok]
    moved = [r for r in reports if r.ok and not r.identical]
    for r in bad + moved:
        print(f"{'FAIL' if not r.ok else 'ok  '} {r.path}")
        for line in r.lines:
            print(f"       {line}")
    same = len(reports) - len(bad) - len(moved)
    mode = "identical bytes" if args.exact else f"rtol {args.rtol:g}"
    print(f"check_figures: {len(reports)} files against {ref} ({mode}): {same} identical, "
          f"{len(moved)} within tolerance, {len(bad)} failing")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
