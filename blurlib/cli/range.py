"""``blurlib range``: range from blur, frame by frame, with a calibration (``blurlib calibrate``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.calibrate import load_calibration, measure_frames, range_table
from ._args import Formatter
from ._frames import source_frames
from ._run import EXIT_OK, atomic_write

EXAMPLES = """\
examples:
  blurlib range fpd2.csv --calibration calibration.json --out fpd2_range
  blurlib range approach.avi --calibration calibration.json

Each frame's blur is measured as the calibration says (its PSF, window, rules and window
statistic, as `loom` measures it) and inverted for range on --side of focus (blur alone cannot
tell the side). The statistic is always the calibration's: the lens was fitted to it.
Writes OUT/range.csv: frame, file, blur_mean (px; blur_median for a calibration made with
`calibrate --statistic median`), range_from_blur_mm and reason (why a frame
has no range: no valid blur, inside the depth of field, past the far limit); with known ranges
also range_mm and rel_error.
"""


def add_parser(sub, common) -> None:
    """Add ``range`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    ra = sub.add_parser("range", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                        help="range from blur per frame, with a calibration",
                        description="Range from blur, frame by frame, with a calibration file "
                                    "('blurlib calibrate').")
    ra.add_argument("source", metavar="SOURCE", help="a folder of frames, a frame list (.txt, .csv) or a video file")
    ra.add_argument("--calibration", required=True, metavar="FILE", help="the calibration ('blurlib calibrate')")
    ra.add_argument("--pattern", metavar="GLOB", default=None, help="glob of the frame files in a folder")
    ra.add_argument("--side", default=None, choices=("near", "far"),
                    help="the side of focus the frames are on (default: the calibration's)")
    ra.add_argument("--out", default=".", metavar="DIR", help="folder for range.csv")
    ra.set_defaults(func=run)


def run(args) -> int:
    cal = load_calibration(Path(args.calibration).expanduser())
    src = Path(args.source).expanduser()
    frames, labels, ranges, video = source_frames(src, args.pattern)
    side = args.side or cal.holdout.get("side", "near")
    blur = measure_frames(frames, cal.psf, rules=cal.rules, labels=labels, **cal.settings)
    table = range_table(blur, cal, side)
    if ranges is not None:
        r = np.asarray(ranges, float)
        table.insert(2, "range_mm", r)
        table["rel_error"] = (table["range_from_blur_mm"] - r) / r
    out = Path(args.out).expanduser()
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {str(out)!r}")
    path = atomic_write(out / "range.csv", lambda fh: table.to_csv(fh, index=False, float_format="%.9g"), mode="w")
    got = int(table["range_from_blur_mm"].notna().sum())
    print(f"{len(table)} frames from {src}; range from blur ({side} side of focus) for {got}"
          + ("" if cal.statistic == "mean" else f"; window statistic {cal.statistic} (the calibration's)"))
    if got < len(table):
        why = table.loc[table["range_from_blur_mm"].isna(), "reason"].value_counts()
        for text, n in why.items():
            print(f"  no range for {n} frame{'s' if n != 1 else ''}: {text}")
    if ranges is not None and got:
        rf = cal.lens.focus_mm
        on = (table["range_mm"] < rf) if side == "near" else (table["range_mm"] > rf)
        e = table.loc[on, "rel_error"].abs()
        if e.count():
            print(f"against the known ranges of the {int(on.sum())} frames on the {side} side of R_f = {rf:.4g} mm: "
                  f"median |error| {100 * e.median():.2f} %, 90th percentile {100 * e.quantile(0.9):.2f} %")
    print(f"wrote {path}")
    return EXIT_OK
