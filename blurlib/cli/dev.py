"""``blurlib dev``: the maintainers' tasks that ``make`` runs, as subcommands of the one program.

::

    blurlib dev warm                 # compile and cache the estimator's kernels (make env)
    blurlib dev make-data            # render the synthetic approaches (make data)
    blurlib dev summary              # figures/summary.csv from the rendered data (make figures)
    blurlib dev animate              # the approach GIF and its table (make figures)
    blurlib dev tables [--build]     # the disc's inversion tables: what they hold, or rebuild them
    blurlib dev line-tables [--build]  # the same for the line model's tables

Each is a thin call into the library (:mod:`blurlib.analysis.report`,
:func:`blurlib.plotting.write_approach_animation`, :mod:`blurlib.estimate.psf_tables`,
:mod:`blurlib.estimate.lines.tables`); a user never needs them beyond ``make``.
"""

from __future__ import annotations

import time
from pathlib import Path

from .. import plotting
from ..analysis import report
from ..analysis.experiment import PAPER, make_data
from ..estimate import _kernels, psf_tables
from ..estimate.lines import tables as line_tables
from ._args import Formatter, Parser, nonnegative_int, positive_float, positive_int
from ._run import EXIT_OK


_TASKS = "tasks:\n" + __doc__.split("::")[1].split("\n\nEach is")[0].strip("\n") + "\n"


def add_parser(sub, common) -> None:
    """Add ``dev`` and its tasks to the subcommands ``sub``."""
    dev = sub.add_parser("dev", parents=[common], formatter_class=Formatter, epilog=_TASKS,
                         help="maintainers' tasks that make runs (kernels, data, summary, animation, tables)",
                         description="The tasks behind make env, make data and make figures.")
    tasks = dev.add_subparsers(dest="task", metavar="TASK", parser_class=Parser)
    tasks.required = True
    w = tasks.add_parser("warm", help="compile and cache the estimator's kernels (about 30-90 s once)")
    w.set_defaults(func=_warm)
    d = tasks.add_parser("make-data", formatter_class=Formatter, help="render the synthetic approach sequences")
    d.add_argument("--out", default="data/synthetic", metavar="DIR", help="output folder")
    d.add_argument("--workers", type=positive_int, default=None, metavar="N", help="processes (default: all cores)")
    d.set_defaults(func=_make_data)
    s = tasks.add_parser("summary", formatter_class=Formatter, help="write summary.csv (looming errors per method)")
    s.add_argument("--data", default="data/synthetic", metavar="DIR", help="rendered sequences (make data)")
    s.add_argument("--figures", default="figures", metavar="DIR", help="output folder")
    s.set_defaults(func=_summary)
    a = tasks.add_parser("animate", formatter_class=Formatter,
                         help="write a GIF of an approach (frame, blur map, looming, warning)")
    a.add_argument("--data", default="data/synthetic", metavar="DIR", help="the rendered approaches (make data)")
    a.add_argument("--lens", default="8mm", help="lens preset of the sequence shown")
    a.add_argument("--test", type=positive_int, default=1, help="test shown")
    a.add_argument("--calibrate-test", type=nonnegative_int, default=2,
                   help="test whose blur-vs-1/R line gives c_f; 0: the paper's form, c_f = 0")
    a.add_argument("--r-min-mm", type=positive_float, default=400.0, help="minimum safe range R_min (mm)")
    a.add_argument("--ma-window", type=positive_int, default=15, help="trailing moving-average window (frames)")
    a.add_argument("--every", type=positive_int, default=2, help="show every N-th frame")
    a.add_argument("--out", default="figures/approach_8mm.gif", metavar="FILE", help="the GIF to write")
    a.set_defaults(func=_animate)
    for name, what in (("tables", "the disc's inversion tables (psf='disc')"),
                       ("line-tables", "the line model's disc tables (lines=True)")):
        t = tasks.add_parser(name, formatter_class=Formatter, help=f"{what}: print what they hold, or --build them")
        t.add_argument("--build", action="store_true", help="measure them afresh and write them first")
        t.add_argument("--out", default=None, metavar="PATH",
                       help="where to write (default: the package's own tables/ folder)")
        t.set_defaults(func=_tables if name == "tables" else _line_tables)


def _warm(args) -> int:
    t = time.perf_counter()
    _kernels.warm()
    print(f"blurlib.estimate kernels compiled and cached ({time.perf_counter() - t:.1f} s)")
    return EXIT_OK


def _make_data(args) -> int:
    make_data(args.out, PAPER, workers=args.workers)
    return EXIT_OK


def _summary(args) -> int:
    print(report.write_summary(args.data, args.figures).to_string(index=False))
    return EXIT_OK


def _animate(args) -> int:
    t0 = time.time()
    out, movie, offset = plotting.write_approach_animation(
        args.data, args.out, lens=args.lens, test=args.test, calibrate_test=args.calibrate_test,
        r_min_mm=args.r_min_mm, ma_window=args.ma_window, every=args.every)
    fw = movie.first_warning
    when = f"at frame {fw}, {movie.table['range_mm'].iloc[fw]:.0f} mm" if fw >= 0 else "never"
    print(f"{out}: {len(movie.shown)} frames, {out.stat().st_size / 1e6:.2f} MB, warning {when}, "
          f"c_f = {offset:.3f} px, {time.time() - t0:.1f} s")
    return EXIT_OK


def _tables(args) -> int:
    if args.build:
        print(f"wrote {psf_tables.rebuild_shipped(psf_tables.TABLE_DIR if args.out is None else Path(args.out))}")
    print("\n".join(psf_tables.describe_tables()))
    return EXIT_OK


def _line_tables(args) -> int:
    if args.build:
        print(f"wrote {line_tables.build_line_tables(args.out)}")
    print("\n".join(line_tables.describe_line_tables(args.out)))
    return EXIT_OK
