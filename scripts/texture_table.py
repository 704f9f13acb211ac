"""Coverage and accuracy of blur_map on bars, gratings, natural textures and the real frames.

Prints the tables of the issue on thin lines and texture (see blurlib/analysis/coverage.py for how each
input is made and scored) and the targets beside the measured values:

* bars and gratings, w >= max(sigma/2, 2) px, sigma 0.5-4 px: median relative error <= 10 %
  and >= 80 % of the blocks on the structure finite, in every (sigma, w) cell;
* natural textures (scikit-image's bundled images through blurlib.simulate.camera, Gaussian and disc
  PSFs), 64 x 64 patches: >= 80 % finite, median relative error <= 15 %, monotone in sigma;
  development images and held-out images separately (nothing is chosen on the held-out ones);
* per-patch rank correlation of blur with the true blur over the sweep (the stand-in for a
  real focal sweep the project does not have): >= 0.9, and >= 80 % finite;
* fpd-xp005 (when BLURLIB_FPD_XP005 is set): Spearman rho per side of focus, >= 0.99.

and the evidence behind what the line model cannot do (docs/lines_and_texture.md): the
Cramer-Rao bound of a block on each grating cell (``bound``), random-phase textures of each
spectral slope (``spectrum``) and the fpd-xp005 grid lines' own readings (``fpd-lines``).
``--psf disc`` draws the bars and gratings with the defocus disc and inverts them with
``psf="disc"``. ``--texture on|off|both`` runs the textures, spectrum and real sections with
``blur_map(texture=...)`` (the texture model, docs/lines_and_texture.md "The texture model");
``--texture-own-psf`` also measures the disc renders with ``psf="disc"``;
``--texture-tables`` prints the texture model's tables and how much they depend on the slope;
``--jpeg Q`` stores each texture render as a JPEG of quality Q before it is measured;
``--measured-noise`` measures each render with ``noise=`` what ``blurlib.measure_noise`` reads
from it and four more still frames of the same scene (docs/own-camera.md, "JPEG frames");
``--sharpen A,R`` sharpens each render first (an unsharp mask of amount A and radius R px, as
a phone's processing does; before any JPEG); ``--images a,b`` measures those images (bundled
names such as ``coverage.MORE_TEXTURES``, or your own files) instead of the two sets.

Usage::

    .venv/bin/python scripts/texture_table.py [--quick] [--no-real] [--only SECTION] [--psf both]
    .venv/bin/python scripts/texture_table.py --lines off --texture both --texture-own-psf --texture-tables

This measures and prints; it asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
import pandas as pd

from blurlib.analysis import coverage as cov

import studies  # scripts/studies.py: the study code only the scripts use
from blurlib.cli._args import amount_radius as _amount_radius


def _pct(x) -> str:
    return "   nan" if not np.isfinite(x) else f"{100 * x:5.1f}%"


def bars(quick: bool, lines: bool, psf: str = "gaussian", texture: bool = False) -> None:
    sig = (0.5, 1.0, 2.0, 4.0) if quick else (0.5, 1.0, 2.0, 3.0, 4.0)
    wid = (2.0, 4.0, 8.0) if quick else (2.0, 3.0, 4.0, 6.0, 8.0)
    df = cov.bar_grating_rows(sig, wid, repeats=2 if quick else 4, lines=lines, psf=psf, texture=texture)
    s = studies.summarise_bars(df)
    print(f"\n## (a) bars and gratings blurred by the {psf} PSF, blur_map(psf={psf!r}, lines={lines}, texture={texture}): "
          "block estimates on the structure")
    print(f"{'kind':>8} {'sigma':>5} {'w':>4} | {'err':>6} {'finite':>6} {'ambig':>6} {'n':>4}")
    for _, r in s.iterrows():
        print(f"{r.kind:>8} {r.sigma:5.1f} {r.width:4.0f} | {_pct(r.err):>6} {_pct(r.finite):>6} "
              f"{_pct(r.ambiguous):>6} {int(r.n):4d}")
    if "model" in df:
        fin = df[np.isfinite(df["est"])]
        print("models used by finite blocks:", fin["model"].value_counts().to_dict())
    for kind, g in s.groupby("kind"):
        print(f"{kind}: worst cell err {_pct(g['err'].max())} (target <= 10 %), "
              f"lowest finite {_pct(g['finite'].min())} (target >= 80 %); "
              f"cells meeting both: {int(((g['err'] <= 0.10) & (g['finite'] >= 0.8)).sum())}/{len(g)}")


def bound() -> None:
    g = cov.grating_bound()
    print("\n## (a') gratings: Cramer-Rao bound of one 16x16 block (relative std of sigma; the blur is "
          "in the harmonics' ratios only)")
    print(f"{'sigma':>5} {'w':>4} | {'a1':>8} {'a3':>8} {'harm':>4} {'crb':>8}")
    for _, r in g.iterrows():
        print(f"{r.sigma:5.1f} {r.width:4.0f} | {r.a1:8.3g} {r.a3:8.3g} {int(r.harmonics):4d} {r.crb:8.3g}")
    ok = g["crb"] <= 0.1
    print(f"cells a block can measure to <= 10 % std at best: {int(ok.sum())}/{len(g)}: "
          + ", ".join(f"({r.sigma:g}, {r.width:g})" for _, r in g[ok].iterrows()))


def spectrum(quick: bool, lines: bool, texture: bool = False) -> None:
    betas = (1.5, 2.0, 3.0) if quick else (1.0, 1.5, 2.0, 2.5, 3.0)
    df = cov.random_texture_rows(betas, lines=lines, texture=texture)
    print(f"\n## (b') random-phase textures of power spectrum f^-beta (no edges), lines={lines}, "
          f"texture={texture}: median estimate / sigma")
    for b, g in df.groupby("beta"):
        print(f"  beta {b:3.1f}: " + " | ".join(
            f"sigma {r.sigma:g}: x{r.read_factor:4.2f} ({_pct(r.finite)} finite)"
            + (f", TEXTURE blocks x{r.read_factor_texture:4.2f} ({_pct(r.texture_share)})" if texture else "")
            for _, r in g.iterrows()))
    names = cov.DEV_TEXTURES + cov.HELD_OUT_TEXTURES
    print("  spectral slope beta of the scikit-image textures (1-6 camera px scales): "
          + ", ".join(f"{n} {cov.spectral_slope(cov.load_texture(n)):.2f}" for n in names))


def fpd_lines() -> None:
    if not os.environ.get("BLURLIB_FPD_XP005"):
        print("\n## (c') fpd-xp005 grid lines: BLURLIB_FPD_XP005 not set, skipped")
        return
    df = studies.fpd_line_readings((-48, -30, -10, 0, 10, 20))
    print("\n## (c') fpd-xp005 far side, the grid lines' readings at the finest level (d, r) and the bars "
          "that fit them (plane px)")
    with pd.option_context("display.width", 250, "display.max_colwidth", 60):
        print(df.to_string(index=False, float_format=lambda x: f"{x:.2f}"))


def textures(quick: bool, lines: bool, texture: bool = False, own_psf: bool = False, jpeg=None,
             measured_noise: bool = False, sharpen=None, images=None) -> None:
    sig = (0.5, 1.0, 2.0, 4.0) if quick else (0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
    sets = ((("development", cov.DEV_TEXTURES), ("held out", cov.HELD_OUT_TEXTURES)) if images is None
            else (("given", tuple(images)),))
    for label, names in sets:
        if quick:
            names = names[:2]
        df = cov.texture_rows(names, sig, psfs=("disc",) if own_psf else ("gaussian", "disc"), lines=lines,
                              texture=texture, own_psf=own_psf, jpeg=jpeg, measured_noise=measured_noise,
                              sharpen=sharpen)
        print(f"\n## (b) natural textures, {label}: {', '.join(names)}; 64x64 patches, lines={lines}, "
              f"texture={texture}" + (", disc renders measured with psf='disc'" if own_psf else "")
              + (f", each render stored as JPEG quality {jpeg}" if jpeg is not None else "")
              + (", noise= measured from 5 still frames" if measured_noise else "")
              + (f", sharpened (amount {sharpen[0]:g}, radius {sharpen[1]:g} px)" if sharpen else ""))
        s = cov.summarise_textures(df)
        print(f"{'psf':>8} {'sigma':>5} {'truth':>5} | {'finite':>6} {'fin.str':>7} {'err':>6} {'median':>6}")
        for _, r in s.iterrows():
            print(f"{r.psf:>8} {r.sigma:5.1f} {r.truth:5.2f} | {_pct(r.finite):>6} "
                  f"{_pct(r.finite_structured):>7} {_pct(r.err):>6} {r.median_est:6.2f}")
        for psf, g in s.groupby("psf"):
            mono = bool(np.all(np.diff(g.sort_values("sigma")["median_est"].to_numpy()) > 0))
            print(f"{psf}: lowest finite {_pct(g['finite'].min())} (target >= 80 %), worst err "
                  f"{_pct(g['err'].max())} (target <= 15 %), median estimate monotone in sigma: {mono}")
        per = cov.summarise_textures(df, by=("texture", "psf"))
        print("per texture (all sigmas):")
        for _, r in per.iterrows():
            print(f"  {r.texture:>10} {r.psf:>8}: finite {_pct(r.finite)}, err {_pct(r.err)}")
        fl = cov.scene_floor(df)
        print("each patch's own floor taken out, measured on its other sigmas with their true blur (an "
              "oracle; docs/lines_and_texture.md, 'Small blur: the scene's own floor'): err raw -> "
              "corrected, median floor (px)")
        for (psf, sg), g in fl.groupby(["psf", "sigma"]):
            ok = np.isfinite(g["floor"])
            raw = np.median(np.abs(g["est"][ok] / g["truth"][ok] - 1.0)) if ok.any() else math.nan
            cor = np.median(np.abs(g["est_corrected"][ok] / g["truth"][ok] - 1.0)) if ok.any() else math.nan
            print(f"  {psf:>8} {sg:4.1f}: {_pct(raw)} -> {_pct(cor)}, floor {np.median(g['floor'][ok]):.2f} "
                  f"({int(ok.sum())} patches)")
        rc = cov.patch_rank_correlation(df)
        print("per-patch rank correlation with the true blur over the sweep "
              "(stand-in for real scenes; target rho >= 0.9 and >= 80 % finite):")
        for _, r in rc.iterrows():
            print(f"  {r.texture:>10} {r.psf:>8}: finite {_pct(r.finite)}, rho median "
                  f"{r.rho_median:5.2f}, min {r.rho_min:5.2f} over {r.n_patches} patches")


def real(quick: bool, lines: bool, texture: bool = False) -> None:
    if not os.environ.get("BLURLIB_FPD_XP005"):
        print("\n## (c) fpd-xp005: BLURLIB_FPD_XP005 not set, skipped")
        return
    df = studies.fpd_rho(frames=(1,) if quick else (1, 2, 3), lines=lines, texture=texture)
    print(f"\n## (c) fpd-xp005: Spearman rho of mean blur with |1/R - 1/R_f| (target >= 0.99), lines={lines}, "
          f"texture={texture}")
    with pd.option_context("display.width", 120):
        print(df.to_string(index=False, float_format=lambda x: f"{x:.4f}"))


def texture_tables() -> None:
    from blurlib.estimate import DISC, GAUSSIAN
    from blurlib.estimate.texture import model as tx

    for model in (GAUSSIAN, DISC):
        tabs = tx.texture_tables(model, tx.default_levels(model))
        print(f"\n## (t) texture tables, psf={model.name}: q per level and the reading of each slope's own "
              f"ratio / the table's sigma (betas {tx.TABLE_BETAS})")
        for tb in tabs:
            dep = tb.beta_dependence()
            print(f"level on plane {tb.depth} (plane scales {tb.scales}): sigma {tb.sigma[0]:.2f}-{tb.sigma[-1]:.2f} px")
            for i in range(0, tb.sigma.size, 3):
                print(f"  sigma {tb.sigma[i]:6.2f}: q {tb.q[i]:.3f}, block spread {_pct(tb.spread[i])}, by beta "
                      + " ".join(f"{v:5.3f}" for v in dep[:, i]))
            sel = (tb.sigma >= 0.5) & (tb.sigma <= 8.0) & (tb.spread < tx.TEXTURE_MAX_EPS)
            dev = np.nanmax(np.abs(dep[:, sel] - 1.0)) if sel.any() else np.nan
            print(f"  largest beta dependence where the level is used (sigma 0.5-8, spread <= "
                  f"{tx.TEXTURE_MAX_EPS:.0%}): {_pct(dev)}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer sigmas, widths and images")
    ap.add_argument("--no-real", action="store_true", help="skip the fpd-xp005 frames")
    ap.add_argument("--only", choices=("bars", "bound", "textures", "spectrum", "real", "fpd-lines"),
                    help="one section only")
    ap.add_argument("--psf", choices=("gaussian", "disc", "both"), default="gaussian",
                    help="PSF of the bars and gratings and of the estimator (section bars)")
    ap.add_argument("--lines", choices=("on", "off", "both"), default="both",
                    help="blur_map(lines=...): after (on), before (off) or both (default)")
    ap.add_argument("--texture", choices=("on", "off", "both"), default="off",
                    help="blur_map(texture=...) in the bars, textures, spectrum and real sections: the "
                         "texture model (docs/lines_and_texture.md, 'The texture model'); default off")
    ap.add_argument("--texture-own-psf", action="store_true",
                    help="also measure the disc-rendered textures with psf='disc' (section textures)")
    ap.add_argument("--jpeg", type=int, default=None, metavar="Q",
                    help="store each texture render as a JPEG of quality Q before measuring it (a phone's "
                         "frames are JPEG): the textures section only")
    ap.add_argument("--measured-noise", action="store_true",
                    help="measure each texture render with noise= the camera's noise, measured from it and four "
                         "more still frames (blurlib.measure_noise): the textures section only")
    ap.add_argument("--sharpen", type=_amount_radius, default=None, metavar="A,R",
                    help="sharpen each texture render first: an unsharp mask of amount A, radius R px (a phone's "
                         "processing; before any --jpeg): the textures section only")
    ap.add_argument("--images", type=lambda t: tuple(v for v in t.split(",") if v), default=None, metavar="LIST",
                    help="comma-separated images (bundled names, e.g. coverage.MORE_TEXTURES, or image files) "
                         "instead of the development and held-out sets: the textures section only")
    ap.add_argument("--texture-tables", action="store_true",
                    help="print the texture model's tables: q per level and how much they depend on beta")
    args = ap.parse_args(argv)
    if args.jpeg is not None and not 1 <= args.jpeg <= 100:
        ap.error(f"--jpeg must be a quality 1-100, got {args.jpeg}")
    t = time.perf_counter()
    if args.texture_tables:
        texture_tables()
    onoff = {"on": (True,), "off": (False,), "both": (False, True)}
    for lines in onoff[args.lines]:
        for texture in onoff[args.texture]:
            if args.only in (None, "bars"):
                for psf in (("gaussian", "disc") if args.psf == "both" else (args.psf,)):
                    bars(args.quick, lines, psf, texture)
            if args.only in (None, "textures"):
                textures(args.quick, lines, texture, jpeg=args.jpeg, measured_noise=args.measured_noise,
                         sharpen=args.sharpen, images=args.images)
                if args.texture_own_psf:
                    textures(args.quick, lines, texture, own_psf=True, jpeg=args.jpeg,
                             measured_noise=args.measured_noise, sharpen=args.sharpen, images=args.images)
            if args.only in (None, "spectrum"):
                spectrum(args.quick, lines, texture)
            if args.only in (None, "real") and not args.no_real:
                real(args.quick, lines, texture)
    if args.only in (None, "bound"):
        bound()
    if args.only in (None, "fpd-lines") and not args.no_real:
        fpd_lines()
    print(f"\n# {time.perf_counter() - t:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
