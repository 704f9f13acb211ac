"""Time the blur estimator on the frames a robot sees; print the targets met or not, assert nothing.

    python benchmarks/bench_blur.py [--runs N] [--csv benchmarks/results.csv]   (make bench)

One thread (cv2.setNumThreads(1), ``workers=1``) unless a row says ``workers=2``; N rounds
after a warm-up (fewer at the larger sizes), each round timing every operation once
(interleaved, so a busy machine's interruptions hit all alike); the best round is reported
(frames/s and ratios), the median beside it. At 640x480, four frames (issue 29):

* ``bench``: the paper camera's 25 mm checkerboard rendered at 800 mm (few edges: big
  squares, about 7 px of blur);
* ``dense``: an edge-dense checkerboard (``patterns.checkerboard``: squares of 24 px, a 2 px
  Gaussian blur, noise std 1 grey level, seed 0);
* ``grass``: a natural texture (scikit-image's grass, resized, blurred by 1.5 px, noise 1:
  :func:`texture_frame`);
* ``fpd``: a real frame of the fpd-xp005 sample (``data/fpd-xp005``, 400x400 JPEG, resized
  to 640x480 by linear interpolation; left out if the sample is missing);

each with four settings, ``default`` (the Gaussian model), ``disc`` (``psf="disc"``),
``texture`` (``texture=True``) and ``disc+texture``, and two operations, ``map`` (the full
``blur_map``) and ``win`` (``mean_blur`` over the central window, the central half of each
side). Beside them, in the same rounds:

* ``two re-blurs``: ``cv2.GaussianBlur`` of the float32 grey frame at sigma 1 and 2 px: the
  yardstick of the ratios, which compare across machines far better than frames/s on a
  shared, busy one;
* ``own filters``: exactly the filtering the estimator performs
  (``blurlib.estimate.pipeline._reblur_filters``), so ``map / own filters`` shows what the
  rest (noise, edges, peaks, inversion, blending) costs on top;
* ``monitor``: one :meth:`blurlib.LoomingMonitor.update` on the bench frame;
* ``b2b ms`` (640x480 only): the best of the same number of calls of each operation timed back
  to back (warm caches), beside the interleaved rounds: on a shared machine the interleaved
  rounds scatter by 30 % and more; the targets are read from the interleaved rounds.

At 1920x1080 (the bench frame resized) the default map and window with one and with two
workers (``blur_map(..., workers=2)``: the levels' measurement split over two threads), and
at 4000x3000 one round of the map and the peak resident memory (VmHWM) of a fresh process
running it; ``peak MiB`` is ``tracemalloc``'s peak of one call (NumPy and OpenCV arrays).

Every row also goes to ``benchmarks/results.csv`` (overwritten; git keeps the earlier runs);
the targets of issue 29 (and of issue 13 before it) are printed last, each as met / NOT met
with the measured ratio.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

import blurlib
from blurlib.simulate import camera, optics, patterns
from blurlib import estimate

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SIZES = {"640x480": (640, 480), "1920x1080": (1920, 1080), "4000x3000": (4000, 3000)}
#: the real frame of the benchmark (one of the fpd-xp005 sample's, in focus about mid-way)
FPD_FRAME = ROOT / "data" / "fpd-xp005" / "img" / "rep1" / "img1" / "XP005_Z-30X0Y0@1#1.jpg"
#: the settings each 640x480 frame is measured with (keyword arguments of blur_map, mean_blur)
SETTINGS = {"default": {}, "disc": {"psf": "disc"}, "texture": {"texture": True},
            "disc+texture": {"psf": "disc", "texture": True}}
CSV_HEADER = """\
# blurlib benchmark: written by `make bench` (benchmarks/bench_blur.py); overwritten each run.
# A record, not a target: measured on whatever machine ran it, often a shared, busy one, so
# ms and frames/s vary from run to run; the ratios (to two cv2.GaussianBlur re-blurs, sigma 1
# and 2, timed interleaved in the same run; best of the rounds) compare far better.
# Nothing is asserted on these numbers.
"""


def _interleaved_times(ops: dict, runs: int, warm: bool) -> dict:
    """Per operation, the times (s) of ``runs`` rounds, each round timing every operation once.

    Interleaving spreads a busy machine's interruptions over all operations alike, so the
    ratios within a run hold better than back-to-back blocks of one operation would.
    """
    if warm:
        for fn in ops.values():
            fn()
    times = {name: [] for name in ops}
    for _ in range(runs):
        for name, fn in ops.items():
            t = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t)
    return times


def _back_to_back(ops: dict, runs: int) -> dict:
    """Per operation, the best time (s) of ``runs`` calls timed back to back (after one warm call)."""
    best = {}
    for name, fn in ops.items():
        fn()
        ts = []
        for _ in range(runs):
            t = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t)
        best[name] = min(ts)
    return best


def _traced_peak(fn) -> float:
    """Peak traced memory (MiB) of one call."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def base_frame() -> np.ndarray:
    """The bench frame: the paper camera's 25 mm checkerboard rendered at 800 mm (640x480 RGB)."""
    cam = optics.paper_camera("25mm")
    return camera.render(cam, camera.Checkerboard(), 800.0, seed=1).image


