"""What a camera's defective pixels do to the estimator, and what finding and repairing them gives back.

Prints, for power-law textures (slope 2, std 30 grey levels, noise std 1, 384 px) with a
share of their pixels stuck at 255 or warm (+60 grey levels, not clipped):

* how many of the planted defects :func:`blurlib.find_defects` finds from 10 frames of the
  texture moving (8 px a frame), and how many other pixels it takes for defects;
* per blur (1, 2, 4 px, Gaussian): the share of valid blocks of ``blur_map(texture=True)``
  and its median over the truth, and the texture model's window reading
  (:func:`blurlib.window_texture`) over the truth: clean frame, with the defects, repaired;

then the false defects on frames without any: the scikit-image textures the project
develops on (rendered sharp, 0.5 px; one frame and 10 frames of a moving crop) and the real
fpd-xp005 frames (all 116; one frame and all); how faint a defect can be (dark frames, noise
std 1, defects 6-12 grey levels too bright; one frame and 10); and the noise floor lowered
for the median of 10 frames (what it would find fainter, and what it takes for defects in
a moving photograph), which is not kept.

Usage::

    .venv/bin/python scripts/defects_table.py [--seed N]

This measures and prints; it asserts nothing (tests/test_defects.py holds the assertions).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import blurlib
from blurlib.analysis import coverage as cov
from blurlib.estimate.texture.model import power_law_texture

SHAPE = (384, 384)


def frame(sigma, seed, defects=None, value=255, add=None, shift=0):
    t = power_law_texture(2.0, sigma, (SHAPE[0], SHAPE[1] + 96), seed=seed)[:, shift:shift + SHAPE[1]]
    img = 128 + 30 * t / t.std() + np.random.default_rng(seed + 1000).normal(0, 1, SHAPE)
    if defects is not None:
        img[defects] = value if add is None else img[defects] + add
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def planted(seed: int) -> None:
    print("## planted defects: power-law texture, slope 2, 384 px; found from 10 moving frames (sigma 2 px)")
    print(f"{'defects':>18} | {'found':>11} {'false':>5} | {'sigma':>5} | {'valid blocks: clean, defects, repaired':>40} "
          f"| {'map median / truth':>20} | {'window / truth':>20}")
    for share in (1e-4, 1e-3, 1e-2):
        truth = np.random.default_rng(seed).random(SHAPE) < share
        for kind, value, add in (("stuck at 255", 255, None), ("warm +60", None, 60)):
            frames = [frame(2.0, seed + 40 + k, truth, value, add, shift=8 * k) for k in range(10)]
            dm = blurlib.find_defects(frames)
            found, false = int((dm.mask & truth).sum()), int((dm.mask & ~truth).sum())
            for s in (1.0, 2.0, 4.0):
                clean, bad = frame(s, seed + 3), frame(s, seed + 3, truth, value, add)
                cells = []
                for im, d in ((clean, None), (bad, None), (bad, dm)):
                    bm = blurlib.blur_map(im, texture=True, defects=d)
                    v = bm.sigma[bm.valid]
                    w = blurlib.window_texture(im, defects=d).sigma
                    cells.append((bm.valid.mean(), np.median(v) / s if v.size else np.nan, w / s))
                print(f"{100 * share:6.2f} % {kind:>11} | {found:5d}/{int(truth.sum()):<5d} {false:5d} | {s:5.1f} | "
                      + " ".join(f"{100 * c[0]:11.0f} %" for c in cells) + " | "
                      + " ".join(f"{c[1]:6.2f}" for c in cells) + " | "
                      + " ".join(f"{c[2]:6.2f}" for c in cells))


def false_defects() -> None:
    print("\n## false defects on frames without any (share of the pixels)")
    for name in cov.DEV_TEXTURES + cov.HELD_OUT_TEXTURES:
        fr = cov.render_texture(cov.load_texture(name), 0.5, "gaussian", seed=0).image
        H, W = fr.shape
        if min(H, W) < 120:
            continue
        crops = [fr[: H - 40, 4 * k: 4 * k + W - 40] for k in range(10)]
        one, ten = blurlib.find_defects(crops[:1]), blurlib.find_defects(crops)
        n = one.mask.size
        print(f"  {name:>10} (sharp, {crops[0].shape[0]} x {crops[0].shape[1]}): one frame {one.count:5d} "
              f"({100 * one.count / n:.3f} %), 10 moving frames {ten.count:4d} ({100 * ten.count / n:.3f} %)")
    try:
        frames = [f for k in (1, 2) for f in blurlib.load_fpd_xp005(frame=k, usable_only=False).frames]
    except FileNotFoundError as exc:
        print(f"  fpd-xp005: not here ({exc})")
        return
    one, every = blurlib.find_defects(frames[:1]), blurlib.find_defects(frames)
    print(f"  fpd-xp005 (real OV5647 JPEGs, 400 x 400): one frame {one.count} ({100 * one.count / one.mask.size:.4f} %), "
          f"all {every.n_frames} frames {every.count}")


def faint(seed: int) -> None:
    from blurlib.estimate.sensor import defects as D

    print("\n## faint defects: dark frames (grey 8, noise std 1), defects on 0.5 % of the pixels a given number of grey levels "
          "too bright; found from one frame and from 10")
    rng = np.random.default_rng(seed)
    truth = rng.random((80, 96)) < 0.005
    dark = [np.round(rng.normal(8.0, 1.0, truth.shape)) for _ in range(10)]
    for excess in (6, 7, 8, 10, 12):
        frames = [np.clip(np.where(truth, d + excess, d), 0, 255).astype(np.uint8) for d in dark]
        one, ten = D.find_defects(frames[:1]), D.find_defects(frames)
        print(f"  +{excess:2d}: one frame {int((one.mask & truth).sum()):2d}/{int(truth.sum())} "
              f"(false {int((one.mask & ~truth).sum())}), 10 frames {int((ten.mask & truth).sum()):2d} "
              f"(false {int((ten.mask & ~truth).sum())})")
    print("\n## tried, not kept: the noise floor lowered by sqrt(pi / 2n) for the median of n = 10 frames")
    keep = D.NOISE_RESIDUAL
    frames = [np.clip(np.where(truth, d + 7, d), 0, 255).astype(np.uint8) for d in dark]
    fr = cov.render_texture(cov.load_texture("brick"), 0.5, "gaussian", seed=0).image
    H, W = fr.shape
    crops = [fr[: H - 40, 4 * k: 4 * k + W - 40] for k in range(10)]
    for label, factor in (("kept (one frame's floor)", 1.0), ("lowered", float(np.sqrt(np.pi / 20)))):
        D.NOISE_RESIDUAL = keep * factor
        try:
            dm, br = D.find_defects(frames), D.find_defects(crops)
        finally:
            D.NOISE_RESIDUAL = keep
        print(f"  {label:>24}: dark, +7: {int((dm.mask & truth).sum())}/{int(truth.sum())} found; "
              f"brick (sharp, 10 moving frames, no defects): {br.count} false")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=5, help="seed of the textures and the defects' places")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    planted(args.seed)
    false_defects()
    faint(args.seed)
    print(f"\n# {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
