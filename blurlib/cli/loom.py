"""``blurlib loom``: looming frame by frame and the collision warning of an approach (folder, list or video)."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from tqdm import tqdm

from .. import plotting
from ..collision.looming import true_looming
from ..analysis.calibrate import load_calibration
from ..collision.monitor import LoomingMonitor
from ._args import Formatter, finite_float, measure_options, positive_float, positive_int, statistic_option
from ._frames import check_defects_shape, estimator_settings, source_frames
from ._run import EXIT_OK, atomic_write, one_line

EXAMPLES = """\
examples:
  blurlib loom run25 --speed 20 --r-min 300 --out loom25
  blurlib loom my_frames --pattern 'img_*.jpg' --speed 5 --r-min 150 --offset-px 1.2
  blurlib loom approach.avi --speed 20 --r-min 400 --out loom_video
  blurlib loom frames.txt --speed 2 --r-min 30
  blurlib loom fpd2.csv --speed 1 --r-min 30 --ma-window 5 --calibration calibration.json

SOURCE is a folder of frames in approach order (natural sort: img_2 before img_10; by
default every .png/.jpg/.jpeg/.tif/.tiff/.bmp/.pgm/.ppm file), a frame list (.txt: one image
path a line; .csv: a "frame" column and optionally "range_mm"; paths relative to the list's
folder) or a video file. Frames go one by one through blurlib.LoomingMonitor: mean blur in
the window (--statistic median: the median of its blocks; the CSV's column is then
blur_median), looming L = dr/r (or dr/(r + r_f) with --offset-px), its trailing moving average
(what a robot can run online) and the warning L_ma > speed / r_min. Writes OUT/looming.csv
and OUT/looming.png and prints the first frame where the warning fires. A frame that cannot
be read becomes a NaN row (it costs two looming values) and is counted as skipped. If the
folder holds a metadata.csv with frame and range_mm columns (as `blurlib simulate` writes),
or a .csv list has range_mm, the true range and looming are added. With --calibration
(`blurlib calibrate`) the frames are measured with its PSF and window, and the looming is
the corrected form dc / (c + c_f) on the defocus part c = sqrt(blur^2 - sigma0^2) (the near
side of focus), and the window statistic the calibration was fitted with (--statistic
overrides it: the fit is then for another statistic). No warning while the average fills
(--warmup frames of looming, default --ma-window): the warming_up column says so.
"""


def add_parser(sub, common) -> None:
    """Add ``loom`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    lo = sub.add_parser("loom", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                        help="looming and the collision warning of an approach (folder or video)",
                        description="Looming from blur, frame by frame, and the collision warning.")
    lo.add_argument("source", metavar="SOURCE", help="a folder of frames, a frame list (.txt, .csv) or a video file")
    lo.add_argument("--pattern", metavar="GLOB", default=None,
                    help="glob of the frame files in a folder (default: every image file)")
    lo.add_argument("--speed", required=True, type=positive_float, metavar="MM_PER_FRAME",
                    help="approach speed v (mm per frame)")
    lo.add_argument("--r-min", required=True, type=positive_float, metavar="MM",
                    help="minimum safe range R_min (mm): the warning fires when L > v / R_min")
    lo.add_argument("--out", default=".", metavar="DIR", help="folder for looming.csv and looming.png")
    lo.add_argument("--ma-window", type=positive_int, default=15, metavar="FRAMES",
                    help="trailing moving-average window (frames)")
    lo.add_argument("--offset-px", type=finite_float, default=0.0, metavar="PX",
                    help="finite-focus correction r_f (px): L = dr / (r + r_f); 0 is the paper's dr/r")
    lo.add_argument("--calibration", metavar="FILE", default=None,
                    help="a calibration ('blurlib calibrate'): its PSF, window and the corrected form "
                         "(c_f and sigma0); not with --psf, --offset-px or --window")
    lo.add_argument("--warmup", type=positive_int, default=None, metavar="FRAMES",
                    help="looming values the average takes before the warning may fire (default: --ma-window)")
    statistic_option(lo, None, " (default: mean; with --calibration, the calibration's)")
    measure_options(lo)
    lo.set_defaults(func=run)


def run(args) -> int:
    src = Path(args.source).expanduser()
    frames, labels, ranges, video = source_frames(src, args.pattern)
    kwargs = estimator_settings(args)
    if "defects" in kwargs and frames:
        check_defects_shape(kwargs["defects"], frames, video, args.defects)
    monitor = _monitor(args, kwargs)
    table = _loom_table(monitor, frames, labels, video, ranges, args.progress)
    out = Path(args.out).expanduser()
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {str(out)!r}")
    csv_path = atomic_write(out / "looming.csv",
                            lambda fh: table.to_csv(fh, index=False, float_format="%.9g"), mode="w")
    png_path = out / "looming.png"
    _draw_looming(table, monitor.threshold, f"{src.name}: v = {args.speed:g} mm/frame, "
                                            f"R_min = {args.r_min:g} mm", png_path, monitor.statistic)
    _report(table, monitor, src, labels, args, ranges is not None)
    print(f"wrote {csv_path} and {png_path}")
    return EXIT_OK


def _monitor(args, kwargs) -> LoomingMonitor:
    """The online monitor of the options: a calibration's (its PSF, offset and window) or the paper's form."""
    common = dict(ma_window=args.ma_window, warmup=args.warmup, on_error="nan", history=0)
    if args.statistic is not None:
        common["statistic"] = args.statistic
    if args.calibration is not None:
        clash = [f"--{o}" for o, given in (("psf", args.psf is not None), ("offset-px", args.offset_px != 0.0),
                                           ("window", args.window != 0.5)) if given]
        if clash:
            raise ValueError(f"--calibration sets the PSF, the offset and the window; drop {', '.join(clash)}")
        cal = load_calibration(Path(args.calibration).expanduser())
        return cal.monitor(args.speed, args.r_min, **common, **kwargs)
    # min_valid_blocks and max_beyond_fraction as in experiment.looming_table, so the numbers
    # are those of the offline pipeline (sequence_blur + looming_table with a trailing average)
    return LoomingMonitor(args.speed, args.r_min, offset=args.offset_px, window=args.window,
                          min_valid_blocks=3, max_beyond_fraction=0.5, **common, **kwargs)


def _loom_table(monitor, frames, labels, video, ranges, progress: bool) -> pd.DataFrame:
    """Every frame through the monitor, one row each (a frame that cannot be read: NaN and why)."""
    n = len(frames)
    rows = []
    it = tqdm(range(n), desc="loom", unit="frame", leave=False, file=sys.stderr) if progress else range(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # skipped frames are listed by _report
        for i in it:
            if video is None:
                state = monitor.update(frames[i])
            else:
                try:
                    frame = frames[i]
                except (ValueError, OSError) as exc:
                    state = monitor.update_cue(math.nan, reason=f"cannot decode frame {i}: {one_line(exc)}")
                else:
                    state = monitor.update(frame)
            rows.append({
                "frame": i, "file": labels[i], f"blur_{monitor.statistic}": state.blur,
                "n_valid_blocks": state.n_valid_blocks, "n_window_blocks": state.n_window_blocks,
                "n_beyond_range": state.n_beyond_range, "blur_valid": state.blur_valid,
                "looming_raw": state.looming_raw, "looming_ma": state.looming,
                "warning": bool(state.warning), "time_to_contact": state.time_to_contact,
                "warming_up": bool(state.warming_up), "reason": state.reason,
            })
    table = pd.DataFrame(rows)
    if ranges is not None:
        try:
            truth = true_looming(np.asarray(ranges, float))
        except ValueError:  # not a monotone approach: give the ranges, not a looming
            truth = np.full(n, np.nan)
        table.insert(2, "range_mm", ranges)
        table["looming_true"] = truth
    return table


def _report(table, monitor, src, labels, args, has_ranges: bool) -> None:
    """What ``loom`` prints: the threshold, the warm-up, the first warning, the frames it skipped."""
    n = len(table)
    # unreadable: no image to measure (no block at all), as opposed to an image without a valid blur
    skipped = table.index[table[f"blur_{monitor.statistic}"].isna() & (table["n_window_blocks"] <= 0)].tolist()
    no_blur = int((~table["blur_valid"]).sum()) - len(skipped)
    print(f"{n} frame{'s' if n != 1 else ''} from {src}; threshold v / R_min = {args.speed:g} / {args.r_min:g} = "
          f"{monitor.threshold:.4g} per frame")
    if monitor.statistic != "mean":
        print(f"window statistic: {monitor.statistic} (looming.csv's blur_{monitor.statistic} column)")
    warm = table.index[table["warming_up"]].tolist()
    if warm:
        print(f"warming up: frames {warm[0]}-{warm[-1]} (no warning until the average has taken "
              f"{monitor.warmup} looming values)")
    fired = table.index[table["warning"]].tolist()
    if fired:
        k = fired[0]
        where = f", true range {table.loc[k, 'range_mm']:g} mm" if has_ranges else ""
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


def _draw_looming(table, threshold: float, title: str, path: Path, statistic: str = "mean") -> None:
    matplotlib.use("Agg")  # a file, never a window, whatever backend the user's matplotlib chose
    plotting.use_style()
    if statistic != "mean":  # the figure draws the blur_mean column: give it the median, say so
        table = table.rename(columns={f"blur_{statistic}": "blur_mean"})
    fig, _ = plotting.looming_warning(table, threshold, title=title)
    if statistic != "mean":
        fig.axes[0].set_ylabel(f"{statistic} blur (px)")
    try:
        atomic_write(path, lambda fh: fig.savefig(fh, dpi=plotting.DPI, format="png"))
    finally:
        plt.close(fig)
