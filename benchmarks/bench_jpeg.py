"""Time the JPEG check (``blurlib.jpeg_steps``) on frames of several kinds, optionally against
another checkout's, and compare what the two return.

    python benchmarks/bench_jpeg.py [--ref /path/to/other/checkout] [--runs 15]

The frames: six of the repository's fpd-xp005 frames (400 x 400, colour), spread over its
sequences; scikit-image's grass (grey) and astronaut (colour) at 640 x 480, each encoded as JPEG
at qualities 50, 75, 90 and 98 and not encoded; one frame of uniform noise (seed 5). Each is
checked once to warm up, then ``--runs`` rounds over all of them; the best round per frame is
printed (ms). With ``--ref`` the other checkout runs the same in a process of its own (its
``blurlib`` first on ``PYTHONPATH``), and the table shows both times, new / ref, and whether the
returned steps are identical.
"""

from __future__ import annotations

import argparse
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def frames(root: Path) -> dict:
    """The benchmark's frames by name (see the module docstring)."""
    import cv2
    import numpy as np
    from skimage import data

    out = {}
    paths = sorted((root / "data" / "fpd-xp005" / "img").rglob("*.jpg"))
    for p in paths[:: max(1, len(paths) // 6)][:6]:
        out[p.name] = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    grass = cv2.resize(data.grass(), (640, 480))
    astro = cv2.resize(data.astronaut(), (640, 480))
    for q in (50, 75, 90, 98):
        out[f"grass q{q}"] = cv2.imdecode(cv2.imencode(".jpg", grass, [cv2.IMWRITE_JPEG_QUALITY, q])[1], 0)
        out[f"astronaut q{q}"] = cv2.imdecode(cv2.imencode(".jpg", astro, [cv2.IMWRITE_JPEG_QUALITY, q])[1], 1)
    out["grass raw"] = grass
    out["astronaut raw"] = astro
    out["noise"] = np.random.default_rng(5).integers(0, 256, (480, 640), dtype=np.uint8)
    return out


def measure(runs: int) -> tuple[str, dict, dict]:
    """(where blurlib was imported from, steps per frame, best ms per frame)."""
    import blurlib

    fr = frames(ROOT)
    steps = {k: blurlib.jpeg_steps(f) for k, f in fr.items()}
    best = {k: float("inf") for k in fr}
    for _ in range(runs):
        for k, f in fr.items():
            t = time.perf_counter()
            blurlib.jpeg_steps(f)
            best[k] = min(best[k], (time.perf_counter() - t) * 1e3)
    return blurlib.__file__, steps, best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ref", help="another checkout to time and compare against")
    p.add_argument("--runs", type=int, default=15, help="rounds over all frames (default 15)")
    p.add_argument("--child", help=argparse.SUPPRESS)  # write this process's measurement here
    a = p.parse_args(argv)
    if a.runs < 1:
        p.error(f"--runs must be >= 1, got {a.runs}")
    if a.child:
        with open(a.child, "wb") as f:
            pickle.dump(measure(a.runs), f)
        return 0
    ref = None
    if a.ref:
        if not (Path(a.ref) / "blurlib" / "__init__.py").is_file():
            p.error(f"--ref must be a checkout holding blurlib/, got {a.ref!r}")
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "ref.pkl"
            env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(a.ref).resolve()), os.environ.get("PYTHONPATH", "")]))
            subprocess.run([sys.executable, __file__, "--runs", str(a.runs), "--child", str(out)],
                           env=env, check=True, cwd=tmp)
            with open(out, "rb") as f:
                ref = pickle.load(f)
    sys.path.insert(0, str(ROOT))
    where, steps, best = measure(a.runs)
    print(f"blurlib at {where}" + (f"; ref at {ref[0]}" if ref else ""))
    if ref and Path(ref[0]).resolve() == Path(where).resolve():
        print("error: the reference imported the same blurlib as this checkout", file=sys.stderr)
        return 1
    head = f"{'frame':28s} {'ms':>7s}" + (f" {'ref ms':>7s} {'new/ref':>7s} {'same':>5s}" if ref else "") + "  steps"
    print(head)
    for k in best:
        row = f"{k:28s} {best[k]:7.3f}"
        if ref:
            row += f" {ref[2][k]:7.3f} {best[k] / ref[2][k]:7.2f} {str(steps[k] == ref[1][k]):>5s}"
        print(row + f"  {steps[k]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
