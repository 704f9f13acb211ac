"""``blurlib scene``: how the estimator reads a scene, from a sharp photograph rendered at known blurs."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from ..analysis import coverage
from ._args import Formatter, amount_radius, int_at_least, jpeg_quality, nonnegative_int, sigma_list
from ._run import EXIT_INPUT, EXIT_OK, atomic_write, check_csv, one_line, say

EXAMPLES = """\
examples:
  blurlib scene my_scene.jpg                       # a sharp photograph of what the robot will see
  blurlib scene moon cell --psf disc --own-psf     # images bundled with scikit-image
  blurlib scene my_scene.jpg --jpeg 90 --noise-measured --csv patches.csv

prints, per photograph and PSF, what blur_map(texture=True) reads at each known blur (the
share of 64 px patches with an estimate, their median and median relative error against the
truth) and, over the sweep, the per-patch rank correlation of the estimate with the blur:
the stand-in for a focal sweep of that scene, with the targets for a real scene (>= 80 % of
the patch estimates finite, median rho >= 0.9). The photograph's own blur (focus, processing)
is in every reading and makes the small blurs read high: "own floor" is it, read at the
smallest blur (docs/own-camera.md, "Will it read your scene?"). A photograph that cannot be read
is reported and the others are still measured (exit status 1).
"""


def add_parser(sub, common) -> None:
    """Add ``scene`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    sc = sub.add_parser("scene", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                        help="how the estimator reads your scene: a sharp photograph of it rendered at known blurs",
                        description="Render a sharp photograph of a scene through the paper's 25 mm camera at a "
                                    "sweep of known blurs and measure each render (blurlib.analysis.coverage.texture_rows): "
                                    "coverage, error and per-patch rank correlation, against the targets for a "
                                    "real scene.")
    sc.add_argument("photos", nargs="+", metavar="PHOTO",
                    help="a sharp photograph of the scene (an image file: grey or colour, 8 or 16 bit, or "
                         "floats in [0, 1]; 16-bit values below 1024/4096/16384 are read as 10/12/14-bit data, "
                         "with a warning), or an image bundled with scikit-image (moon, cell, brick, ...)")
    sc.add_argument("--sigmas", type=sigma_list, default=(0.5, 1.0, 1.5, 2.0, 3.0, 4.0), metavar="LIST",
                    help="the blurs to render (moment-matched sigma, px)")
    sc.add_argument("--psf", choices=("gaussian", "disc", "both"), default="both",
                    help="the PSF the renders are blurred by (a disc is a real lens' defocus)")
    sc.add_argument("--own-psf", action="store_true",
                    help="measure the disc renders with psf='disc' (default: the estimator's Gaussian model)")
    sc.add_argument("--lines", action="store_true", help="also use the line model (blur_map(lines=True))")
    sc.add_argument("--edges-only", action="store_true",
                    help="without the texture model (blur_map's default; the texture model is on here)")
    sc.add_argument("--jpeg", type=jpeg_quality, default=None, metavar="Q",
                    help="store each render as a JPEG of quality Q first, as a phone does")
    sc.add_argument("--noise-measured", action="store_true",
                    help="measure each render with noise= as blurlib.measure_noise reads it from still frames "
                         "(what to do with JPEG frames)")
    sc.add_argument("--sharpen", type=amount_radius, default=None, metavar="A,R",
                    help="sharpen each render first (unsharp mask of amount A, radius R px), as a phone does")
    sc.add_argument("--max-side", type=int_at_least(128), default=1024, metavar="PX",
                    help="use at most PX pixels of each side of the photograph, the centre (two of them "
                         "make one camera pixel)")
    sc.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help="seed of the sensor noise")
    sc.add_argument("--csv", metavar="FILE", default=None,
                    help="write every patch estimate (texture, psf, sigma, truth, patch, est, structured)")
    sc.set_defaults(func=run)


def run(args) -> int:
    check_csv(args.csv)
    for photo in args.photos:
        if photo in coverage.BUNDLED_TEXTURES and Path(photo).exists():
            say(f"warning: {photo!r} is the name of an image bundled with scikit-image, which is what is "
                 f"measured; for the file of that name write './{photo}'")
    psfs = ("gaussian", "disc") if args.psf == "both" else (args.psf,)
    setting = ("lines=True, " if args.lines else "") + ("texture=False" if args.edges_only else "texture=True")
    tables, failed = [], 0
    it = args.photos
    if args.progress and len(args.photos) > 1:

        it = tqdm(args.photos, desc="scene", unit="photo", leave=False, file=sys.stderr)
    for photo in it:
        try:
            tex = coverage.load_texture(photo, max_side=args.max_side)
            with warnings.catch_warnings():  # its bit depth is said once, above
                warnings.filterwarnings("ignore", message=r"image .* is 16-bit with values up to")
                df = coverage.texture_rows((photo,), args.sigmas, psfs, seed=args.seed, lines=args.lines,
                                           texture=not args.edges_only, own_psf=args.own_psf, jpeg=args.jpeg,
                                           measured_noise=args.noise_measured, sharpen=args.sharpen,
                                           max_side=args.max_side)
        except (TypeError, ValueError, OSError) as exc:
            if args.debug:
                raise
            say(f"error: {photo}: {one_line(exc)}")
            failed += 1
            continue
        tables.append(df)
        by_sigma, by_scene = coverage.scene_summary(df)
        n = int(df["patch"].max()) + 1
        side = int(coverage.PATCH * coverage.TEXELS_PER_PX)
        used = (tex.shape[1] // side * side, tex.shape[0] // side * side)
        print(f"{photo}: {used[0]} x {used[1]} px used (of {tex.shape[1]} x {tex.shape[0]}), "
              f"{n} patch{'es' if n != 1 else ''} of {coverage.PATCH} camera px ({side} px of the photograph); "
              f"blur_map({setting}"
              + (", psf='disc' on the disc renders" if args.own_psf and "disc" in psfs else "") + ")"
              + (f"; JPEG quality {args.jpeg}" if args.jpeg is not None else "")
              + ("; noise= measured" if args.noise_measured else "")
              + (f"; sharpened {args.sharpen[0]:g},{args.sharpen[1]:g}" if args.sharpen else ""))
        print(f"  {'psf':>8} {'sigma':>5} {'truth':>5} | {'finite':>6} {'median':>6} {'err':>6}")
        for _, r in by_sigma.iterrows():
            fin = "   nan" if not math.isfinite(r.finite) else f"{100 * r.finite:5.1f}%"
            err = "   nan" if not math.isfinite(r.err) else f"{100 * r.err:5.1f}%"
            print(f"  {r.psf:>8} {r.sigma:5.2f} {r.truth:5.2f} | {fin:>6} {r.median_est:6.2f} {err:>6}")
        for _, r in by_scene.iterrows():
            rho = (f"median {r.rho_median:.2f}, min {r.rho_min:.2f} over {r.n_patches} patches"
                   if r.n_patches else "no patch finite at 4 or more blurs")
            floor = f"{r.floor_px:.2f} px" if math.isfinite(r.floor_px) else "unknown"
            verdict = "meets" if r.meets else "misses"
            n_st = int(df[(df["psf"] == r.psf) & (df["sigma"] == df["sigma"].min())]["structured"].sum())
            where = (f"{100 * r.finite_structured:.0f} % on the {n_st} patches with a contrast above 4 grey levels"
                     if math.isfinite(r.finite_structured) else "no patch has a contrast above 4 grey levels")
            print(f"  {r.psf}: {100 * r.finite:.0f} % of the patch estimates finite ({where}), own floor {floor}; "
                  f"rank correlation with the blur {rho}\n"
                  f"    -> {verdict} the targets for a real scene (>= {100 * coverage.SCENE_FINITE:.0f} % "
                  f"finite, median rho >= {coverage.SCENE_RHO})")
    if args.csv is not None and tables:
        table = pd.concat(tables, ignore_index=True)
        atomic_write(Path(args.csv).expanduser(),
                      lambda fh: table.to_csv(fh, index=False, float_format="%.6g"), mode="w")
    if failed:
        if len(args.photos) > 1:
            say(f"error: {failed} of {len(args.photos)} photographs could not be measured")
        return EXIT_INPUT
    return EXIT_OK
