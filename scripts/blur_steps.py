"""Why the fpd-xp005 blur series steps at large blur: per-level readings, ESF fits, window statistics.

    .venv/bin/python scripts/blur_steps.py [--frames DIR] [--psf-file FILE] [--synthetic DIR]
                                           [--report levels,profile,stats,synthetic] [--noise DN]

Measures and prints; changes nothing and asserts nothing (docs/notes/2026-12-24-real-approach-steps.md
reads its output). ``--frames`` is a folder holding ``rep1/img1`` (and ``img2``, ``img3``): by
default the repository's sample, data/fpd-xp005/img; a full copy (``make data-real``) adds the
held-out exposures and positions. The calibration is always made on the sample's img1 frames, every
second frame held out, as ``scripts/real_approach.py`` and ``blurlib calibrate`` do; the measured
PSF is measured on its calibration frames (``measure_psf``), or read from ``--psf-file`` (a
``save_psf`` file; tables beside it with the suffix ``.npz`` are loaded when present).

Reports:

- ``levels``: for the frames at 15-22 mm, per PSF model, the window's mean and median blur, its
  blocks grouped by the level that weighs most in their blend (``level: blocks @ median reading``),
  the median of each block's reading over an ESF fit of the same block
  (:func:`blurlib.estimate.psf_measure.fit_edges`' patch fit; fits with a residual <= 0.05 and a
  contrast >= 0.2 only), and the blocks no level at or coarser than the one centred on their
  reading (``LEVEL_CENTRE * sigma_a`` nearest the reading) measured ("unconfirmed");
- ``profile``: the luminance profile across the best-fitting edge of a frame near 17 mm: where
  its gradient peaks against its 50 % point, and how far its 10 % and 90 % points lie on each side;
  then that profile drawn as a straight edge (white noise of the frame's level, 8-bit, four offsets
  to the block grid) and measured as the frames are;
- ``stats``: issue 28's targets (range from blur on frames not used to calibrate, the largest
  frame-to-frame drop of the blur on the near side, the warning on the interleaved approach) with
  the window's blur taken as the monitor takes it (the mean of its valid blocks) and three
  alternatives: the median, and either without the unconfirmed blocks;
- ``synthetic``: the same four statistics on straight edges the measured model draws (8-bit, noise,
  four offsets to the block grid; the tables' own check) and on a rendered approach with a known PSF
  (``--synthetic``, default data/synthetic/25mm/test1 from ``make data``), against its truth.

The per-level readings are taken from inside :func:`blurlib.blur_map` (the blend's inputs, by
wrapping ``pipeline._blend_levels`` for the duration of a call): every number is the estimator's own.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from blurlib.analysis.calibrate import FRAME_RULES, LensCalibration, fit_blur_quadrature
from blurlib.collision.filters import moving_average
from blurlib.collision.looming import collision_warning, true_looming
from blurlib.collision.monitor import warmed_up
from blurlib.estimate import blur_map, pipeline
from blurlib.estimate.blurmap import BlockStatus
from blurlib.estimate.luminance import as_luminance
from blurlib.estimate.psf_measure import _fit_patch, load_psf, measure_psf
from blurlib.estimate.psf_tables import load_tables
from blurlib.estimate.scales import LEVEL_CENTRE
from blurlib.io.datasets import read_image

ROOT = Path(__file__).resolve().parents[1]
OFFSET_MM = 106.1  # range = Z + 106.1 mm (data/README.md)
NEAR_Z = (-52, -95)  # the near side of focus (issue 28): R = 54 -> 11 mm
STATS = (("mean", False), ("median", False), ("mean", True), ("median", True))


# --- the estimator's own per-level readings ------------------------------------------------------
@contextmanager
def _spy():
    """Record the per-level readings and blend weights ``blur_map`` hands its blend."""
    got = {}
    orig = pipeline._blend_levels

    def spy(readings, pairs, *a, **k):
        w, blended, misfit = orig(readings, pairs, *a, **k)
        got.update(est=np.stack([r.est for r in readings]), w=np.asarray(w), pairs=tuple(pairs))
        return w, blended, misfit

    pipeline._blend_levels = spy
    try:
        yield got
    finally:
        pipeline._blend_levels = orig


#: Estimator settings every map is measured with (``--noise`` sets ``noise``).
SETTINGS: dict = {}


def measure(img, psf) -> dict:
    """One frame's map and its per-level readings (window: the central half, as the monitor's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with _spy() as got:
            bm = blur_map(img, psf=psf, **SETTINGS)
    win = bm.block_mask(FRAME_RULES["window"])
    return dict(bm=bm, win=win, est=got["est"], w=got["w"], pairs=got["pairs"])


