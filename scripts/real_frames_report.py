"""Blur, range and looming on the real fixed-focus approach (fpd-xp005, rep 1).

For every frame folder the data holds (img1, img2 in the repository's sample; img1-img3 in
the full set): :func:`blurlib.experiment.sequence_blur` with the sequence's own
settings (library defaults) over the central window (0.5, the documented choice; 1.0, the
whole frame, is reported beside it), then

* Spearman rho between the window blur (mean and median) and the thin-lens defocus
  |1/R - 1/R_f|, R_f = 56 mm (best focus near Z = -50), separately on the near side
  (Z = -52 ... -95, blur should grow as the camera approaches) and the far side
  (Z = -48 ... +20, blur should shrink as it approaches);
* range from blur on the near side: blur = K (1/R - 1/R_f) written as blur = K/R + b, fitted
  by least squares on img1, inverted for the other folders (median relative range error);
* near-side looming with :func:`blurlib.experiment.looming_table`, the paper's form
  (offset 0, L = dr/r) and the finite-focus form (offset c_f = -b, L = dr/(r + c_f)),
  mean absolute error of the raw, moving-average and Kalman looming against the true
  looming per step.

Prints everything, asserts nothing. Usage::

    .venv/bin/python scripts/real_frames_report.py [--root PATH] [--workers N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd
from blurlib.calibrate import fit_blur_vs_inverse_range, select_side, spearman_by_side
from blurlib.datasets import fpd_xp005_frames, load_fpd_xp005
from blurlib.experiment import looming_table, sequence_blur

R_FOCUS_MM = 56.0
NEAR = (-95.0, -52.0)   # Z range (mm), inclusive
FAR = (-48.0, 20.0)
WINDOWS = (0.5, 1.0)
CHOSEN_WINDOW = 0.5


def side(df, name):
    """The rows of ``df`` on one side of focus (:func:`blurlib.calibrate.select_side`)."""
    return select_side(df, name, near=NEAR, far=FAR, column="z_mm")


def measure(frames=None, windows=WINDOWS, root=None, workers=1):
    """{(frame, window): DataFrame} with a ``z_mm`` column added, and runtimes (s).

    ``frames=None``: every frame folder the data holds (:func:`blurlib.datasets.fpd_xp005_frames`).
    """
    out, times = {}, {}
    frames = frames or fpd_xp005_frames(root)
    for n in frames:
        seq = load_fpd_xp005(root, rep=1, frame=n)
        for w in windows:
            t0 = time.perf_counter()
            df = sequence_blur(seq, window=w, workers=workers, progress=False)
            times[(n, w)] = time.perf_counter() - t0
            df["z_mm"] = np.asarray(seq.z_mm, float)
            out[(n, w)] = df
    return out, times


def rho_table(results):
    """Spearman rho per window, frame, side and stat (:func:`blurlib.calibrate.spearman_by_side`)."""
    parts = [spearman_by_side(df, R_FOCUS_MM, near=NEAR, far=FAR).assign(window=w, frame=f"img{n}")
             for (n, w), df in results.items()]
    return pd.concat(parts, ignore_index=True)


def calibrate(df, stat="blur_mean"):
    """Near-side least squares blur = K / R + b (:func:`blurlib.calibrate.fit_blur_vs_inverse_range`)."""
    near = side(df, "near")
    return fit_blur_vs_inverse_range(near["range_mm"], near[stat])


def _frames(results):
    return sorted({n for n, _ in results})


def range_errors(results, window, stat="blur_mean"):
    """Calibrate on the first frame's near side, invert on the others: median |relative error|."""
    frames = _frames(results)
    cal = calibrate(results[(frames[0], window)], stat)
    rows = []
    for n in frames[1:]:
        near = side(results[(n, window)], "near")
        rel = np.abs(cal.relative_range_error(near["range_mm"], near[stat]))
        rows.append({"frame": f"img{n}", "median_rel_error": float(np.nanmedian(rel)),
                     "n_inverted": int(np.isfinite(rel).sum()), "n_frames": len(near)})
    return cal, pd.DataFrame(rows)


def near_looming(df, offset):
    """looming_table on the near side only (approach order), MA centred, window 15."""
    return looming_table(side(df, "near"), ma_window=15, ma_mode="centred", offset=offset)


def looming_errors(results, window, cf):
    rows = []
    frames = _frames(results)
    for n in frames:
        for form, off in (("paper (offset 0)", 0.0), (f"finite focus (c_f={cf:.3g})", cf)):
            lt = near_looming(results[(n, window)], off)
            row = {"frame": f"img{n}", "form": form}
            for f in ("raw", "ma", "kalman"):
                row[f"mae_{f}"] = float(np.nanmean(np.abs(lt[f"error_{f}"])))
            row["mean_true"] = float(np.nanmean(lt["looming_true"]))
            row["n_valid_frames"] = int(lt["blur_valid"].sum())
            rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=None, help="fpd-xp005 folder (default: $BLURLIB_FPD_XP005, else the repository's data/fpd-xp005)")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    pd.set_option("display.width", 160)
    pd.set_option("display.max_columns", 20)

    results, times = measure(root=args.root, workers=args.workers)
    print("== runtime (s per sequence, workers=%d)" % args.workers)
    for k, t in times.items():
        print(f"  img{k[0]} window={k[1]}: {t:.1f} s")
    print(f"  total: {sum(times.values()):.1f} s")

    print("\n== valid frames (finite blur_mean) and blocks")
    for (n, w), df in results.items():
        fin = np.isfinite(df["blur_mean"]).sum()
        print(f"  img{n} window={w}: {fin}/{len(df)} frames finite; median valid blocks "
              f"{df['n_valid_blocks'].median():.0f} of {df['n_window_blocks'].iloc[0]}; "
              f"frames with beyond-range blocks {int((df['n_beyond_range'] > 0).sum())}")

    rt = rho_table(results)
    print(f"\n== Spearman rho(blur, |1/R - 1/R_f|), R_f = {R_FOCUS_MM} mm; near Z {NEAR}, far Z {FAR}")
    piv = rt.pivot_table(index=["window", "frame"], columns=["side", "stat"], values="rho")
    print(piv.round(3).to_string())
    print(rt.pivot_table(index=["window", "frame"], columns="side", values="n_valid", aggfunc="min").to_string())

    for w in WINDOWS:
        for stat in ("blur_mean", "blur_median"):
            cal, re = range_errors(results, w, stat)
            tag = " (chosen)" if w == CHOSEN_WINDOW else ""
            print(f"\n== range from blur, window={w}{tag}, {stat}: calibrated on img1 near side: "
                  f"blur = {cal.slope_px_mm:.1f} mm px / R + ({cal.intercept_px:.3f} px); K(1/R-1/R_f) "
                  f"form gives R_f = {cal.implied_focus_mm:.1f} mm; c_f = {cal.focus_offset_px:.3f} px")
            print(re.round(3).to_string(index=False))

    for w in WINDOWS:
        cal, _ = range_errors(results, w, "blur_mean")
        print(f"\n== near-side looming, window={w}, blur_mean, MA centred 15; MAE vs true looming per step")
        print(looming_errors(results, w, cal.focus_offset_px).round(4).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
