"""JPEG frames: how often blurlib.jpeg_steps tells them, and what blurlib.measure_noise reads.

Prints (docs/own-camera.md, "JPEG frames: give the camera's noise", quotes it):

* false findings of :func:`blurlib.jpeg_steps` on frames never compressed: synthetic
  checkerboards and gratings (``blurlib.simulate.patterns``, noise std 0-1), the camera's rendered
  checkerboards (three lenses, with and without noise) and the scikit-image textures rendered
  at 0.5-8 px (both PSFs);
* frames it misses, per JPEG quality: grey renders (the textures at 0.5-8 px, three
  checkerboards) and colour photographs (4:2:0 chroma, blurred 0-4 px, in RGB and BGR order);
* :func:`blurlib.measure_noise` of four still renders of each texture at 4 px, uncompressed and
  stored at each quality, beside each frame's own estimate.

Usage::

    .venv/bin/python scripts/jpeg_table.py

This measures and prints; it asserts nothing (tests/test_noise.py does). About 1 minute.
"""

from __future__ import annotations

import time
import warnings

import cv2
import numpy as np

import blurlib
from blurlib.analysis import coverage as cov
from blurlib.simulate import patterns
from blurlib.simulate.camera import Checkerboard, render
from blurlib.simulate.optics import paper_camera

QUALITIES = (98, 95, 90, 89, 85, 75, 60, 50, 30)


def false_findings() -> None:
    n = hits = 0
    for noise in (0.0, 0.3, 0.5, 1.0):
        for seed in range(20):
            for square in (12, 16, 24, 32):
                img = patterns.checkerboard(1.5, square, (240, 320), noise=noise, seed=seed,
                                            phase=(seed * 0.07 % 1, seed * 0.13 % 1))
                n, hits = n + 1, hits + bool(blurlib.jpeg_steps(img))
        for blur in (0.5, 1.0, 2.0):
            for width in (2.0, 4.0, 6.0, 8.0):
                img = patterns.grating(blur, width, (240, 320), noise=noise, seed=1)
                n, hits = n + 1, hits + bool(blurlib.jpeg_steps(img))
    print(f"synthetic checkerboards and gratings: {hits} false of {n}")
    n = hits = 0
    for lens in ("25mm", "8mm", "4.3mm"):
        for d in np.arange(300.0, 1500.0, 73.0):
            for noise in (True, False):
                img = render(paper_camera(lens), Checkerboard(), float(d), seed=int(d), noise=noise).image
                n, hits = n + 1, hits + bool(blurlib.jpeg_steps(img))
    for name in cov.DEV_TEXTURES + cov.HELD_OUT_TEXTURES:
        tex = cov.load_texture(name)
        for s in (0.5, 2.0, 8.0):
            for psf in ("gaussian", "disc"):
                img = cov.render_texture(tex, s, psf, seed=1).image
                n, hits = n + 1, hits + bool(blurlib.jpeg_steps(img))
    print(f"rendered checkerboards and textures: {hits} false of {n}")


def misses() -> None:
    import skimage.data as sd

    print("quality | grey frames missed | colour (4:2:0, RGB and BGR order) missed")
    for q in QUALITIES:
        n = m = 0
        for name in cov.DEV_TEXTURES + cov.HELD_OUT_TEXTURES:
            tex = cov.load_texture(name)
            for s in (0.5, 2.0, 4.0, 8.0):
                img = cov.jpeg_round_trip(cov.render_texture(tex, s, "gaussian", seed=1).image, q)
                n, m = n + 1, m + (not blurlib.jpeg_steps(img))
        for d in (400.0, 800.0, 1200.0):
            img = cov.jpeg_round_trip(render(paper_camera("25mm"), Checkerboard(), d, seed=1).image, q)
            n, m = n + 1, m + (not blurlib.jpeg_steps(img))
        cn = cm = 0
        for name in ("chelsea", "astronaut", "coffee", "rocket"):
            rgb = getattr(sd, name)()
            rgb = rgb[: rgb.shape[0] // 8 * 8, : rgb.shape[1] // 8 * 8]
            for blur in (0, 2, 4):
                src = rgb if blur == 0 else cv2.GaussianBlur(rgb, (0, 0), blur)
                bgr = cv2.imdecode(cv2.imencode(".jpg", src[..., ::-1].copy(), [cv2.IMWRITE_JPEG_QUALITY, q])[1],
                                   cv2.IMREAD_COLOR)
                for arr in (bgr, bgr[..., ::-1].copy()):
                    cn, cm = cn + 1, cm + (not blurlib.jpeg_steps(arr))
        print(f"{q:7d} | {m:3d} of {n} | {cm:3d} of {cn}")


def noise() -> None:
    print("measure_noise of 4 still renders at 4 px (grey levels); in brackets each frame's own estimate")
    print(f"{'texture':>10} | {'none':>11} | " + " | ".join(f"{q:>11}" for q in QUALITIES))
    for name in ("grass", "gravel", "chelsea", "rocket"):
        tex = cov.load_texture(name)
        raw = [cov.render_texture(tex, 4.0, "gaussian", seed=k).image for k in range(4)]
        cells = []
        for q in (None,) + QUALITIES:
            frames = raw if q is None else [cov.jpeg_round_trip(f, q) for f in raw]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", blurlib.JPEGWarning)
                own = blurlib.blur_map(frames[0]).noise_sigma * 255
            cells.append(f"{blurlib.measure_noise(frames):4.2f} ({own:4.2f})")
        print(f"{name:>10} | " + " | ".join(f"{c:>11}" for c in cells))


def main() -> int:
    t = time.perf_counter()
    false_findings()
    misses()
    noise()
    print(f"\n# {time.perf_counter() - t:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
