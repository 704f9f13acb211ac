"""Save or compare blur maps over a broad set of inputs: a speed change must not change results.

    python scripts/compare_maps.py save REF.npz      (on the code before the change)
    python scripts/compare_maps.py compare REF.npz   (on the code after it)

The two checkouts: the script measures the ``blurlib`` of the checkout it lies in (its root goes
first on ``sys.path``, ahead of the environment's editable install of the main checkout), so
the code before a change can be a worktree of it, e.g.::

    git worktree add --detach /tmp/before HEAD
    (cd /tmp/before && ../path/to/.venv/bin/python -m blurlib dev warm)        # its own cache
    .venv/bin/python /tmp/before/scripts/compare_maps.py save /tmp/ref.npz
    .venv/bin/python scripts/compare_maps.py compare /tmp/ref.npz

The inputs: the benchmark's rendered checkerboard (640x480 and 1920x1080), the camera's
rendered disc frames at several ranges, pattern images (Gaussian and disc steps, checkerboards,
bars, gratings, an RGB and a uint16 frame, a clipped one, a noiseless float one), the
fpd-xp005 sample frames in data/fpd-xp005 (if present); each with ``psf="gaussian"`` and
``psf="disc"``, the full map and windows (the central half, corners, a rectangle). With
``texture=True`` (keys ``tex|...``, :func:`texture_inputs`): the benchmark frame, a 640x480
natural-texture frame, rendered natural textures (Gaussian and disc), a rendered checkerboard
and the fpd-xp005 frames; maps, windows, blocks of 8 and 24 px, three maps with
``lines=True`` too. Compared:
``status``, ``level``, ``model``, ``n_edge`` identical; ``sigma`` and ``misfit`` NaN at the
same blocks and within ``--rtol`` (default 1e-12) relative; window means the same way.
Prints the worst case per key; exits 1 on any difference beyond the tolerance.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # this checkout's blurlib, not the editable install's
    sys.path.insert(0, str(ROOT))

import blurlib  # noqa: E402
from blurlib.simulate import camera, optics, patterns  # noqa: E402
from blurlib.analysis import coverage  # noqa: E402

KEYS = ("sigma", "status", "level", "model", "n_edge", "misfit")


def windows(shape):
    """The central half, a central 0.3, a corner and an off-centre rectangle (px)."""
    H, W = shape[:2]
    return (None, 0.3, (0, 0, W // 3, H // 3), (W // 5, H // 8, (2 * W) // 3, (3 * H) // 5))


def inputs():
    cam = optics.paper_camera("25mm")
    vga = camera.render(cam, camera.Checkerboard(), 800.0, seed=1).image
    yield "bench_vga", vga
    yield "bench_1080", cv2.resize(vga, (1920, 1080), interpolation=cv2.INTER_LINEAR)
    for d in (300.0, 450.0, 600.0, 900.0):
        yield f"render_disc_{int(d)}", camera.render(cam, camera.Checkerboard(), d, seed=2).image
    yield "render_gauss_500", camera.render(cam, camera.Checkerboard(), 500.0, psf="gaussian", seed=3).image
    for s in (0.7, 2.0, 5.0):
        yield f"step_{s}", patterns.step_edge(s, (160, 200), theta=0.4, seed=4)
        yield f"disc_step_{s}", patterns.disc_step_edge(s, (160, 200), theta=0.9, seed=5)
    for s in (1.0, 3.0, 9.0):
        yield f"checker_{s}", patterns.checkerboard(s, 24.0, seed=6)
        yield f"disc_checker_{s}", patterns.disc_checkerboard(s, 30.0, seed=7)
    yield "bar", patterns.bar(1.5, 4.0, (160, 160), theta=0.2, seed=8)
    yield "grating", patterns.grating(1.5, 3.0, (160, 160), theta=0.5, seed=9)
    c = patterns.checkerboard(2.0, 20.0, (240, 320), seed=10)
    yield "rgb", np.dstack([c, np.roll(c, 3, axis=1), c[:, ::-1]]).astype(np.uint8)
    yield "uint16", (c.astype(np.uint16) * 257)
    yield "clipped", np.clip(c.astype(np.int32) * 2 - 60, 0, 255).astype(np.uint8)
    yield "float_noiseless", patterns.checkerboard(2.5, 20.0, (240, 320), noise=0.0, quantise=False) / 255.0
    yield "odd_shape", patterns.checkerboard(2.0, 17.0, (203, 317), seed=11)
    for p in sorted((ROOT / "data" / "fpd-xp005" / "img").rglob("*.jpg"))[::6]:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is not None:
            yield f"fpd_{p.parent.name}_{p.stem}", cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def texture_inputs():
    """Frames for the texture model's cases: ``(name, image, psfs)``."""
    cam = optics.paper_camera("25mm")
    vga = camera.render(cam, camera.Checkerboard(), 800.0, seed=1).image
    yield "bench_vga", vga, ("gaussian", "disc")
    yield "grass_vga", texture_frame(), ("gaussian", "disc")
    for name, s in (("grass", 2.0), ("gravel", 1.0), ("brick", 4.0), ("astronaut", 2.0)):
        tex = coverage.load_texture(name)
        yield f"{name}_{s}", coverage.render_texture(tex, s, seed=12).image, ("gaussian",)
        yield f"{name}_{s}_disc", coverage.render_texture(tex, s, "disc", seed=13).image, ("disc",)
    yield "render_disc_450", camera.render(cam, camera.Checkerboard(), 450.0, seed=2).image, ("gaussian", "disc")
    for p in sorted((ROOT / "data" / "fpd-xp005" / "img").rglob("*.jpg"))[::12]:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is not None:
            yield f"fpd_{p.parent.name}_{p.stem}", cv2.cvtColor(img, cv2.COLOR_BGR2RGB), ("gaussian", "disc")


