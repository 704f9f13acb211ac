"""Thin lines under a disc-like PSF: the fine levels read their flanks as sharp step edges.

    .venv/bin/python scripts/thin_lines.py [--seed S]

Why the fpd-xp005 near-side frames hold a group of blocks that read well below the blur
(docs/notes/2026-12-24-real-approach-steps.md, "The cause"). It draws, on 640 x 480 frames
(paper 180, ink 40, noise of 1 grey level, 8-bit):
- thin dark lines of width w px, straight (two vertical bars) and curved (a ring of radius
  150 px, like the target's fiducial);
- a straight step edge, for comparison.

Each is blurred by a Gaussian and by a uniform disc of the same moment-matched sigma (disc
radius 2 sigma, supersampled 4 x 4). It prints what :func:`blurlib.blur_map` makes of each,
under the Gaussian model and the disc model: the valid blocks, their reading over the true
sigma (10th, 50th and 90th percentiles), and the other statuses.

The disc turns a thin line into a semi-ellipse ``sqrt(rho^2 - x^2)`` 2 rho = 4 sigma wide
with steep flanks. Once 4 sigma exceeds the reach of the fine levels' opposite-edge check,
those levels accept each flank as a step edge and read its steepness, not the PSF's size.
The coarse levels see both flanks and leave the block (AMBIGUOUS), so only the fine readings
remain. A Gaussian-blurred line has no steep flank and is AMBIGUOUS at every level. Measures
and prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import warnings

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter

from blurlib import blur_map
from blurlib.estimate import BlockStatus

SHAPE = (480, 640)
PAPER, INK = 180.0, 40.0


def disc_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """``img`` blurred by a uniform disc of moment-matched sigma ``sigma`` (radius 2 sigma, px)."""
    rho = 2.0 * sigma
    n = int(np.ceil(rho)) + 1
    y, x = np.mgrid[-n:n + 1, -n:n + 1].astype(float)
    k = np.zeros_like(y)
    for dy in np.linspace(-0.375, 0.375, 4):
        for dx in np.linspace(-0.375, 0.375, 4):
            k += np.hypot(y + dy, x + dx) <= rho
    return cv2.filter2D(img, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)


def scenes(w: int) -> dict:
    """The sharp scenes: a ring and two vertical bars of width ``w`` px, and a step edge."""
    yy, xx = np.mgrid[0:SHAPE[0], 0:SHAPE[1]]
    ring = np.where(np.abs(np.hypot(yy - 240, xx - 320) - 150) < w / 2, INK, PAPER)
    bars = np.full(SHAPE, PAPER)
    bars[:, 200:200 + w] = INK
    bars[:, 440:440 + w] = INK
    step = np.full(SHAPE, PAPER)
    step[:, 320:] = INK
    return {f"ring w{w}": ring, f"bars w{w}": bars, "step edge": step}


def row(name: str, img: np.ndarray, sigma: float, psf: str, rng) -> str:
    img = np.clip(np.round(img + rng.normal(0, 1, img.shape)), 0, 255).astype(np.uint8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bm = blur_map(img, psf=psf)
    v = bm.sigma[bm.valid] / sigma
    q = "/".join(f"{x:.2f}" for x in np.percentile(v, [10, 50, 90])) if v.size else "-"
    other = ", ".join(f"{BlockStatus(k).name} {int((bm.status == k).sum())}" for k in np.unique(bm.status)
                      if k not in (BlockStatus.NO_EDGE, BlockStatus.VALID))
    return f"| {name} | {sigma:g} | {psf} | {v.size} | {q} | {other} |"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print("| scene (blur) | sigma px | model | valid blocks | reading / sigma p10/p50/p90 | other statuses |")
    print("| --- | --- | --- | --- | --- | --- |")
    for sigma in (3.0, 5.0, 8.0):
        for w in (2, 6):
            for name, sharp in scenes(w).items():
                if name == "step edge" and w != 2:
                    continue
                for blur, img in (("disc", disc_blur(sharp, sigma)), ("Gaussian", gaussian_filter(sharp, sigma))):
                    for psf in ("gaussian", "disc"):
                        print(row(f"{name} ({blur})", img, sigma, psf, rng))
    return 0


if __name__ == "__main__":
    sys.exit(main())
