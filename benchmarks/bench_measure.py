"""Time the per-plane edge measurement alone (``_kernels.measure_plane``) against another checkout's.

    python benchmarks/bench_measure.py --ref /path/to/other/checkout [--runs 25]
        [--frames bench,dense,grass,fpd] [--models default,disc]

The planes are captured from ``blur_map`` of the 640x480 frames of :mod:`bench_blur` (bench,
dense, grass, fpd), every level of the default model (the one-call levels' arguments, their
planes filtered here as ``_kernels.level_sums`` filters them) and of ``psf="disc"`` (the
arguments of ``_kernels.run_measure_plane``). Each plane is measured by this checkout's kernel
and by the other checkout's (``--ref``, its ``blurlib/estimate/_kernels.py`` loaded as a module
of its own), alternately, ``--runs`` rounds; the outputs are compared bit for bit and the best
round of each printed per frame and model (the sum over the frame's levels), with the ratio
new / ref.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

import bench_blur  # noqa: E402
import blurlib  # noqa: E402
from blurlib.estimate import _kernels as kn  # noqa: E402


def load_kernels(checkout: Path):
    """Another checkout's ``_kernels`` module, loaded under a name of its own."""
    path = Path(checkout) / "blurlib" / "estimate" / "_kernels.py"
    spec = importlib.util.spec_from_file_location("ref_kernels", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["ref_kernels"] = mod
    spec.loader.exec_module(mod)
    return mod


def _planes_of_level(args):
    """The six planes ``level_sums`` filters for ``gaussian_level``'s flat arguments, and the
    arguments of ``measure_plane`` on them."""
    lum, gs, ka, kb, c0, c2, near, thr, ey0, ey1, ex0, ex1, yin, xin, f, block, gr0, gc0, nby, nbx, \
        reach, line_ratio, wide, sreach_px, stol, slack = args[:26]
    H, W = lum.shape
    planes = [np.zeros((H, W), np.float32) for _ in range(6)]
    Sx, Sy, gxi, gyi, g1x, g1y = planes
    dy0, dy1, dx0, dx1 = max(0, ey0 - wide), min(H, ey1 + wide), max(0, ex0 - wide), min(W, ex1 + wide)
    r = max(ka.size, kb.size) - 1
    sy0, sy1, sx0, sx1 = (max(0, dy0 - r), min(H, dy1 + r), max(0, dx0 - r), min(W, dx1 + r))
    m = 1 + max(c0.size, c2.size)
    qy0, qy1, qx0, qx1 = max(0, ey0 - m), min(H, ey1 + m), max(0, ex0 - m), min(W, ex1 + m)
    if qy1 > qy0 and qx1 > qx0:
        if sy1 <= sy0 or sx1 <= sx0:
            sy0, sy1, sx0, sx1 = qy0, qy1, qx0, qx1
        else:
            sy0, sy1, sx0, sx1 = min(sy0, qy0), max(sy1, qy1), min(sx0, qx0), max(sx1, qx1)
    kn.smooth_x(lum, gs, Sx, sy0, sy1, sx0, sx1)
    kn.smooth_y(lum, gs, Sy, sy0, sy1, sx0, sx1)
    kn.deriv_x2(Sy, ka, kb, gxi, g1x, dy0, dy1, dx0, dx1)
    kn.deriv_y2(Sx, ka, kb, gyi, g1y, dy0, dy1, dx0, dx1)
    outs = (np.zeros((0, 0), np.bool_), np.zeros(0, np.int64), np.zeros(0, np.int64))
    return (tuple(planes), c0, c2, near, (ey0, ey1, ex0, ex1, yin, xin), (f, block, gr0, gc0, nby, nbx),
            (thr, reach, line_ratio, False, sreach_px, stol, slack), outs)


def capture(img, **kw) -> list:
    """``measure_plane``'s arguments of every level of one ``blur_map(img, **kw)``."""
    got = []
    orig_gl, orig_mp = kn.gaussian_level, kn.run_measure_plane

    def gl(*args):
        got.append(_planes_of_level(args))
        return orig_gl(*args)

    def mp(planes, c0, c2, near, rect, grid, checks, outs, workers=1):
        got.append((tuple(np.array(p) for p in planes), c0, c2, near, rect, grid, checks, outs))
        return orig_mp(planes, c0, c2, near, rect, grid, checks, outs, workers)

    kn.gaussian_level, kn.run_measure_plane = gl, mp
    try:
        blurlib.blur_map(img, **kw)
    finally:
        kn.gaussian_level, kn.run_measure_plane = orig_gl, orig_mp
    return got


def _same(a, b) -> bool:
    for x, y in zip(a, b):
        if isinstance(x, np.ndarray):
            if x.shape != y.shape or x.tobytes() != y.tobytes():
                return False
        elif x != y:
            return False
    return True


def _time(fn, args):
    t = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--ref", required=True, help="the other checkout (its blurlib/estimate/_kernels.py)")
    p.add_argument("--runs", type=int, default=25)
    p.add_argument("--frames", default="bench,dense,grass,fpd")
    p.add_argument("--models", default="default,disc")
    a = p.parse_args(argv)
    if a.runs < 1:
        p.error(f"--runs must be >= 1, got {a.runs}")
    if not (Path(a.ref) / "blurlib" / "estimate" / "_kernels.py").is_file():
        p.error(f"--ref must be a checkout holding blurlib/estimate/_kernels.py, got {a.ref!r}")
    frames = bench_blur.vga_frames()
    for name in a.frames.split(","):
        if name not in frames:
            p.error(f"--frames: unknown frame {name!r}; expected a comma-separated list of {', '.join(frames)}")
    for model in a.models.split(","):
        if model not in ("default", "disc"):
            p.error(f"--models: unknown model {model!r}; expected a comma-separated list of default, disc")
    cv2.setNumThreads(1)
    ref = load_kernels(Path(a.ref))
    cases = {}
    for name in a.frames.split(","):
        for model in a.models.split(","):
            kw = {} if model == "default" else {"psf": model}
            cases[(name, model)] = capture(frames[name], **kw)
    # warm both and check bit for bit
    for key, lst in cases.items():
        for args in lst:
            if not _same(kn.measure_plane(*args), ref.measure_plane(*args)):
                raise SystemExit(f"{key}: outputs differ")
    best = {key: [np.inf, np.inf] for key in cases}
    for _ in range(a.runs):
        for key, lst in cases.items():
            for j, fn in enumerate((ref.measure_plane, kn.measure_plane)):
                t = sum(_time(fn, args) for args in lst)
                best[key][j] = min(best[key][j], t)
    print(f"{'frame':8s} {'model':8s} {'ref ms':>8s} {'new ms':>8s} {'new/ref':>8s}")
    for (name, model), (tr, tn) in best.items():
        print(f"{name:8s} {model:8s} {tr * 1e3:8.3f} {tn * 1e3:8.3f} {tn / tr:8.3f}")
    print("outputs identical on every plane")


if __name__ == "__main__":
    main()
