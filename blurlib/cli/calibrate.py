"""``blurlib calibrate``: a camera's calibration from frames of known range (PSF, K, R_f, sigma0)."""

from __future__ import annotations

import math
from pathlib import Path

from ..analysis.calibrate import FIT_CHOICES, blur_column, calibrate_lens
from ..estimate.models import PSF_NAMES
from ._args import Formatter, noise_level, statistic_option, window_arg
from ._frames import read_defects, source_frames
from ._run import EXIT_OK

EXAMPLES = """\
examples:
  blurlib calibrate fpd.csv --out calibration.json
  blurlib calibrate run25 --psf disc --out cal25.json
  blurlib loom fpd2.csv --speed 2 --r-min 30 --calibration calibration.json
  blurlib range fpd2.csv --calibration calibration.json --out fpd2_range

SOURCE is what `blurlib loom` takes, with the range of every frame: a folder whose
metadata.csv has frame and range_mm, or a .csv frame list with a range_mm column. Every second
frame is held out; the PSF is measured on the others (blurlib.measure_psf: straight step edges
at a spread of blurs), every frame's blur is measured as `loom` measures it (the window's
mean, or with --statistic median its median: the file records which), K, R_f and sigma0
are fitted on the calibration frames on --side of focus (--fit both: both sides), and range
from blur is tested on the held-out frames of --side. Writes OUT (JSON, docs/own-camera.md,
"Calibrate") and, for a measured PSF, its tables beside it (OUT's stem + .psf-tables.npz).
"""


def add_parser(sub, common) -> None:
    """Add ``calibrate`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    ca = sub.add_parser("calibrate", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                        help="calibrate a camera from frames of known range (PSF, K, R_f, sigma0)",
                        description="Measure the lens's PSF, fit blur against range and test range from "
                                    "blur on held-out frames; write a calibration file.")
    ca.add_argument("source", metavar="SOURCE",
                    help="a folder with metadata.csv (frame, range_mm) or a .csv frame list with range_mm")
    ca.add_argument("--pattern", metavar="GLOB", default=None, help="glob of the frame files in a folder")
    ca.add_argument("--out", default="calibration.json", metavar="FILE", help="the calibration file (JSON)")
    ca.add_argument("--psf", default="auto", choices=("auto", "measure") + tuple(PSF_NAMES),
                    help="auto: measure the lens's PSF and keep it, the Gaussian or the disc, whichever "
                         "follows the thin lens best on the calibration frames; measure: the measured one; "
                         "or a built-in model")
    ca.add_argument("--side", default="near", choices=("near", "far"),
                    help="the side of focus range from blur is tested (and used) on")
    ca.add_argument("--fit", default="side", choices=FIT_CHOICES,
                    help="fit K, R_f and sigma0 to the calibration frames on --side of focus (a real lens is "
                         "not symmetric about focus) or to both sides")
    ca.add_argument("--holdout", default="alternate", choices=("alternate", "none"),
                    help="hold out every second frame for the test, or none")
    ca.add_argument("--window", type=window_arg, default=0.5, metavar="F",
                    help="averaging window: a fraction of each side, centred, or x0,y0,x1,y1 in px")
    statistic_option(ca, "mean", "; recorded in the file, and `loom --calibration` and `range` use it")
    ca.add_argument("--noise", type=noise_level, default=None, metavar="DN",
                    help="the camera's noise std in grey levels ('blurlib noise'), for JPEG frames")
    ca.add_argument("--defects", metavar="MASK", default=None, help="the camera's defective pixels ('blurlib defects')")
    ca.set_defaults(func=run)


def run(args) -> int:
    src = Path(args.source).expanduser()
    frames, labels, ranges, video = source_frames(src, args.pattern)
    if ranges is None:
        raise ValueError(f"SOURCE {str(src)!r} gives no range per frame: calibrating needs a folder with a "
                         "metadata.csv (frame, range_mm) or a .csv frame list with a range_mm column")
    settings = {}
    if args.noise is not None:
        settings["noise"] = args.noise
    if args.defects is not None:
        settings["defects"] = read_defects(Path(args.defects).expanduser())
    rules = {"window": args.window, "min_valid_blocks": 3, "max_beyond_fraction": 0.5, "statistic": args.statistic}
    cal, table = calibrate_lens(frames, ranges, psf=args.psf, holdout=args.holdout, side=args.side, fit=args.fit,
                                labels=labels, source=str(src), rules=rules, **settings)
    n_held = int((table["role"] == "held out").sum())
    psf_name = getattr(cal.psf, "name", cal.psf)
    how = "measured on the calibration frames" if hasattr(cal.psf, "info") else "built in"
    print(f"{len(frames)} frames from {src} ({len(frames) - n_held} calibrate, {n_held} held out); "
          f"PSF {psf_name} ({how})" + ("" if cal.statistic == "mean" else f"; window statistic {cal.statistic}"))
    choice = cal.holdout.get("psf_choice", {})
    if len(choice) > 1:
        print("  rms relative residual of the thin-lens fit on the calibration frames: "
              + ", ".join(f"{k} {100 * v:.2f} %" for k, v in choice.items()))
    if hasattr(cal.psf, "info"):
        info = cal.psf.info
        print(f"  shape beta {cal.psf.beta_nodes[0]:.2f} at {cal.psf.sigma_nodes[0]:.2f} px -> "
              f"{cal.psf.beta_nodes[-1]:.2f} at {cal.psf.sigma_nodes[-1]:.2f} px (2: Gaussian; large: disc), "
              f"from {info['n_edges']} edges in {info['n_frames_used']} frames")
    ln = cal.lens
    if ln.status != "ok":
        raise ValueError(f"the blur could not be fitted against range: {ln.status} "
                         f"({int(table[blur_column(cal.rules)].notna().sum())} frames with a blur)")
    print(f"lens: K = {ln.slope_px_mm:.4g} px mm, R_f = {ln.focus_mm:.4g} mm, sigma0 = {ln.floor_px:.3g} px, "
          f"c_f = K / R_f = {ln.focus_offset_px:.3g} px (rms residual {ln.rms_residual_px:.3g} px over "
          f"{ln.n_frames} frames, " + ("both sides of focus" if cal.fitted_on == "both" else
                                       f"the {cal.fitted_on} side of focus") + ")")
    h = cal.holdout
    if h.get("n_frames"):
        side = "nearer than R_f" if args.side == "near" else "beyond R_f"
        med, p90 = h["median_abs_rel_error"], h["p90_abs_rel_error"]
        text = (f"median |error| {100 * med:.2f} %, 90th percentile {100 * p90:.2f} %"
                if math.isfinite(med) else "none could be inverted")
        print(f"range from blur on the {h['n_frames']} held-out frames {side}: {text} "
              f"({h['n_inverted']} of {h['n_frames']} inverted)")
    elif args.holdout == "alternate":
        print(f"range from blur: no held-out frame on the {args.side} side of focus")
    out = Path(args.out).expanduser()
    out.parent.mkdir(parents=True, exist_ok=True)
    cal.save(out)
    extra = f" and {out.with_suffix('').name}.psf-tables.npz" if hasattr(cal.psf, "info") else ""
    print(f"wrote {out}{extra}")
    return EXIT_OK
