"""Blur, range and looming on the real fixed-focus approach (fpd-xp005, rep 1).

For every frame folder the data holds (img1, img2 in the repository's sample; img1-img3 in
the full set): :func:`blurlib.analysis.experiment.sequence_blur` with the sequence's own settings
(library defaults, or ``--psf``) over the central window (0.5, the documented choice; 1.0,
the whole frame, is reported beside it), then

* Spearman rho between the window blur (mean and median) and the thin-lens defocus
  |1/R - 1/R_f|, R_f = 56 mm (best focus near Z = -50), separately on the near side
  (Z = -52 ... -95, blur should grow as the camera approaches) and the far side
  (Z = -48 ... +20, blur should shrink as it approaches);
* range from blur on the near side, calibrated on one set of frames and tested on another
  (``--calibrate-on``, ``--test-on``; default img1 at even Z and img2 at odd Z, the split the
  repository's sample carries, which works on the full set too): the floor in quadrature,
  sigma^2 = sigma0^2 + (K |1/R - 1/R_f|)^2, fitted on the calibration set
  (:func:`blurlib.analysis.calibrate.range_from_blur_test`) and inverted for the test set (median and
  90th percentile of the relative range error); the straight line blur = K/R + b beside it;
* near-side looming with :func:`blurlib.analysis.experiment.looming_table`: the paper's form
  (L = dr/r), the finite-focus line (L = dr/(r + c_f), c_f = -b) and the corrected form
  (L = dc/(c + c_f) on c = sqrt(sigma^2 - sigma0^2), c_f = K/R_f), mean absolute error of the
  raw, moving-average and Kalman looming against the true looming per step, per sequence.

The targets of issue 11 are printed with the chosen window and statistic. Prints
everything, asserts nothing. Usage::

    .venv/bin/python scripts/real_frames_report.py [--root PATH] [--workers N]
        [--calibrate-on img1:even] [--test-on img2:odd] [--psf NAME]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd
from blurlib.analysis import calibrate
from blurlib.analysis.calibrate import fit_blur_vs_inverse_range, frame_set, select_side, spearman_by_side
from blurlib.io.datasets import fpd_xp005_frames, load_fpd_xp005
from blurlib.analysis.experiment import looming_table, sequence_blur

R_FOCUS_MM = 56.0
NEAR = (-95.0, -52.0)   # Z range (mm), inclusive
FAR = (-48.0, 20.0)
WINDOWS = (0.5, 1.0)
STATS = ("blur_mean", "blur_median")
CHOSEN_WINDOW = 0.5
#: The window median of the block blur: robust to the few blocks per frame that read a line
#: crossing or a junction, which move a mean of a few tens of blocks (notebook 07).
CHOSEN_STAT = "blur_median"
TARGETS = {"median_abs_rel_error": 0.01, "p90_abs_rel_error": 0.03, "rho": 0.99}


def side(df, name):
    """The rows of ``df`` on one side of focus (:func:`blurlib.analysis.calibrate.select_side`)."""
    return select_side(df, name, near=NEAR, far=FAR, column="z_mm")


def parse_set(text):
    """``"img1:even"`` -> ``("img1", "even")``; ``"img2"`` -> ``("img2", None)`` (every Z)."""
    name, _, parity = text.partition(":")
    if not name.startswith("img") or parity not in ("", "even", "odd", "all"):
        raise argparse.ArgumentTypeError(f"a frame set is imgN[:even|odd|all], got {text!r}")
    return name, (parity or None)


def measure(frames=None, windows=WINDOWS, root=None, workers=1, psf=None):
    """{window: DataFrame of every sequence} (``sequence``, ``z_mm`` added), and runtimes (s)."""
    out, times = {}, {}
    frames = frames or fpd_xp005_frames(root)
    settings = {"psf": psf} if psf else None
    for w in windows:
        parts = []
        for n in frames:
            seq = load_fpd_xp005(root, rep=1, frame=n)
            t0 = time.perf_counter()
            df = sequence_blur(seq, window=w, workers=workers, progress=False, settings=settings)
            times[(n, w)] = time.perf_counter() - t0
            parts.append(df.assign(sequence=f"img{n}", z_mm=np.asarray(seq.z_mm, float)))
        out[w] = pd.concat(parts, ignore_index=True)
    return out, times


def rho_table(results):
    """Spearman rho per window, sequence, side and stat (:func:`blurlib.analysis.calibrate.spearman_by_side`)."""
    parts = [spearman_by_side(g, R_FOCUS_MM, near=NEAR, far=FAR, stats=STATS).assign(window=w, sequence=name)
             for w, df in results.items() for name, g in df.groupby("sequence", sort=False)]
    return pd.concat(parts, ignore_index=True)


def split(df, cal_set, test_set):
    """The near-side calibration and test frames of one window's table."""
    near = side(df, "near")
    return (frame_set(near, sequence=cal_set[0], parity=cal_set[1]),
            frame_set(near, sequence=test_set[0], parity=test_set[1]))