def texture_frame() -> np.ndarray:
    """A 640x480 natural-texture frame: scikit-image's grass, resized, blurred by 1.5 px, with
    noise of std 1 (uint8); bench_blur.py's ``texture_frame``."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_blur

    return bench_blur.texture_frame()


def measure_texture() -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _measure_texture()


def _measure_texture() -> dict:
    out = {}
    for name, img, psfs in texture_inputs():
        for psf in psfs:
            bm = blurlib.blur_map(img, psf=psf, texture=True)
            for k in KEYS:
                out[f"tex|{name}|{psf}|map|{k}"] = np.asarray(getattr(bm, k))
            for i, win in enumerate(windows(img.shape)):
                out[f"tex|{name}|{psf}|mean{i}|value"] = np.float64(blurlib.mean_blur(img, win, psf=psf, texture=True))
        if name in ("bench_vga", "grass_vga", "grass_2.0"):  # with the line model too
            bm = blurlib.blur_map(img, lines=True, texture=True)
            for k in KEYS:
                out[f"tex|{name}|gaussian|lines_map|{k}"] = np.asarray(getattr(bm, k))
        for b in (8, 24):
            bm = blurlib.blur_map(img, block=b, texture=True)
            for k in ("sigma", "status", "model"):
                out[f"tex|{name}|gaussian|block{b}|{k}"] = np.asarray(getattr(bm, k))
            out[f"tex|{name}|gaussian|mean_block{b}|value"] = np.float64(
                blurlib.mean_blur(img, 0.5, block=b, texture=True))
    return out


def measure(only: str = "all") -> dict:
    out = {}
    if only == "texture":
        return measure_texture()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, img in inputs():
            for psf in ("gaussian", "disc"):
                bm = blurlib.blur_map(img, psf=psf)
                for k in KEYS:
                    out[f"{name}|{psf}|map|{k}"] = np.asarray(getattr(bm, k))
                for i, win in enumerate(windows(img.shape)):
                    out[f"{name}|{psf}|mean{i}|value"] = np.float64(blurlib.mean_blur(img, win, psf=psf))
            out[f"{name}|gaussian|block8|sigma"] = blurlib.blur_map(img, block=8).sigma
            out[f"{name}|gaussian|mean_block24|value"] = np.float64(blurlib.mean_blur(img, 0.5, block=24))
    if only == "all":
        out.update(measure_texture())
    return out


def compare(ref: dict, new: dict, rtol: float) -> int:
    bad = 0
    worst = 0.0
    missing = sorted(set(ref) ^ set(new))
    for k in missing:
        print(f"only in one: {k}")
        bad += 1
    for k in sorted(set(ref) & set(new)):
        a, b = np.asarray(ref[k]), np.asarray(new[k])
        if a.shape != b.shape:
            print(f"{k}: shape {a.shape} != {b.shape}")
            bad += 1
            continue
        if a.dtype.kind == "f":
            na, nb = np.isnan(a), np.isnan(b)
            if (na != nb).any():
                print(f"{k}: NaN at {int((na != nb).sum())} different blocks")
                bad += 1
                continue
            fa, fb = a[~na], b[~nb]
            rel = np.abs(fa - fb) / np.maximum(np.abs(fa), 1e-300) if fa.size else np.zeros(0)
            r = float(rel.max()) if rel.size else 0.0
            worst = max(worst, r)
            if r > rtol:
                print(f"{k}: relative difference {r:.3g} > {rtol:g}")
                bad += 1
        elif not np.array_equal(a, b):
            print(f"{k}: {int((a != b).sum())} of {a.size} differ")
            bad += 1
    print(f"{len(ref)} arrays compared; largest relative sigma/misfit/mean difference {worst:.3g}; "
          f"{bad} beyond tolerance")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("save", "compare"))
    ap.add_argument("path")
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--only", choices=("all", "texture", "edges"), default="all",
                    help="all cases, only the texture=True ones (tex|...) or only the others; "
                         "compare checks the reference's keys of that set")
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    new = measure(a.only)
    if a.mode == "save":
        np.savez_compressed(a.path, **new)
        print(f"saved {len(new)} arrays to {a.path} (blurlib at {blurlib.__file__})")
        return 0
    with np.load(a.path) as z:
        ref = {k: z[k] for k in z.files}
    if a.only != "all":
        ref = {k: v for k, v in ref.items() if k.startswith("tex|") == (a.only == "texture")}
    return compare(ref, new, a.rtol)


if __name__ == "__main__":
    sys.exit(main())