def dense_frame() -> np.ndarray:
    """An edge-dense 640x480 checkerboard (uint8): squares of 24 px, blurred by a 2 px
    Gaussian, noise std 1 grey level (seed 0)."""
    return patterns.checkerboard(2.0, 24.0, (480, 640), noise=1.0, seed=0)


def texture_frame() -> np.ndarray:
    """A 640x480 natural-texture frame (uint8): scikit-image's bundled grass (512x512)
    resized, blurred by a 1.5 px Gaussian, with noise of std 1 grey level (seed 0)."""
    from blurlib.analysis.coverage import load_texture

    img = cv2.resize(load_texture("grass").astype(np.float32), (640, 480), interpolation=cv2.INTER_LINEAR)
    img = cv2.GaussianBlur(img, (0, 0), 1.5) + np.random.default_rng(0).normal(0.0, 1.0, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def fpd_frame() -> np.ndarray | None:
    """:data:`FPD_FRAME` (RGB) resized to 640x480 by linear interpolation; None if missing."""
    img = cv2.imread(str(FPD_FRAME), cv2.IMREAD_COLOR)
    if img is None:
        return None
    return cv2.resize(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), (640, 480), interpolation=cv2.INTER_LINEAR)


def vga_frames() -> dict:
    """The 640x480 frames by name (``fpd`` only where the sample is present)."""
    out = {"bench": base_frame(), "dense": dense_frame(), "grass": texture_frame()}
    fpd = fpd_frame()
    if fpd is not None:
        out["fpd"] = fpd
    return out


def frame(size: str, vga=None) -> np.ndarray:
    vga = base_frame() if vga is None else vga
    w, h = SIZES[size]
    return vga if (w, h) == vga.shape[1::-1] else cv2.resize(vga, (w, h), interpolation=cv2.INTER_LINEAR)


def _child_peak():
    """Run in a fresh process: one 4000x3000 blur_map; print resident memory (MiB)."""
    cv2.setNumThreads(1)
    img = frame("4000x3000")

    def status(key):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key):
                return int(line.split()[1]) / 1024
        return float("nan")

    before = status("VmRSS")
    blurlib.blur_map(img)
    print(f"{before:.1f} {status('VmHWM'):.1f}")


def fresh_process_peak():
    """(RSS before, peak RSS) in MiB of a fresh process running one 4000x3000 blur_map."""
    if not Path("/proc/self/status").exists():
        return float("nan"), float("nan")
    out = subprocess.run([sys.executable, __file__, "--child-peak"], capture_output=True, text=True,
                         check=True).stdout.split()
    return float(out[-2]), float(out[-1])


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) if img.ndim == 3 else img.astype(np.float32)


def _reblurs(img: np.ndarray):
    """The yardstick: two cv2.GaussianBlur re-blurs (sigma 1 and 2 px) of the float32 grey frame."""
    grey = _grey(img)

    def run():
        cv2.GaussianBlur(grey, (0, 0), 1.0)
        cv2.GaussianBlur(grey, (0, 0), 2.0)

    return run