def unconfirmed(m: dict) -> np.ndarray:
    """Valid blocks that no level at or coarser than the one centred on their reading measured."""
    bm = m["bm"]
    a = np.array([p[0] for p in m["pairs"]])
    s = bm.sigma.ravel()
    out = np.zeros(s.size, bool)
    for i in np.nonzero(bm.valid.ravel())[0]:
        c = int(np.argmin(np.abs(np.log(s[i]) - np.log(LEVEL_CENTRE * a))))
        out[i] = not np.isfinite(m["est"][c:, i]).any()
    return out.reshape(bm.sigma.shape)


def window_value(m: dict, stat: str, drop_unconfirmed: bool) -> float:
    """The window's blur under a statistic, with the monitor's frame rules (FRAME_RULES)."""
    bm = m["bm"]
    keep = m["win"] & bm.valid
    if drop_unconfirmed:
        keep &= ~unconfirmed(m)
    v = bm.sigma[keep]
    beyond = int((bm.status[m["win"]] == BlockStatus.BEYOND_RANGE).sum())
    if v.size < FRAME_RULES["min_valid_blocks"] or beyond > FRAME_RULES["max_beyond_fraction"] * (v.size + beyond):
        return math.nan
    return float(np.mean(v) if stat == "mean" else np.median(v))


# --- frames -----------------------------------------------------------------------------------------
def frames_of(folder: Path) -> dict:
    """{Z (mm): path} of a folder of XP005 frames."""
    return {int(re.search(r"Z(-?\d+)X", p.name).group(1)): p for p in folder.glob("XP005_Z*.jpg")}


def drops(b) -> tuple[float, int]:
    """Largest frame-to-frame fall of a blur series (%) and how many exceed 5 %."""
    b = np.asarray(b, float)
    b = b[np.isfinite(b)]
    if b.size < 2:
        return math.nan, 0
    f = 1.0 - b[1:] / b[:-1]
    return 100.0 * float(f.max()), int((f > 0.05).sum())


def _label(psf) -> str:
    return getattr(psf, "name", psf)


# --- reports ----------------------------------------------------------------------------------------
def report_levels(seqs, models, cache):
    print("\n# levels: frames at 15-22 mm; blocks grouped by the level weighing most (sigma_a: blocks @ median px)")
    for seq in [s for s in ("img1", "img2") if s in seqs]:
        for z in sorted((z for z in seqs[seq] if 15 <= z + OFFSET_MM <= 22), reverse=True):
            lum = as_luminance(read_image(seqs[seq][z]))[0]
            print(f"{seq} R {z + OFFSET_MM:4.1f} mm")
            for psf in models:
                m = cache(seq, z, psf)
                bm = m["bm"]
                idx = np.nonzero((m["win"] & bm.valid).ravel())[0]
                s = bm.sigma.ravel()[idx]
                top = np.argmax(m["w"][:, idx], axis=0)
                a = np.array([m["pairs"][k][0] for k in top])
                groups = " ".join(f"{v:.3g}:{int((a == v).sum())}@{np.median(s[a == v]):.1f}" for v in np.unique(a))
                esf = []
                for i in idx:
                    r, c = divmod(int(i), bm.sigma.shape[1])
                    f = _fit_patch(lum, int((r + 0.5) * bm.block), int((c + 0.5) * bm.block), float(bm.sigma.ravel()[i]))
                    esf.append(f.sigma if f is not None and f.residual <= 0.05 and f.contrast >= 0.2 else np.nan)
                esf = np.asarray(esf)
                un = unconfirmed(m).ravel()[idx]
                print(f"  {_label(psf)[:9]:9s} mean {s.mean():5.2f} median {np.median(s):5.2f} n {s.size:2d} | "
                      f"ESF fits {np.isfinite(esf).sum():2d}: median {np.nanmedian(esf):5.2f} px, reading/ESF "
                      f"{np.nanmedian(s / esf):.2f} | unconfirmed {un.sum():2d} @ "
                      f"{np.median(s[un]) if un.any() else math.nan:4.1f} px | {groups}")


