"""The estimator on the rendered approach: mean_blur / true sigma per PSF model, and psf_fit.

Reads one sequence written by ``make data`` (:func:`blurlib.io.datasets.load_synthetic`; the
camera renders a defocus disc) and prints, at a few ranges, ``mean_blur(frame, psf=...)``
divided by the frame's true moment-matched blur (metadata ``sigma_total_px``), for the
Gaussian and the disc model; then :func:`blurlib.psf_fit` on frames at 700, 500 and 300 mm.

Usage::

    .venv/bin/python scripts/disc_approach.py [--lens 25mm] [--test 1]

This measures and prints; it asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from blurlib import mean_blur, psf_fit
from blurlib.io.datasets import load_synthetic

RANGES_MM = (900, 800, 700, 600, 500, 460, 440, 400, 350, 300, 250, 200)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lens", default="25mm", help="lens folder under data/synthetic (default 25mm)")
    ap.add_argument("--test", type=int, default=1, help="test number (default 1)")
    args = ap.parse_args(argv)
    seq = load_synthetic("data/synthetic", lens=args.lens, test=args.test)
    truth = np.asarray(seq.metadata["columns"]["sigma_total_px"], float)
    rng = np.asarray(seq.range_mm, float)
    print(f"# {args.lens} test {args.test}: mean_blur over the central window / sigma_total_px")
    print(f"{'range mm':>8} | {'true px':>7} | {'gaussian':>8} | {'disc':>6}")
    for target in RANGES_MM:
        i = int(np.argmin(np.abs(rng - target)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # NaN is printed, not warned
            g = mean_blur(seq.frames[i], **seq.settings)
            d = mean_blur(seq.frames[i], psf="disc", **seq.settings)
        print(f"{rng[i]:8.0f} | {truth[i]:7.2f} | {g / truth[i]:8.3f} | {d / truth[i]:6.3f}")
    idx = [int(np.argmin(np.abs(rng - t))) for t in (700, 500, 300)]
    print(f"\n# psf_fit on the frames at {[float(rng[i]) for i in idx]} mm")
    print(psf_fit([seq.frames[i] for i in idx], **seq.settings))
    return 0


if __name__ == "__main__":
    sys.exit(main())
