"""Accuracy of the re-blur blur estimator on analytic inputs, as a table per inversion.

For each true blur sigma (px) the script renders straight step edges (random orientation and
sub-pixel offset) and checkerboards (squares wider than 8 sigma, random phase) with
:mod:`blurlib.patterns` -- the erf image of a Gaussian-blurred pattern sampled at pixel
centres, 130 grey levels on a floor of 60, additive noise of std 1, rounded to uint8 -- and
estimates the blur with ``inversion="exact"`` and ``inversion="approx"`` on the same images.

Per image the estimate is the median of the valid block sigmas of :func:`blurlib.blur_map`
(edges) or :func:`blurlib.mean_blur` over the whole frame (checkerboards). The table gives,
over the images with an estimate, the median relative error ``median |est / sigma - 1|`` and
the median bias ``median (est / sigma - 1)``, and how many images gave an estimate.

Usage::

    .venv/bin/python scripts/accuracy_table.py [--repeats N] [--seed S]

This measures and prints; it asserts nothing (the thresholds live in tests/test_estimate.py).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings

import numpy as np

from blurlib.estimate import blur_map, mean_blur
from blurlib.patterns import checkerboard, step_edge

SIGMAS = (0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0)
INVERSIONS = ("exact", "approx")


def edge_side(sigma: float) -> int:
    """Side (px) of a square edge image: the estimator drops a ~33 px border margin."""
    if sigma <= 2:
        return 160
    if sigma <= 4:
        return 224
    if sigma <= 8:
        return 320
    return 448


def square_px(sigma: float) -> float:
    """Checkerboard square (px), wider than 8 sigma."""
    return max(16.0, 8.0 * sigma + 4.0)


def board_shape(sigma: float) -> tuple[int, int]:
    """(height, width) px holding at least four squares vertically."""
    return (240, 320) if 4 * square_px(sigma) <= 240 else (480, 640)


def _median_valid(bm) -> float:
    v = bm.sigma[bm.valid]
    return float(np.median(v)) if v.size else math.nan


def estimates(sigma: float, repeats: int, rng: np.random.Generator) -> dict:
    """Per-image estimates (px) for edges and checkerboards, per inversion."""
    out = {(kind, inv): [] for kind in ("edge", "board") for inv in INVERSIONS}
    n = edge_side(sigma)
    sq = square_px(sigma)
    shape = board_shape(sigma)
    for _ in range(repeats):
        img = step_edge(
            sigma, (n, n), theta=rng.uniform(0, 2 * np.pi), offset=rng.uniform(-0.5, 0.5), seed=rng
        )
        for inv in INVERSIONS:
            out["edge", inv].append(_median_valid(blur_map(img, inversion=inv)))
        img = checkerboard(sigma, sq, shape, phase=tuple(rng.uniform(0, 2 * sq, 2)), seed=rng)
        for inv in INVERSIONS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # NaN is counted, not warned
                out["board", inv].append(mean_blur(img, window=1.0, inversion=inv))
    return {k: np.asarray(v, float) for k, v in out.items()}


def summarise(est: np.ndarray, sigma: float) -> tuple[float, float, int]:
    """Median |relative error|, median relative bias, number of images with an estimate."""
    ok = np.isfinite(est)
    if not ok.any():
        return math.nan, math.nan, 0
    rel = est[ok] / sigma - 1.0
    return float(np.median(np.abs(rel))), float(np.median(rel)), int(ok.sum())


def _pct(x: float) -> str:
    return "    nan" if not math.isfinite(x) else f"{100 * x:+6.1f}%"


def _abs_pct(x: float) -> str:
    return "    nan" if not math.isfinite(x) else f"{100 * x:6.1f}%"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=40,
                    help="edge images and checkerboards per sigma (default 40)")
    ap.add_argument("--seed", type=int, default=0, help="seed of numpy.random.default_rng")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")

    rng = np.random.default_rng(args.seed)
    t_start = time.perf_counter()
    results = {s: estimates(s, args.repeats, rng) for s in SIGMAS}
    elapsed = time.perf_counter() - t_start

    print(
        f"# Inputs: blurlib.patterns erf images sampled at pixel centres, low 60, amplitude 130 "
        f"grey levels, noise std 1, uint8; {args.repeats} images per sigma and pattern, seed "
        f"{args.seed}.\n"
        f"# edges: straight step, random orientation, sub-pixel offset, square side 160-448 px, "
        f"estimate = median of valid blocks of blur_map;\n"
        f"# boards: checkerboard, squares max(16, 8 sigma + 4) px, random phase, 240x320 or "
        f"480x640 px, estimate = mean_blur(window=1.0).\n"
        f"# err = median |est/sigma - 1|, bias = median (est/sigma - 1), over images with an "
        f"estimate; n = images with an estimate / {args.repeats}."
    )
    for inv in INVERSIONS:
        print(f"\ninversion = {inv!r}")
        print(f"{'sigma px':>8} | {'edge err':>8} {'bias':>8} {'n':>5} | "
              f"{'board err':>9} {'bias':>8} {'n':>5}")
        print("-" * 62)
        for s in SIGMAS:
            ee, eb, en = summarise(results[s]["edge", inv], s)
            be, bb, bn = summarise(results[s]["board", inv], s)
            print(f"{s:8.1f} | {_abs_pct(ee):>8} {_pct(eb):>8} {en:5d} | "
                  f"{_abs_pct(be):>9} {_pct(bb):>8} {bn:5d}")
    print(f"\n# {elapsed:.1f} s for {2 * args.repeats * len(SIGMAS)} images x 2 inversions")
    return 0


if __name__ == "__main__":
    sys.exit(main())