def report_profile(seqs, models, cache):
    seq = "img1"
    z = min(seqs[seq], key=lambda v: abs(v + OFFSET_MM - 17.0))
    img = read_image(seqs[seq][z])
    lum = as_luminance(img)[0].astype(float)
    m = cache(seq, z, "gaussian")
    bm = m["bm"]
    best = None
    for r, c in zip(*np.nonzero(m["win"] & bm.valid)):
        f = _fit_patch(lum, int((r + 0.5) * bm.block), int((c + 0.5) * bm.block), float(bm.sigma[r, c]))
        if f is not None and f.contrast >= 0.2 and (best is None or f.residual < best.residual):
            best = f
    print(f"\n# profile: {seq} R {z + OFFSET_MM:.1f} mm, across the best-fitting edge (block centre {best.row}, "
          f"{best.col} px; ESF fit sigma {best.sigma:.2f} px, beta {best.beta:.2f}, residual {best.residual:.3f})")
    n = np.array([math.cos(best.theta), math.sin(best.theta)])
    t = np.array([-n[1], n[0]])
    d = np.arange(-40, 41)
    prof = []
    for dd in d:
        pts = [(best.row + dd * n[1] + u * t[1], best.col + dd * n[0] + u * t[0]) for u in range(-8, 9)]
        prof.append(np.mean([lum[int(round(y)), int(round(x))] for y, x in pts
                             if 0 <= round(y) < lum.shape[0] and 0 <= round(x) < lum.shape[1]]))
    prof = np.asarray(prof)
    if prof[0] > prof[-1]:
        prof, d = prof[::-1], -d[::-1]  # dark to light along d
    lo, hi = np.median(prof[:10]), np.median(prof[-10:])
    q = (prof - lo) / (hi - lo)

    def cross(level):
        k = int(np.argmax(q >= level))
        return d[k - 1] + (level - q[k - 1]) / (q[k] - q[k - 1])

    x10, x50, x90 = cross(0.1), cross(0.5), cross(0.9)
    g = np.gradient(prof)
    print(f"  dark {255 * lo:.1f} -> light {255 * hi:.1f} (grey levels of the luminance x 255): 10 % at "
          f"{x10 - x50:+.1f} px, 90 % at {x90 - x50:+.1f} px from the 50 % point; the gradient peaks at "
          f"{d[int(np.argmax(g))] - x50:+.1f} px (dark side negative)")
    print("  profile (x 255, every 4 px from the dark side): " + " ".join(f"{255 * v:.0f}" for v in prof[::4]))
    # the same profile as a straight vertical edge (white noise of the frame's own level, 8-bit,
    # four offsets to the block grid): does the edge's own shape make the low blocks?
    flat = lum[best.row - 30:best.row + 30, :]
    noise = float(np.median(np.abs(np.diff(flat, axis=1)))) / (math.sqrt(2.0) * 0.6745)
    rng = np.random.default_rng(0)
    for psf in models:
        vals = {k: [] for k in STATS}
        n_un = []
        for off in (0, 4, 8, 12):
            x = np.arange(400) - 200.0 - off
            row = np.interp(x, d, prof)
            img = np.clip(np.round(255 * (np.tile(row, (400, 1)) + rng.normal(0, noise, (400, 400)))), 0, 255)
            m2 = measure(img.astype(np.uint8), psf)
            for k in STATS:
                vals[k].append(window_value(m2, *k))
            v = m2["win"] & m2["bm"].valid
            n_un.append(f"{int((unconfirmed(m2) & v).sum())}/{int(v.sum())}")
        print(f"  as a straight edge, {_label(psf)[:9]}: " + "  ".join(
            f"{k[0]}{' w/o unconf.' if k[1] else ''} {np.nanmean(v):.2f}" for k, v in vals.items())
            + f" px; unconfirmed/valid per offset {', '.join(n_un)}")


