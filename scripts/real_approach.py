"""Issue 28's targets on the real fpd-xp005 frames: range from blur, the warning, the blur series.

    .venv/bin/python scripts/real_approach.py [--frames DIR] [--psf MODEL] [--statistic {mean,median}]
                                              [--fit {side,both}]

``--frames`` is a folder holding ``rep1/img1``, ``rep1/img2`` (and, in a full copy, ``img3`` and
the other positions): by default the repository's sample, data/fpd-xp005/img. The calibration
is always made on the sample's img1 frames (``blurlib calibrate``'s route,
``calibrate.calibrate_lens``); every other sequence found is a test. ``--statistic`` is the
window statistic of every frame's blur (``blurlib calibrate --statistic``): the mean (default,
the paper's) or the median, for the calibration, the tests and the approach alike. ``--fit``
is ``blurlib calibrate --fit``: the lens fitted to the near side of focus (default) or to both
sides. Prints, measures only.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np
import pandas as pd

from blurlib.analysis.calibrate import FRAME_RULES, blur_column, calibrate_lens, measure_frames, range_table
from blurlib.collision.filters import moving_average
from blurlib.collision.looming import collision_warning, true_looming
from blurlib.collision.monitor import warmed_up

ROOT = Path(__file__).resolve().parents[1]
OFFSET_MM = 106.1  # range = Z + 106.1 mm (data/README.md)
Z_RANGE = (-95.0, 20.0)
NEAR_Z = (-95.0, -52.0)  # issue 28's near side (R = 11 ... 54 mm), where its drop target is set


def frames_of(folder: Path):
    """(paths, z_mm) of a folder of XP005 frames, farthest first."""
    files = sorted(folder.glob("XP005_Z*.jpg"), key=lambda p: -float(re.search(r"Z(-?\d+)X", p.name).group(1)))
    z = np.array([float(re.search(r"Z(-?\d+)X", p.name).group(1)) for p in files])
    keep = (z >= Z_RANGE[0]) & (z <= Z_RANGE[1])  # the usable part of the sweep (data/fpd-xp005/README.md)
    return [f for f, k in zip(files, keep) if k], z[keep]


def drops(blur: np.ndarray) -> tuple[float, int]:
    """Largest frame-to-frame fall of the blur (fraction; <= 0: it never falls) and how many exceed 5 %."""
    b = blur[np.isfinite(blur)]
    if b.size < 2:
        return np.nan, 0
    fall = 1.0 - b[1:] / b[:-1]
    return float(fall.max()), int((fall > 0.05).sum())


def pct(fall: float) -> str:
    """A largest fall as the notes give it: "none" where the blur never falls."""
    return "none" if not fall > 0 else f"{100 * fall:.1f} %"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", default=str(ROOT / "data" / "fpd-xp005" / "img"))
    ap.add_argument("--psf", default="auto")
    ap.add_argument("--r-min", type=float, default=30.0)
    ap.add_argument("--ma-window", type=int, default=5)
    ap.add_argument("--fit", choices=("side", "both"), default="side",
                    help="fit the lens to the calibration frames on the near side of focus, or to both sides")
    ap.add_argument("--statistic", choices=("mean", "median"), default="mean",
                    help="the window statistic of each frame's blur")
    args = ap.parse_args()
    rules = dict(FRAME_RULES, statistic=args.statistic)
    col = blur_column(rules)
    cal_files, cal_z = frames_of(ROOT / "data" / "fpd-xp005" / "img" / "rep1" / "img1")
    cal, table = calibrate_lens(cal_files, cal_z + OFFSET_MM, psf=args.psf, fit=args.fit,
                                labels=[p.name for p in cal_files],
                                rules=rules)
    ln = cal.lens
    print(f"window statistic: {cal.statistic}; lens fitted on: {cal.fitted_on}")
    print(f"calibration on the sample's img1 ({len(cal_files)} frames, every second held out), psf={args.psf}: "
          f"{getattr(cal.psf, 'name', cal.psf)}; choice {cal.holdout.get('psf_choice')}")
    print(f"  K = {ln.slope_px_mm:.1f} px mm, R_f = {ln.focus_mm:.2f} mm, sigma0 = {ln.floor_px:.3f} px; "
          f"held-out img1 frames nearer than R_f: median {100 * cal.holdout['median_abs_rel_error']:.2f} %, "
          f"p90 {100 * cal.holdout['p90_abs_rel_error']:.2f} %")
    root = Path(args.frames)
    seqs = {}
    for folder in sorted(root.glob("rep*/img*")):
        files, z = frames_of(folder)
        if folder.resolve() == (ROOT / "data/fpd-xp005/img/rep1/img1").resolve() or not files:
            continue
        own = folder.resolve() == (ROOT / "data/fpd-xp005/img/rep1/img2").resolve()
        name = f"{folder.parent.name}/{folder.name}"
        # a full copy's rep1/img1 and rep1/img2 hold the sample's frames among the others
        note = {"rep1/img1": " (every Z: calibration frames among them)",
                "rep1/img2": " (every Z: the sample's test frames among them)"}.get(name, " (held out)")
        seqs[name + ("" if own else note)] = (files, z)
    if (root / "rep1" / "img1").resolve() != (ROOT / "data/fpd-xp005/img/rep1/img1").resolve():
        files, z = frames_of(root / "rep1" / "img1")
        keep = np.isin(z, cal_z, invert=True)  # img1's positions the sample does not hold
        seqs["rep1/img1 odd Z (held out)"] = ([f for f, k in zip(files, keep) if k], z[keep])
    print(f"\nrange from blur, frames nearer than R_f (sequences in {root}; the sample's rep1/img2 is the "
          "repository's test, the rest held out):")
    near_blur = {}
    for name, (files, z) in seqs.items():
        r = z + OFFSET_MM
        near = r < ln.focus_mm
        blur = measure_frames([f for f, k in zip(files, near) if k], cal.psf, rules=cal.rules)
        rt = range_table(blur, cal)
        e = ((rt["range_from_blur_mm"].to_numpy() - r[near]) / r[near])
        e = np.abs(e[np.isfinite(e)])
        g = blur[col].to_numpy(float)
        mx, n5 = drops(g)
        zn = z[near]
        mx52, n52 = drops(g[(zn >= NEAR_Z[0]) & (zn <= NEAR_Z[1])])
        near_blur[name] = (r[near], g)
        print(f"  {name:26s} {near.sum():3d} frames: median {100 * np.median(e):5.2f} %, p90 "
              f"{100 * np.quantile(e, 0.9):5.2f} %; largest blur drop {pct(mx)}, {n5} above 5 % "
              f"(Z {NEAR_Z[0]:g} ... {NEAR_Z[1]:g} only: {pct(mx52)}, {n52})")
    # the approach at 1 mm/frame: the sample's img1 and img2 near frames interleaved
    r1 = table.loc[table["range_mm"] < ln.focus_mm, ["range_mm", col]].rename(columns={col: "blur"})
    files2, z2 = frames_of(ROOT / "data" / "fpd-xp005" / "img" / "rep1" / "img2")
    n2 = z2 + OFFSET_MM < ln.focus_mm
    r2 = ((z2 + OFFSET_MM)[n2], measure_frames([f for f, k in zip(files2, n2) if k], cal.psf,
                                                rules=cal.rules)[col].to_numpy(float))
    if r2[0].size:
        a = pd.concat([r1, pd.DataFrame({"range_mm": r2[0], "blur": r2[1]})]).sort_values(
            "range_mm", ascending=False).reset_index(drop=True)
        mx, n5 = drops(a["blur"].to_numpy(float))
        mon = cal.monitor(1.0, args.r_min, ma_window=args.ma_window)
        states = [mon.update_cue(float(b)) for b in a["blur"]]
        warn = np.array([s.warning for s in states])
        warm = np.array([s.warming_up for s in states])
        true_raw = true_looming(a["range_mm"].to_numpy())
        true_ma = moving_average(true_raw, args.ma_window, mode="trailing")
        true_warn = collision_warning(true_ma, 1.0, args.r_min) & warmed_up(true_raw, args.ma_window)
        first = int(np.argmax(warn)) if warn.any() else None
        tfirst = int(np.argmax(true_warn))
        stays = bool(first is not None and warn[first:].all())
        print(f"\napproach img1+img2 interleaved (1 mm/frame, {len(a)} frames, {a.range_mm.iloc[0]:.1f} -> "
              f"{a.range_mm.iloc[-1]:.1f} mm), R_min {args.r_min:g} mm, MA window {args.ma_window}:")
        print(f"  warning first fires at frame {first} ({a.range_mm.iloc[first]:.1f} mm); the same filter on the "
              f"true looming at frame {tfirst} ({a.range_mm.iloc[tfirst]:.1f} mm): {first - tfirst:+d} frames; "
              f"stays on to the end: {stays}")
        off = a["range_mm"].to_numpy()[first:][~warn[first:]] if first is not None else np.array([])
        if off.size:
            print(f"  off after it first fires at {off.size} frames: "
                  + ", ".join(f"{x:.1f}" for x in off) + " mm")
        print(f"  warnings while warming up: {int((warn & warm).sum())} (frames warming up: {int(warm.sum())}); "
              f"largest blur drop {pct(mx)}, {n5} above 5 %")


if __name__ == "__main__":
    main()
