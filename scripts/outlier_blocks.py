"""How many VALID blocks read far from their truth: below half or above twice it.

    python scripts/outlier_blocks.py [--seeds 100-111] [--data data/synthetic]

Held-out material (none of it was used to choose ``scales.LONE_LEVEL_PRECISION``, which was
set from disc and Gaussian checkerboards of seeds 0-2 and the 25 mm / 8 mm test-1 approach):

* VGA-sized (480 x 640) disc and Gaussian checkerboards, squares 8 sigma and 5 sigma, at
  sigma = 0.7-24 px, random phases, seeds given by ``--seeds``, noise 1;
* every frame of every rendered approach in ``--data`` (all lenses, both tests; the truth is
  each frame's ``sigma_total_px``).

Prints, for the estimator as it is and with the lone-level check switched off, the VALID
blocks and the share of them below half or above twice the truth, per material and blur.
Measures and prints; asserts nothing (tests/test_estimate.py holds the asserting cases).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pandas as pd

from blurlib import blur_map
from blurlib.estimate import scales
from blurlib.io.datasets import load_synthetic
from blurlib.simulate.patterns import checkerboard, disc_checkerboard


def _far(bm, truth):
    v = bm.sigma[bm.valid]
    return int(v.size), int(np.sum((v < truth / 2) | (v > 2 * truth)))


def _boards(seeds):
    rng = np.random.default_rng(seeds[0] * 7919 + len(seeds))
    for s in (0.7, 1.5, 3.0, 6.0, 10.0, 12.0, 16.0, 20.0, 24.0):
        for square in (8.0, 5.0):
            for seed in seeds:
                ph = tuple(float(x) for x in rng.uniform(0, 1, 2))
                yield "disc", s, square, disc_checkerboard(s, square * s, shape=(480, 640), seed=seed, phase=ph)
                yield "gaussian", s, square, checkerboard(s, square * s, shape=(480, 640), seed=seed, phase=ph)


def _approach(data):
    for lens in ("25mm", "8mm", "4.3mm", "50mm"):
        for test in (1, 2):
            try:
                seq = load_synthetic(data, lens=lens, test=test)
            except (FileNotFoundError, ValueError):
                continue
            truth = np.asarray(seq.metadata["columns"]["sigma_total_px"], float)
            for k, frame in enumerate(seq.frames):
                yield f"approach {lens}", truth[k], frame


def measure(seeds, data, lone: float) -> pd.DataFrame:
    old = scales.LONE_LEVEL_PRECISION
    scales.LONE_LEVEL_PRECISION = lone
    rows = []
    try:
        for psf, s, square, img in _boards(seeds):
            n, far = _far(blur_map(img, psf=psf), s)
            rows.append({"material": f"{psf} board, squares {square:g} sigma", "sigma_px": s, "valid": n, "far": far})
        if data is not None:
            for name, s, img in _approach(data):
                n, far = _far(blur_map(img, psf="disc"), s)
                rows.append({"material": name, "sigma_px": round(float(s), 0), "valid": n, "far": far})
    finally:
        scales.LONE_LEVEL_PRECISION = old
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", default="100-111", help="seeds of the checkerboards, a-b (held out)")
    p.add_argument("--data", default="data/synthetic", help="the rendered approaches ('' to skip)")
    a = p.parse_args(argv)
    lo, hi = (int(x) for x in a.seeds.split("-"))
    seeds = list(range(lo, hi + 1))
    data = a.data if a.data and Path(a.data).exists() else None
    for label, lone in (("as it is", scales.LONE_LEVEL_PRECISION), ("lone-level check off", math.inf)):
        df = measure(seeds, data, lone)
        g = df.groupby("material")[["valid", "far"]].sum()
        g["far share"] = (g["far"] / g["valid"]).round(4)
        print(f"\n== {label} (LONE_LEVEL_PRECISION = {lone}) ==")
        print(g.to_string())
        worst = df.assign(share=df["far"] / df["valid"].clip(lower=1)).sort_values("share", ascending=False).head(5)
        print("worst cases:\n" + worst.to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
