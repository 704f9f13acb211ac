"""Accuracy of the re-blur blur estimator on known blur, as a table per inversion.

For each true blur sigma (px) the script renders straight step edges (random orientation and
sub-pixel offset) and checkerboards (squares wider than 8 sigma, random phase) with
:mod:`blurlib.simulate.patterns`, 130 grey levels on a floor of 60, additive noise of std 1, rounded
to uint8. With ``--psf gaussian`` (default) the patterns are the erf image of a
Gaussian-blurred pattern sampled at pixel centres, estimated with ``inversion="exact"`` and
``inversion="approx"`` on the same images. With ``--psf disc`` they are blurred by a uniform
disc through the camera's optics (:func:`blurlib.simulate.patterns.disc_step_edge`,
:func:`~blurlib.simulate.patterns.disc_checkerboard`; the true sigma is the moment-matched sigma,
pixel area included) and estimated with ``psf="disc"``.

Per image the estimate is the median of the valid block sigmas of :func:`blurlib.blur_map`
(edges) or :func:`blurlib.mean_blur` over the whole frame (checkerboards). The table gives,
over the images with an estimate, the median relative error ``median |est / sigma - 1|`` and
the median bias ``median (est / sigma - 1)``, and how many images gave an estimate.

Usage::

    .venv/bin/python scripts/accuracy_table.py [--psf gaussian|disc] [--repeats N] [--seed S]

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
from blurlib.simulate.patterns import checkerboard, disc_checkerboard, disc_step_edge, step_edge

SIGMAS = {"gaussian": (0.5, 0.7, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0),
          "disc": (1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0)}
INVERSIONS = {"gaussian": ("exact", "approx"), "disc": ("exact",)}


def edge_side(sigma: float) -> int:
    """Side (px) of a square edge image: the estimator drops a border margin of 2-9 plane px
    on each pyramid plane, and the coarse levels need the edge's tails."""
    if sigma <= 2:
        return 160
    if sigma <= 4:
        return 224
    if sigma <= 8:
        return 320
    if sigma <= 12:
        return 448
    return 640


#: Extra width (px) of a checkerboard square beyond 8 sigma (``--tight``: 0).
SQUARE_MARGIN = {"default": 4.0, "tight": 0.0}


def square_px(sigma: float, margin: float = 4.0) -> float:
    """Checkerboard square (px): ``max(16, 8 sigma + margin)``."""
    return max(16.0, 8.0 * sigma + margin)


def board_shape(sigma: float, margin: float = 4.0) -> tuple[int, int]:
    """(height, width) px holding at least four squares vertically (three past 14 px)."""
    sq = square_px(sigma, margin)
    if 4 * sq <= 240:
        return (240, 320)
    return (480, 640) if 4 * sq <= 480 else (768, 1024)


def _texels(sigma: float) -> int:
    """Texels per pixel of the disc edge's texture: finer where the blur is small."""
    return 4 if sigma < 4 else (2 if sigma < 8 else 1)


def _median_valid(bm) -> float:
    v = bm.sigma[bm.valid]
    return float(np.median(v)) if v.size else math.nan


def estimates(sigma: float, repeats: int, rng: np.random.Generator, psf: str = "gaussian",
              margin: float = 4.0, texture: bool = False) -> dict:
    """Per-image estimates (px) for edges and checkerboards (squares ``8 sigma + margin``);
    ``texture`` is passed to the estimator (the texture model, opt-in)."""
    invs = INVERSIONS[psf]
    out = {(kind, inv): [] for kind in ("edge", "board") for inv in invs}
    n = edge_side(sigma)
    sq = square_px(sigma, margin)
    shape = board_shape(sigma, margin)
    for _ in range(repeats):
        theta, offset = rng.uniform(0, 2 * np.pi), rng.uniform(-0.5, 0.5)
        if psf == "disc":
            img = disc_step_edge(sigma, (n, n), theta=theta, offset=offset, seed=rng,
                                 texels_per_px=_texels(sigma))
        else:
            img = step_edge(sigma, (n, n), theta=theta, offset=offset, seed=rng)
        for inv in invs:
            out["edge", inv].append(_median_valid(blur_map(img, inversion=inv, psf=psf, texture=texture)))
        phase = tuple(rng.uniform(0, 2 * sq, 2))
        make = disc_checkerboard if psf == "disc" else checkerboard
        img = make(sigma, sq, shape, phase=phase, seed=rng)
        for inv in invs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # NaN is counted, not warned
                out["board", inv].append(mean_blur(img, window=1.0, inversion=inv, psf=psf, texture=texture))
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
    ap.add_argument("--psf", choices=sorted(SIGMAS), default="gaussian",
                    help="PSF of the patterns and of the estimator (default gaussian)")
    ap.add_argument("--sigmas", type=float, nargs="+", default=None,
                    help="true sigmas (px) to measure (default: a range per PSF)")
    ap.add_argument("--tight", action="store_true",
                    help="checkerboard squares of max(16, 8 sigma) px, the tightest of the target "
                         "(default max(16, 8 sigma + 4))")
    ap.add_argument("--texture", action="store_true",
                    help="estimate with blur_map(texture=True) (the texture model; default off)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")

    rng = np.random.default_rng(args.seed)
    t_start = time.perf_counter()
    sigmas = tuple(args.sigmas) if args.sigmas else SIGMAS[args.psf]
    margin = SQUARE_MARGIN["tight" if args.tight else "default"]
    results = {s: estimates(s, args.repeats, rng, args.psf, margin, args.texture) for s in sigmas}
    elapsed = time.perf_counter() - t_start

    pattern = ("erf images sampled at pixel centres" if args.psf == "gaussian" else
               "disc-blurred images through blurlib.simulate.camera (sigma = moment-matched, pixel area included)")
    print(
        f"# psf = {args.psf!r}. Inputs: blurlib.simulate.patterns {pattern}, low 60, amplitude 130 "
        f"grey levels, noise std 1, uint8; {args.repeats} images per sigma and pattern, seed "
        f"{args.seed}.\n"
        f"# edges: straight step, random orientation, sub-pixel offset, square side 160-640 px, "
        f"estimate = median of valid blocks of blur_map;\n"
        f"# boards: checkerboard, squares max(16, 8 sigma + {margin:g}) px, random phase, 240x320, "
        f"480x640 or 768x1024 px, estimate = mean_blur(window=1.0).\n"
        f"# err = median |est/sigma - 1|, bias = median (est/sigma - 1), over images with an "
        f"estimate; n = images with an estimate / {args.repeats}."
    )
    for inv in INVERSIONS[args.psf]:
        print(f"\ninversion = {inv!r}")
        print(f"{'sigma px':>8} | {'edge err':>8} {'bias':>8} {'n':>5} | "
              f"{'board err':>9} {'bias':>8} {'n':>5}")
        print("-" * 62)
        for s in sigmas:
            ee, eb, en = summarise(results[s]["edge", inv], s)
            be, bb, bn = summarise(results[s]["board", inv], s)
            print(f"{s:8.1f} | {_abs_pct(ee):>8} {_pct(eb):>8} {en:5d} | "
                  f"{_abs_pct(be):>9} {_pct(bb):>8} {bn:5d}")
    print(f"\n# {elapsed:.1f} s for {2 * args.repeats * len(sigmas)} images x "
          f"{len(INVERSIONS[args.psf])} inversion(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