def _ops_vga(frames: dict) -> dict:
    """The 640x480 operations, keyed by (frame, setting, operation, workers)."""
    bench = frames["bench"]
    mon = blurlib.LoomingMonitor(speed=20.0, r_min=300.0, history=0)
    ops = {("bench", "-", "two re-blurs", 1): _reblurs(bench),
           ("bench", "-", "own filters", 1): lambda: estimate.pipeline._reblur_filters(bench),
           ("bench", "default", "monitor", 1): lambda: mon.update(bench)}
    for name, img in frames.items():
        for setting, kw in SETTINGS.items():
            ops[(name, setting, "map", 1)] = lambda img=img, kw=kw: blurlib.blur_map(img, **kw)
            ops[(name, setting, "win", 1)] = lambda img=img, kw=kw: blurlib.mean_blur(img, 0.5, **kw)
    return ops


def _ops_large(img: np.ndarray, size: str) -> dict:
    """The operations at 1920x1080 (one and two workers) and 4000x3000 (the map only)."""
    ops = {("bench", "-", "two re-blurs", 1): _reblurs(img),
           ("bench", "-", "own filters", 1): lambda: estimate.pipeline._reblur_filters(img),
           ("bench", "default", "map", 1): lambda: blurlib.blur_map(img)}
    if size == "1920x1080":
        ops[("bench", "default", "map", 2)] = lambda: blurlib.blur_map(img, workers=2)
        ops[("bench", "default", "win", 1)] = lambda: blurlib.mean_blur(img, 0.5)
        ops[("bench", "default", "win", 2)] = lambda: blurlib.mean_blur(img, 0.5, workers=2)
    return ops