def range_errors(df, stat, cal_set, test_set):
    """Quadrature calibration on ``cal_set``, inverted on ``test_set``; and the straight line."""
    cal_frames, test_frames = split(df, cal_set, test_set)
    quad, ranges = calibrate.range_from_blur_test(cal_frames, test_frames, side="near", stat=stat)
    line = fit_blur_vs_inverse_range(cal_frames["range_mm"], cal_frames[stat])
    e_line = np.abs(line.relative_range_error(test_frames["range_mm"], test_frames[stat]))
    summ = calibrate.range_error_summary(ranges.assign(sequence="test"))
    row = {"model": "quadrature", "median": summ["median_abs_rel_error"].iloc[0],
           "p90": summ["p90_abs_rel_error"].iloc[0], "n_inverted": int(summ["n_inverted"].iloc[0]),
           "n_test": len(test_frames), "n_calibration": len(cal_frames)}
    line_row = {"model": "straight line", "median": float(np.nanmedian(e_line)),
                "p90": float(np.nanquantile(e_line, 0.9)), "n_inverted": int(np.isfinite(e_line).sum()),
                "n_test": len(test_frames), "n_calibration": len(cal_frames)}
    return quad, line, pd.DataFrame([row, line_row]), ranges


def looming_errors(df, quad, line, stat="blur_mean"):
    """Near-side looming MAE per sequence and form (the three forms of docs/theory.md)."""
    rows = []
    for name, g in side(df, "near").groupby("sequence", sort=False):
        g = g.reset_index(drop=True).assign(blur_mean=g[stat].to_numpy())
        kw = {"ma_window": 15, "ma_mode": "centred"}
        tables = {"paper (offset 0)": looming_table(g, offset=0.0, **kw),
                  f"finite focus line (c_f={line.focus_offset_px:.3g})": looming_table(
                      g, offset=line.focus_offset_px, **kw),
                  f"corrected (c_f={quad.focus_offset_px:.3g}, s0={quad.floor_px:.3g})":
                      calibrate.corrected_looming_table(g, quad, **kw)}
        for form, lt in tables.items():
            row = {"sequence": name, "form": form}
            for f in ("raw", "ma", "kalman"):
                row[f"mae_{f}"] = float(np.nanmean(np.abs(lt[f"error_{f}"])))
            row["mean_true"] = float(np.nanmean(lt["looming_true"]))
            row["n_valid_frames"] = int(lt["blur_valid"].sum())
            rows.append(row)
    return pd.DataFrame(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=None,
                    help="fpd-xp005 folder (default: $BLURLIB_FPD_XP005, else the repository's data/fpd-xp005)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--calibrate-on", type=parse_set, default=("img1", "even"),
                    help="calibration frames, imgN[:even|odd|all] (default img1:even)")
    ap.add_argument("--test-on", type=parse_set, default=("img2", "odd"),
                    help="test frames, imgN[:even|odd|all] (default img2:odd)")
    ap.add_argument("--psf", default=None, help="estimator PSF model (default: the library's)")
    args = ap.parse_args(argv)
    pd.set_option("display.width", 160)
    pd.set_option("display.max_columns", 20)

    results, times = measure(root=args.root, workers=args.workers, psf=args.psf)
    print(f"== runtime (s per sequence, workers={args.workers}, psf={args.psf or 'default'})")
    for k, t in times.items():
        print(f"  img{k[0]} window={k[1]}: {t:.1f} s")
    print(f"  total: {sum(times.values()):.1f} s")

    print("\n== valid frames (finite blur_mean) and blocks")
    for w, df in results.items():
        for name, g in df.groupby("sequence", sort=False):
            print(f"  {name} window={w}: {int(g['blur_mean'].notna().sum())}/{len(g)} frames finite; "
                  f"median valid blocks {g['n_valid_blocks'].median():.0f} of {g['n_window_blocks'].iloc[0]}; "
                  f"frames with beyond-range blocks {int((g['n_beyond_range'] > 0).sum())}")

    rt = rho_table(results)
    print(f"\n== Spearman rho(blur, |1/R - 1/R_f|), R_f = {R_FOCUS_MM} mm; near Z {NEAR}, far Z {FAR}")
    print(rt.pivot_table(index=["window", "sequence"], columns=["side", "stat"], values="rho",
                         sort=False).round(4).to_string())
    print(rt.pivot_table(index=["window", "sequence"], columns="side", values="n_valid", aggfunc="min",
                         sort=False).to_string())

    cal_set, test_set = args.calibrate_on, args.test_on
    label = lambda s: f"{s[0]}:{s[1] or 'all'}"
    chosen = None
    for w in WINDOWS:
        for stat in STATS:
            quad, line, tab, ranges = range_errors(results[w], stat, cal_set, test_set)
            tag = " (chosen)" if (w, stat) == (CHOSEN_WINDOW, CHOSEN_STAT) else ""
            print(f"\n== range from blur, near side, window={w}, {stat}{tag}: calibrated on "
                  f"{label(cal_set)}, tested on {label(test_set)}")
            print(f"  quadrature: K = {quad.slope_px_mm:.2f} px mm, R_f = {quad.focus_mm:.2f} mm, "
                  f"sigma0 = {quad.floor_px:.3f} px, c_f = {quad.focus_offset_px:.3f} px, "
                  f"rms residual {quad.rms_residual_px:.3f} px ({quad.status})")
            print(f"  straight line: blur = {line.slope_px_mm:.1f} px mm / R + ({line.intercept_px:.3f} px)")
            print(tab.round(4).to_string(index=False))
            reasons = ranges["reason"].value_counts().to_dict()
            if set(reasons) != {"ok"}:
                print(f"  not inverted: { {k: v for k, v in reasons.items() if k != 'ok'} }")
            if tag:
                chosen = (quad, line, tab)

    quad, line, tab = chosen
    # does the error repeat at the same Z across exposures? (needs two folders with common Z)
    near = side(results[CHOSEN_WINDOW], "near")
    err = near.assign(e=quad.relative_range_error(near["range_mm"], near[CHOSEN_STAT], "near"))
    per_z = err.pivot_table(index="z_mm", columns="sequence", values="e")
    pairs = [(a, b) for i, a in enumerate(per_z.columns) for b in per_z.columns[i + 1:]
             if per_z[[a, b]].dropna().shape[0] > 5]
    if pairs:
        print(f"\n== the range error at the same Z in different exposures (window {CHOSEN_WINDOW}, {CHOSEN_STAT})")
        for a, b in pairs:
            d = per_z[[a, b]].dropna()
            print(f"  {a} vs {b}: correlation {np.corrcoef(d[a], d[b])[0, 1]:.3f} over {len(d)} Z; "
                  f"median |error| {d[a].abs().median():.4f} / {d[b].abs().median():.4f}, "
                  f"median |difference| {(d[a] - d[b]).abs().median():.4f}")
    q = tab.set_index("model").loc["quadrature"]
    rho_w = rt[rt["window"] == CHOSEN_WINDOW]
    print(f"\n== targets (window {CHOSEN_WINDOW}, {CHOSEN_STAT}, calibrated on {label(cal_set)}, "
          f"tested on {label(test_set)})")
    for key, value, goal in (("median |relative range error|", q["median"], TARGETS["median_abs_rel_error"]),
                             ("90th percentile", q["p90"], TARGETS["p90_abs_rel_error"])):
        print(f"  {key}: {value:.4f} (target <= {goal}): {'met' if value <= goal else 'NOT met'} "
              f"({int(q['n_inverted'])} of {int(q['n_test'])} test frames inverted)")
    for stat in STATS:
        for s in ("near", "far"):
            rho = rho_w[(rho_w["side"] == s) & (rho_w["stat"] == stat)]["rho"]
            print(f"  Spearman rho, {stat}, {s} side, lowest over the sequences: {rho.min():.4f} "
                  f"(target >= {TARGETS['rho']}): {'met' if rho.min() >= TARGETS['rho'] else 'NOT met'}")

    for w in WINDOWS:
        quad, line, _, _ = range_errors(results[w], "blur_mean", cal_set, test_set)
        print(f"\n== near-side looming, window={w}, blur_mean (calibrated on {label(cal_set)}), MA centred 15; "
              f"MAE vs true looming per step")
        print(looming_errors(results[w], quad, line).round(4).to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
