"""Time the camera simulation (``blurlib.simulate.camera.render``); print, assert nothing.

    .venv/bin/python benchmarks/bench_render.py [--runs N]

One 640 x 480 frame of the paper camera (25 mm lens) at 500 mm, with sensor noise: the
checkerboard and a random texture, each through a 100 px disc and in focus (the 0.4 px floor
only). One warm-up call, then N timed calls of each case; prints the best and the median ms.
A record of this machine at this moment, not a target: on a shared machine the times vary
from run to run (it was tests/test_camera.py's printed timing, which asserted nothing).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from blurlib.simulate.camera import Checkerboard, TextureTarget, render
from blurlib.simulate.optics import paper_camera


def cases():
    """(label, target, keyword arguments of render) for each timed case."""
    tex = TextureTarget(np.random.default_rng(0).random((360, 480)), width_mm=480.0)
    return [
        ("checkerboard, 100 px disc", Checkerboard(), dict(blur_circle_px=100.0)),
        ("checkerboard, in focus (0.4 px floor)", Checkerboard(), dict(blur_circle_px=0.0)),
        ("texture, 100 px disc", tex, dict(blur_circle_px=100.0)),
        ("texture, in focus (0.4 px floor)", tex, dict(blur_circle_px=0.0)),
    ]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="timed calls per case (default 3)")
    args = ap.parse_args(argv)
    cam = paper_camera("25mm")
    print(f"render, {cam.width_px} x {cam.height_px}, with noise ({args.runs} runs):"
          f"\n  {'':40s} {'best ms':>8s} {'median ms':>10s}")
    for label, target, kw in cases():
        render(cam, target, 500.0, seed=0, **kw)  # warm-up
        ms = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            render(cam, target, 500.0, seed=0, **kw)
            ms.append((time.perf_counter() - t0) * 1e3)
        print(f"  {label:40s} {min(ms):8.1f} {statistics.median(ms):10.1f}")


if __name__ == "__main__":
    main()
