"""Time the blur estimator against the Gaussian filtering it needs; print, assert nothing.

    python benchmarks/bench_blur.py [--runs N]

Single-threaded (cv2.setNumThreads(1)); median of N runs after a warm-up. The 'filters'
column times exactly the filtering the estimator performs (luminance, the Gaussian pyramid and
the separable Gaussian-derivative convolutions, float32, `estimate._reblur_filters`), so the
ratio estimator / filters shows what the rest (noise estimate, edge selection, line check,
peaks, inversion, scale blending) costs on top.
"""

from __future__ import annotations

import argparse
import statistics
import time
import tracemalloc

import cv2
import numpy as np

import blurlib
from blurlib import camera, estimate, optics


def _median_time(fn, runs):
    fn()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def frames():
    cam = optics.paper_camera("25mm")
    vga = camera.render(cam, camera.Checkerboard(), 800.0, seed=1).image
    out = {"checkerboard 640x480": vga,
           "checkerboard 1920x1080": cv2.resize(vga, (1920, 1080), interpolation=cv2.INTER_LINEAR)}
    try:
        seq = blurlib.load_fpd_xp005()
        real = cv2.cvtColor(seq.frames[len(seq.frames) // 2], cv2.COLOR_RGB2GRAY)
        out["fpd-xp005 640x480"] = cv2.resize(real, (640, 480), interpolation=cv2.INTER_CUBIC)
        out["fpd-xp005 1920x1080"] = cv2.resize(real, (1920, 1080), interpolation=cv2.INTER_CUBIC)
    except FileNotFoundError as e:  # the real frames are optional for a benchmark
        print(f"# real frames not found, skipped: {e}".splitlines()[0])
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=15)
    a = p.parse_args(argv)
    cv2.setNumThreads(1)
    print(f"{'frame':24s} {'blur_map ms':>11s} {'mean_blur ms':>12s} {'filters ms':>10s} {'ratio':>6s} {'fps':>6s}")
    summary = {}
    for name, img in frames().items():
        t_map = _median_time(lambda: blurlib.blur_map(img), a.runs)
        t_mean = _median_time(lambda: blurlib.mean_blur(img), a.runs)
        t_f = _median_time(lambda: estimate._reblur_filters(img), a.runs)
        ratio = t_map / t_f
        print(f"{name:24s} {1e3 * t_map:11.1f} {1e3 * t_mean:12.1f} {1e3 * t_f:10.1f} {ratio:6.2f} {1 / t_map:6.1f}")
        summary[name] = (1 / t_map, ratio)
    big = cv2.resize(frames()["checkerboard 640x480"], (4000, 3000))
    tracemalloc.start()
    blurlib.blur_map(big)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(f"4000x3000 blur_map peak traced memory: {peak / 2**20:.0f} MiB")
    fps, ratio = summary["checkerboard 640x480"]
    print(f"fps_vga={fps:.1f} ratio_vga={ratio:.2f}")


if __name__ == "__main__":
    main()
