"""Study code the scripts share: measurements of the library that only ``scripts/`` run.

Not part of the package (a user never calls these); ``scripts/texture_table.py`` prints what
they measure, and ``tests/test_lines.py`` checks ``summarise_bars``. They use private
stages of the estimator on purpose (the line model's readings before pooling), so they may
change with it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

from blurlib.analysis.experiment import sequence_blur
from blurlib.estimate import BlockModel
from blurlib.estimate.edges import _measure_plane
from blurlib.estimate.lines import model as L
from blurlib.estimate.models import DISC
from blurlib.estimate.frame import prepare_frame
from blurlib.estimate.pipeline import _blur_map_impl
from blurlib.estimate.settings import settings_of
from blurlib.io.datasets import load_fpd_xp005


def summarise_bars(df: pd.DataFrame) -> pd.DataFrame:
    """Per (kind, sigma, width): median |est / sigma - 1| and fraction of finite blocks."""
    def agg(g):
        ok = np.isfinite(g["est"])
        rel = np.abs(g["est"][ok] / g["truth"][ok] - 1.0)
        return pd.Series({
            "err": float(np.median(rel)) if ok.any() else math.nan,
            "finite": float(ok.mean()),
            "n": int(len(g)),
            "ambiguous": float((g["status"] == "AMBIGUOUS").mean()),
        })

    return df.groupby(["kind", "sigma", "width"]).apply(agg, include_groups=False).reset_index()


#: fpd-xp005 focus range (mm) and the near/far z ranges of tests/test_real_frames.py.
FPD_FOCUS_MM = 56.0


FPD_SIDES = {"near": (-95, -52), "far": (-48, 20)}


def fpd_rho(frames=(1, 2, 3), workers: int = 2, lines: bool = False, texture: bool = False) -> pd.DataFrame:
    """Spearman rho of the window's mean blur with the defocus |1/R - 1/R_f| per side of
    focus on the fpd-xp005 frames (needs ``BLURLIB_FPD_XP005``), as tests/test_real_frames.py."""


    out = []
    for fr in frames:
        seq = load_fpd_xp005(frame=fr)
        df = sequence_blur(seq, window=0.5, progress=False, workers=workers,
                           settings={**(seq.settings or {}), "lines": lines, "texture": texture})
        z = np.asarray(seq.z_mm, float)
        for side, (lo, hi) in FPD_SIDES.items():
            sel = (z >= lo) & (z <= hi)
            d = np.abs(1 / df["range_mm"][sel] - 1 / FPD_FOCUS_MM)
            out.append({"frame": fr, "side": side,
                        "rho": float(spearmanr(df["blur_mean"][sel], d).statistic),
                        "n_valid_blocks_median": float(df["n_valid_blocks"][sel].median())})
    return pd.DataFrame(out)


def fpd_line_readings(z_values=(-48, -30, -10, 10), frame: int = 1, *, in_focus_width=None) -> pd.DataFrame:
    """Why the line model drops the fpd-xp005 far-side rho: the grid lines' own readings.

    For the frame nearest each ``z`` (mm) of the far side: the range (mm), the median blur
    of the STEP and LINE blocks of the central window (``blur_map(lines=True)``), and the
    median spacing ``d`` and ratio ``r`` of the finest level's bar readings (plane px; the
    estimator's own sums, recorded through the ``measure`` seam of the estimator), with every
    Gaussian and disc bar ``(sigma, w)`` that gives them (:func:`blurlib.estimate.lines.model.bar_solutions`).
    ``w_expected``: the grid line's width scaled from the first frame's Gaussian solution by
    the range (the lines narrow as the camera backs away), or from ``in_focus_width`` (px);
    ``gaussian_s_at_w_expected``: the Gaussian blur whose bar of that width has the measured
    spacing, and ``its_r`` the ratio such a bar would show.
    """

    seq = load_fpd_xp005(frame=frame)
    z = np.asarray(seq.z_mm, float)
    rng_mm = np.asarray(seq.range_mm, float)
    disc_bar, _ = L.model_profiles(DISC)
    rows, w0, r0 = [], in_focus_width, None
    for zq in z_values:
        i = int(np.argmin(np.abs(z - zq)))
        sums = []

        def measure(pl, scl, d, *a, **k):
            m = _measure_plane(pl, scl, d, *a, **k)
            # the finest default level (plane scales 1, 2, 4), not the line model's finer level
            if d == 0 and "line_pixels" in m and tuple(float(t) for t in scl) == (1.0, 2.0, 4.0):
                sums.append(L.measure_plane_lines(pl, scl, m["line_pixels"])[L.BAR])
            return m

        img = np.asarray(seq.frames[i])
        settings = settings_of({k: v for k, v in (seq.settings or {}).items() if k not in ("lines", "psf")},
                               "fpd_line_readings").replace(lines=True)
        bm = _blur_map_impl(prepare_frame(img), settings, measure)
        H, W = bm.sigma.shape
        win = np.zeros((H, W), bool)
        win[H // 4: 3 * H // 4, W // 4: 3 * W // 4] = True
        st = win & bm.valid & (bm.model == BlockModel.STEP)
        ln = win & bm.valid & (bm.model == BlockModel.LINE)
        m = sums[0]
        ok = (m["cnt"] >= 4) & (m["sden"] > 0)
        r = float(np.median(m["snum"][ok] / m["sden"][ok]))
        d = float(np.median(m["sd"][ok] / m["sden"][ok]))
        gs = L.bar_solutions(r, d)
        ds = L.bar_solutions(r, d, profile=disc_bar)
        if w0 is None and gs:
            w0, r0 = gs[0][1], rng_mm[i]
        elif r0 is None:
            r0 = rng_mm[i]
        w_exp = (w0 * r0 / rng_mm[i]) if w0 is not None else math.nan
        # the blur a Gaussian bar of the expected width needs for the measured spacing, and
        # the ratio it would then show
        s_w = r_w = math.nan
        if np.isfinite(w_exp):
            grid = np.geomspace(0.3, 6.0, 60)
            dd = np.array([L.bar_reading(s_, w_exp)[0] for s_ in grid])
            if dd.min() <= d <= dd.max():
                s_w = float(np.exp(np.interp(d, dd, np.log(grid))))
                r_w = L.bar_reading(s_w, w_exp)[1]
        rows.append({"z_mm": float(z[i]), "range_mm": float(rng_mm[i]),
                     "step_blur": float(np.median(bm.sigma[st])) if st.any() else math.nan,
                     "line_blur": float(np.median(bm.sigma[ln])) if ln.any() else math.nan,
                     "d": d, "r": r,
                     "gaussian_bars": "; ".join(f"s {a:.2f} w {b:.2f}" for a, b in gs) or "none",
                     "disc_bars": "; ".join(f"s {a:.2f} w {b:.2f}" for a, b in ds) or "none",
                     "w_expected": w_exp, "gaussian_s_at_w_expected": s_w, "its_r": r_w})
    return pd.DataFrame(rows)