def report_stats(seqs, models, cache):
    print("\n# stats: issue 28's targets with the window's blur taken four ways (psf, statistic, unconfirmed blocks)")
    zc = sorted((z for z in seqs["img1"] if z % 2 == 0), reverse=True)  # the sample's img1, farthest first
    rc = np.array(zc, float) + OFFSET_MM
    held = np.arange(len(zc)) % 2 == 1
    near_z = [z for z in range(NEAR_Z[0], NEAR_Z[1] - 1, -1)]
    for psf in models:
        for stat, drop in STATS:
            def series(seq, zs):
                return np.array([window_value(cache(seq, z, psf), stat, drop) for z in zs])
            bc = series("img1", zc)
            lens = fit_blur_quadrature(np.where(held, np.nan, rc), np.where(held, np.nan, bc))

            def err(r, b):
                e = np.abs((lens.range_from_blur(b, "near", warn=False) - r) / r)
                e = e[np.isfinite(e)]
                return (100 * np.median(e), 100 * np.quantile(e, 0.9), e.size) if e.size else (math.nan, math.nan, 0)

            h = held & (rc < lens.focus_mm)
            md, p9, k = err(rc[h], bc[h])
            print(f"{_label(psf)[:9]:9s} {stat:6s} {'w/o unconfirmed' if drop else 'all blocks':15s}: K {lens.slope_px_mm:6.1f} "
                  f"px mm, R_f {lens.focus_mm:5.2f} mm, sigma0 {lens.floor_px:.3f} px; img1 held out: median {md:5.2f} %, "
                  f"p90 {p9:5.2f} % ({k})")
            tests = [("img2 (sample test)", "img2", [z for z in seqs.get("img2", {}) if z % 2]),
                     ("img1 odd Z", "img1", [z for z in seqs["img1"] if z % 2]),
                     ("img3 all Z", "img3", list(seqs.get("img3", {}))),
                     ("img2 all Z", "img2", list(seqs.get("img2", {})) if len(seqs.get("img2", {})) > 60 else [])]
            for name, seq, zs in tests:
                zs_all = set(zs)
                zs = sorted((z for z in zs if z + OFFSET_MM < lens.focus_mm), reverse=True)
                if not zs:
                    continue
                md, p9, k = err(np.array(zs, float) + OFFSET_MM, series(seq, zs))
                ns = [z for z in near_z if z in zs_all]  # the test's own frames on the near side
                dm, d5 = drops(series(seq, ns))
                print(f"    {name:18s} nearer than R_f {k:2d}: median {md:5.2f} %, p90 {p9:5.2f} %; near-side blur drops: "
                      f"largest {dm:5.1f} %, {d5} above 5 %")
            # the approach at 1 mm/frame: the sample's img1 and img2 near frames interleaved
            zs = [z for z in near_z if z + OFFSET_MM < lens.focus_mm and z in seqs[("img1" if z % 2 == 0 else "img2")]]
            if "img2" not in seqs or len(zs) < 10:
                continue
            blur = np.array([window_value(cache("img1" if z % 2 == 0 else "img2", z, psf), stat, drop) for z in zs])
            mon = LensCalibration(psf, lens, dict(FRAME_RULES), {}, {}, "").monitor(1.0, 30.0, ma_window=5)
            states = [mon.update_cue(float(b)) for b in blur]
            warn = np.array([s.warning for s in states])
            warm = np.array([s.warming_up for s in states])
            r = np.array(zs, float) + OFFSET_MM
            tr = true_looming(r)
            tw = collision_warning(moving_average(tr, 5, mode="trailing"), 1.0, 30.0) & warmed_up(tr, 5)
            tf = int(np.argmax(tw))
            dm, d5 = drops(blur)
            if warn.any():
                first = int(np.argmax(warn))
                off = ", ".join(f"{v:.1f}" for v in r[first:][~warn[first:]])
                print(f"    approach {r[0]:.1f} -> {r[-1]:.1f} mm (R_min 30, window 5): fires at {r[first]:.1f} mm, the "
                      f"truth's filter at {r[tf]:.1f} mm ({first - tf:+d} frames); off again at [{off}] mm; warnings "
                      f"while filling {int((warn & warm).sum())}; blur drops: largest {dm:.1f} %, {d5} above 5 %")
            else:
                print(f"    approach: never fires (the truth's filter at {r[tf]:.1f} mm)")


def report_synthetic(models, synthetic: Path, seed: int):
    saved = dict(SETTINGS)
    SETTINGS.clear()  # --noise is the fpd camera's: the synthetic frames take their own estimate
    try:
        _report_synthetic(models, synthetic, seed)
    finally:
        SETTINGS.update(saved)


