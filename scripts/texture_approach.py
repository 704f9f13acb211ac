"""The paper's approach with a natural texture as the target: blur and looming per estimator.

For each lens and texture (scikit-image's, printed to fill the frame at 1 m;
:func:`blurlib.analysis.coverage.texture_approach`), the camera focused at 1 m approaches in 20 mm steps
to 200 mm through a disc PSF, and each frame's central window is measured with the edge
models only, the texture model, the texture model with the disc's tables, and the window's
texture reading tracked from frame to frame (``texture, tracked``:
:class:`blurlib.TextureTracker`). Prints, per setting: the share of frames with a valid blur,
the blur's median error and rank correlation with the truth, the looming's mean absolute
error against the true looming v / R (raw, moving average 15, Kalman; 1/frame) and against
the looming of the true blur (``cue_mae_raw``, ``cue_mae_ma``: the estimator's own error) over
the valid frames (:func:`blurlib.analysis.coverage.texture_approach_summary`). ``--ratios`` also prints
each setting's blur over the truth at 800, 700, ..., 200 mm; ``--tracked-psf disc`` gives
the tracker the disc's tables; ``--upscale 2`` renders each texture resized up 2 x (frames
and window twice as large: 512 px, the window 256 px). The checkerboard's, for comparison, are in
figures/summary.csv. Measures and prints; asserts nothing.

Usage::

    .venv/bin/python scripts/texture_approach.py [--lenses 25mm,8mm,4.3mm] [--textures grass,gravel,astronaut,coffee]
        [--ratios] [--tracked-psf gaussian|disc] [--upscale 2]
"""

from __future__ import annotations

import argparse
import sys
import time

import cv2
import pandas as pd

from blurlib.analysis import coverage as cov


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lenses", default="25mm,8mm,4.3mm", help="comma-separated lens presets")
    ap.add_argument("--textures", default="grass,gravel,astronaut,coffee",
                    help="comma-separated scikit-image textures (coverage.DEV_TEXTURES, HELD_OUT_TEXTURES)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    ap.add_argument("--ratios", action="store_true", help="also print blur / truth at 800, 700, ..., 200 mm")
    ap.add_argument("--tracked-psf", default="gaussian", choices=("gaussian", "disc"),
                    help="the tracker's PSF model (default gaussian)")
    ap.add_argument("--upscale", type=int, default=1,
                    help="resize each texture up by this factor first: larger frames (and window) of the same scene")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    rows, ratios = [], []
    for lens in args.lenses.split(","):
        for tex in args.textures.split(","):
            src = tex if args.upscale == 1 else cv2.resize(cov.load_texture(tex), None, fx=args.upscale,
                                                           fy=args.upscale, interpolation=cv2.INTER_CUBIC)
            a = cov.texture_approach(src, lens, seed=args.seed, tracked_psf=args.tracked_psf, label=tex)
            rows.append(cov.texture_approach_summary(a))
            at = a[a["range_mm"].isin(range(200, 801, 100))]
            ratios.append(at.assign(ratio=at["blur_mean"] / at["sigma_total_px"])
                          .pivot_table(index=["lens", "texture", "setting"], columns="range_mm", values="ratio",
                                       dropna=False, sort=False))
    df = pd.concat(rows, ignore_index=True)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print("\nmedian over the textures:")
        print(df.groupby(["lens", "setting"], sort=False).median(numeric_only=True)
              .to_string(float_format=lambda x: f"{x:.3f}"))
        if args.ratios:
            r = pd.concat(ratios)
            print("\nblur / truth at each range (mm; NaN: no valid blur):")
            print(r[sorted(r.columns, reverse=True)].to_string(float_format=lambda x: f"{x:.2f}"))
    print(f"\n# {time.perf_counter() - t:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