def _targets(res: dict, frames, hwm: float) -> list:
    """(text, measured, limit, kind) per target: kind "<=" (ratio at most the limit) or ">="."""
    v, h = res["640x480"], res["1920x1080"]
    reb = v[("bench", "-", "two re-blurs", 1)]
    out = []
    for name in frames:
        def r(setting, op):
            return v[(name, setting, op, 1)] / reb

        out.append((f"{name}: default blur_map / two re-blurs", r("default", "map"), 5.0, "<="))
        out.append((f"{name}: default central-window mean_blur / two re-blurs", r("default", "win"), 2.0, "<="))
        out.append((f"{name}: psf='disc' blur_map / two re-blurs", r("disc", "map"), 6.0, "<="))
        if name == "grass":
            out.append((f"{name}: texture=True blur_map / two re-blurs", r("texture", "map"), 8.0, "<="))
        out.append((f"{name}: disc + texture blur_map / two re-blurs", r("disc+texture", "map"), 10.0, "<="))
    hreb = h[("bench", "-", "two re-blurs", 1)]
    m1, m2 = h[("bench", "default", "map", 1)], h[("bench", "default", "map", 2)]
    out.append((f"1920x1080: default blur_map / two re-blurs ({1 / m1:.1f} frames/s)", m1 / hreb, 5.0, "<="))
    out.append((f"1920x1080: blur_map, two workers' speed-up over one ({1 / m2:.1f} frames/s)", m1 / m2, 1.7, ">="))
    w1, w2 = h[("bench", "default", "win", 1)], h[("bench", "default", "win", 2)]
    out.append(("1920x1080: mean_blur, two workers' speed-up over one (no target)", w1 / w2, float("nan"), ">="))
    out.append(("bench: monitor update / mean_blur, same frame (issue 13)",
                v[("bench", "default", "monitor", 1)] / v[("bench", "default", "win", 1)], 1.3, "<="))
    out.append(("4000x3000: peak memory, fresh process RSS (GB; issue 13)", hwm / 1024, 1.5, "<="))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=9,
                   help="timed runs at 640x480 (half as many at 1920x1080, 1 at 4000x3000)")
    p.add_argument("--csv", default=str(HERE / "results.csv"), help="results file ('' for none)")
    p.add_argument("--child-peak", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.runs < 1:
        p.error(f"--runs must be >= 1, got {a.runs}")
    if a.child_peak:
        _child_peak()
        return
    cv2.setNumThreads(1)
    started = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# {started}, {platform.machine()} {os.cpu_count()} CPUs, load average {load:.1f}, "
          "one thread unless workers=2")
    frames = vga_frames()
    if "fpd" not in frames:
        print(f"# {FPD_FRAME} missing (make data-real): the fpd rows are left out")
    head = (f"{'size':9s} {'frame':6s} {'setting':12s} {'operation':12s} {'wk':>2s} {'best ms':>8s} "
            f"{'median':>8s} {'frames/s':>8s} {'x re-blurs':>10s} {'peak MiB':>8s} {'b2b ms':>8s} {'b2b x':>6s}")
    print(head)
    rows, res = [], {}
    for size in SIZES:
        img = frames["bench"] if size == "640x480" else frame(size, frames["bench"])
        runs = a.runs if size == "640x480" else max(1, a.runs // 2) if size == "1920x1080" else 1
        ops = _ops_vga(frames) if size == "640x480" else _ops_large(img, size)
        times = _interleaved_times(ops, runs, warm=size != "4000x3000")  # warm from the smaller sizes
        t = {k: min(ts) for k, ts in times.items()}
        med = {k: statistics.median(ts) for k, ts in times.items()}
        b2b = _back_to_back(ops, runs) if size == "640x480" else {}
        yard = ("bench", "-", "two re-blurs", 1)
        traced = [k for k in ops if k[0] == "bench" and k[1] == "default" and k[3] == 1]
        peaks = {k: _traced_peak(ops[k]) for k in (traced if size != "4000x3000" else traced[:1])}
        for k in ops:
            name, setting, op, wk = k
            ratio = t[k] / t[yard]
            pk = peaks.get(k, float("nan"))
            bb = b2b.get(k, float("nan"))
            bbr = bb / b2b[yard] if b2b else float("nan")
            print(f"{size:9s} {name:6s} {setting:12s} {op:12s} {wk:2d} {1e3 * t[k]:8.2f} {1e3 * med[k]:8.2f} "
                  f"{1 / t[k]:8.1f} {ratio:10.2f} {pk:8.0f} {1e3 * bb:8.2f} {bbr:6.2f}")
            rows.append({"utc": started, "cpus": os.cpu_count(), "load_1min": round(load, 2), "size": size,
                         "frame": name, "setting": setting, "operation": op, "workers": wk, "runs": runs,
                         "ms_best": round(1e3 * t[k], 3), "ms_median": round(1e3 * med[k], 3),
                         "frames_per_s": round(1 / t[k], 3), "ratio_to_two_reblurs": round(ratio, 3),
                         "peak_traced_MiB": round(pk, 1), "ms_back_to_back": round(1e3 * bb, 3),
                         "ratio_back_to_back": round(bbr, 3)})
        res[size] = t
    before, hwm = fresh_process_peak()
    print(f"4000x3000 blur_map in a fresh process: resident {before:.0f} MiB before, peak {hwm:.0f} MiB "
          f"(+{hwm - before:.0f} MiB)")
    nan = float("nan")
    rows.append({**{k: nan for k in rows[0]}, "utc": started, "cpus": os.cpu_count(), "load_1min": round(load, 2),
                 "size": "4000x3000", "frame": "bench", "setting": "default",
                 "operation": "blur_map peak RSS (fresh process)", "workers": 1, "runs": 1,
                 "peak_traced_MiB": round(hwm, 1)})
    print("targets (issue 29; one thread unless said; ratios to the two re-blurs of the same frame size):")
    n_met = 0
    targets = _targets(res, frames, hwm)
    for text, val, lim, kind in targets:
        if lim != lim:
            print(f"  {'':8s} {text:72s} {val:6.2f}")
            continue
        ok = val <= lim if kind == "<=" else val >= lim
        n_met += ok
        print(f"  {'met' if ok else 'NOT met':8s} {text:72s} {val:6.2f}  (target {kind} {lim:g})")
    print(f"  {n_met} of {sum(1 for t in targets if t[2] == t[2])} targets met")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            fh.write(CSV_HEADER)
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"written {a.csv}")


if __name__ == "__main__":
    main()
