"""The window's texture reading (blurlib.window_texture) and the tracker (blurlib.TextureTracker)
on power-law random textures over several seeds: what tests/test_texture_window.py checks on
one seed, spread over others.

Prints, for seeds 1..N: one Gaussian-blurred frame per slope (1.5, 2, 2.5) and blur (1, 2, 4,
8, 12 px) read alone (the range of reading / truth, its 5-95 % and the NaN count), and a disc
approach of slope 2 from 2 to 12 px in 6 % steps, tracked (range of reading / truth, rank
correlation with the truth, NaN count). 384 px frames, 30 grey levels of texture std, noise
std 1, the central half. Measures and prints; asserts nothing (docs/lines_and_texture.md,
"Tracking a texture's blur").

Usage::

    .venv/bin/python scripts/texture_window_table.py [--seeds 7] [--tracked-seeds 5]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from scipy.stats import spearmanr

from blurlib import TextureTracker, window_texture
from blurlib.estimate import DISC
from blurlib.estimate.models import _disc_radius
from blurlib.estimate.texture.model import power_law_texture

SIZE = 384


def _frame(texture: np.ndarray, rng) -> np.ndarray:
    img = 128.0 + 30.0 * texture / texture.std() + rng.normal(0.0, 1.0, texture.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=7, help="seeds 1..N of the single frames")
    ap.add_argument("--tracked-seeds", type=int, default=5, help="seeds 1..N of the tracked approaches")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ratios, nans, n = [], 0, 0
    for seed in range(1, args.seeds + 1):
        for beta in (1.5, 2.0, 2.5):
            rng = np.random.default_rng(seed)
            for sigma in (1.0, 2.0, 4.0, 8.0, 12.0):
                r = window_texture(_frame(power_law_texture(beta, sigma, (SIZE, SIZE), seed=seed), rng), 0.5)
                n += 1
                if np.isfinite(r.sigma):
                    ratios.append(r.sigma / sigma)
                else:
                    nans += 1
    q = np.asarray(ratios)
    print(f"one frame, Gaussian, seeds 1-{args.seeds}: reading / truth {q.min():.2f}-{q.max():.2f} "
          f"(5-95 % {np.percentile(q, 5):.2f}-{np.percentile(q, 95):.2f}), NaN {nans} of {n}")
    sigmas = 2.0 * 1.06 ** np.arange(32)
    for seed in range(1, args.tracked_seeds + 1):
        rng = np.random.default_rng(seed)
        tr = TextureTracker(0.5)
        b = np.array([tr.update(_frame(power_law_texture(2.0, _disc_radius(s), (SIZE, SIZE), psf=DISC, seed=seed),
                                       rng)).sigma for s in sigmas])
        r = b / sigmas
        ok = np.isfinite(b)
        print(f"tracked disc approach 2-12 px, slope 2, seed {seed}: reading / truth {np.nanmin(r):.2f}-"
              f"{np.nanmax(r):.2f}, rank {spearmanr(b[ok], sigmas[ok]).statistic:.3f}, NaN {int((~ok).sum())}")
    print(f"# {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
