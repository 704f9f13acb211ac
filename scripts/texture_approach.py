"""The paper's approach with a natural texture as the target: blur and looming per estimator.

For each lens and texture (scikit-image's, printed to fill the frame at 1 m;
:func:`blurlib.coverage.texture_approach`), the camera focused at 1 m approaches in 20 mm steps
to 200 mm through a disc PSF, and each frame's central window is measured with the edge
models only, the texture model, and the texture model with the disc's tables. Prints, per
setting: the share of frames with a valid blur, the blur's median error and rank correlation
with the truth, and the looming's mean absolute error (raw, moving average 15, Kalman;
1/frame) over the valid frames (:func:`blurlib.coverage.texture_approach_summary`). The
checkerboard's, for comparison, are in figures/summary.csv. Measures and prints; asserts
nothing.

Usage::

    .venv/bin/python scripts/texture_approach.py [--lenses 25mm,8mm,4.3mm] [--textures grass,gravel,astronaut,coffee]
"""

from __future__ import annotations

import argparse
import sys
import time

import pandas as pd

from blurlib import coverage as cov


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lenses", default="25mm,8mm,4.3mm", help="comma-separated lens presets")
    ap.add_argument("--textures", default="grass,gravel,astronaut,coffee",
                    help="comma-separated scikit-image textures (coverage.DEV_TEXTURES, HELD_OUT_TEXTURES)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    rows = []
    for lens in args.lenses.split(","):
        for tex in args.textures.split(","):
            rows.append(cov.texture_approach_summary(cov.texture_approach(tex, lens, seed=args.seed)))
    df = pd.concat(rows, ignore_index=True)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print("\nmedian over the textures:")
        print(df.groupby(["lens", "setting"], sort=False).median(numeric_only=True)
              .to_string(float_format=lambda x: f"{x:.3f}"))
    print(f"\n# {time.perf_counter() - t:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