def _report_synthetic(models, synthetic: Path, seed: int):
    print("\n# synthetic: the measured model's own edges (8-bit, noise 1 grey level, four offsets to the 16 px grid)")
    mm = [p for p in models if not isinstance(p, str)]
    rng = np.random.default_rng(seed)
    for model in mm:
        for s in (3.0, 5.0, 6.5, 8.0, 10.0):
            out = {k: [] for k in STATS}
            for off in (0.3, 4.3, 8.3, 12.3):
                e = model.edge_image(s, (400, 400), theta=0.02, offset=off)
                img = np.clip(np.round(255 * (0.3 + 0.43 * e) + rng.normal(0, 1.0, e.shape)), 0, 255).astype(np.uint8)
                m = measure(img, model)
                for k in STATS:
                    out[k].append(window_value(m, *k))
            print(f"  sigma {s:4.1f} px: " + "  ".join(f"{k[0]}{' w/o unconf.' if k[1] else ''} "
                                                       f"{np.mean(v) / s:.3f}" for k, v in out.items()) + "  (reading / truth)")
    if not synthetic.is_dir():
        print(f"  (no rendered approach at {synthetic}: 'make data' writes it)")
        return
    from blurlib.io.datasets import load_synthetic
    seq = load_synthetic(str(synthetic.parents[1]), lens=synthetic.parent.name, test=int(synthetic.name[4:]))
    truth = np.asarray(seq.metadata["columns"]["sigma_total_px"], float)
    print(f"\n# synthetic: rendered approach {synthetic} (a disc PSF, known blur), reading / truth over its frames")
    for psf in ("gaussian", "disc"):
        vals = {k: [] for k in STATS}
        for f in seq.frames:
            m = measure(f, psf)
            for k in STATS:
                vals[k].append(window_value(m, *k))
        for k, v in vals.items():
            q = np.asarray(v) / truth
            dm, d5 = drops(v)
            print(f"  {psf:8s} {k[0]:6s} {'w/o unconfirmed' if k[1] else 'all blocks':15s}: median ratio "
                  f"{np.nanmedian(q):.3f}, range {np.nanmin(q):.3f}-{np.nanmax(q):.3f}, frames {np.isfinite(q).sum()} of "
                  f"{q.size}; blur drops largest {dm:.1f} %, {d5} above 5 %")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", default=str(ROOT / "data" / "fpd-xp005" / "img"))
    ap.add_argument("--psf-file", default=None)
    ap.add_argument("--synthetic", default=str(ROOT / "data" / "synthetic" / "25mm" / "test1"))
    ap.add_argument("--report", default="levels,profile,stats,synthetic")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=None,
                    help="the camera's noise std (grey levels, 'blurlib noise'), for every map and the PSF measurement")
    args = ap.parse_args(argv)
    if args.noise is not None:
        SETTINGS["noise"] = args.noise
    reports = set(args.report.split(","))
    sample = frames_of(ROOT / "data" / "fpd-xp005" / "img" / "rep1" / "img1")
    root = Path(args.frames)
    seqs = {f.name: frames_of(f) for f in sorted((root / "rep1").glob("img*")) if frames_of(f)}
    seqs["img1"] = {**seqs.get("img1", {}), **sample}
    for s in seqs:
        seqs[s] = {z: p for z, p in seqs[s].items() if -95 <= z <= 20}
    if args.psf_file:
        model = load_psf(args.psf_file)
        tp = Path(args.psf_file).with_suffix(".npz")
        if tp.is_file():
            load_tables(model, tp)
    else:  # calibrate_lens's route: the sample's img1, every second frame held out
        zc = sorted((z for z in sample if -95 <= z <= 20), reverse=True)
        model = measure_psf([read_image(sample[z]) for i, z in enumerate(zc) if i % 2 == 0], **SETTINGS)
    print(f"frames: {root} ({', '.join(f'{k} {len(v)}' for k, v in seqs.items())}); measured model {model.name}; "
          f"settings {SETTINGS or 'defaults'}")
    models = ["gaussian", model]
    store = {}

    def cache(seq, z, psf):
        key = (seq, z, _label(psf))
        if key not in store:
            store[key] = measure(read_image(seqs[seq][z]), psf)
        return store[key]

    if "levels" in reports:
        report_levels(seqs, models, cache)
    if "profile" in reports:
        report_profile(seqs, models, cache)
    if "stats" in reports:
        report_stats(seqs, models, cache)
    if "synthetic" in reports:
        report_synthetic(models, Path(args.synthetic), args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
