"""Time the blur estimator, the central window and a monitor update; print, assert nothing.

    python benchmarks/bench_blur.py [--runs N] [--csv benchmarks/results.csv]   (make bench)

For 640x480, 1920x1080 and 4000x3000 frames (the paper camera's checkerboard at 800 mm,
rendered at 640x480 and resized, i.e. the same scene at a higher resolution), one thread
(cv2.setNumThreads(1)); N rounds after a warm-up (fewer at the larger sizes), each round timing
every operation once (interleaved, so a busy machine's interruptions hit all alike); the best
round is reported (frames/s and ratios), the median beside it:

* ``blur_map``: the full per-block map;
* ``mean_blur``: the paper's central window (the central half of each side);
* ``monitor``: one :meth:`blurlib.LoomingMonitor.update` on the same frame (blur, looming,
  moving average, warning);
* ``map texture``, ``win texture`` (640x480 only): ``blur_map`` and the central window with
  the opt-in texture model (``texture=True``), whose cost the targets do not cover; the
  summary prints their ratios to the re-blurs and to ``texture=False``;
* ``two re-blurs``: ``cv2.GaussianBlur`` of the float32 grey frame at sigma 1 and 2 px, timed in
  the same run: the yardstick of the ratios, which compare across machines far better than
  frames/s on a shared, busy one;
* ``own filters``: exactly the filtering the estimator performs
  (``blurlib.estimate.pipeline._reblur_filters``), so ``blur_map / own filters`` shows what the rest
  (noise, edges, peaks, inversion, blending) costs on top;
* ``b2b ms`` (640x480 only): the best of the same number of calls of each operation timed back
  to back (warm caches, no other operation in between), beside the interleaved rounds: on a
  shared machine the interleaved rounds scatter by 30 % and more, and the two views together
  say more than either; the targets are read from the interleaved rounds, as before;
* peak memory: ``tracemalloc``'s peak of one call (NumPy and OpenCV arrays; OpenCV's internal
  scratch buffers are not traced) and, at 4000x3000, the peak resident memory (VmHWM) of a
  fresh process that makes the frame and runs ``blur_map`` once.

Every row also goes to ``benchmarks/results.csv`` (overwritten; git keeps the earlier runs).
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
from blurlib.simulate import camera, optics
from blurlib import estimate

HERE = Path(__file__).resolve().parent
SIZES = {"640x480": (640, 480), "1920x1080": (1920, 1080), "4000x3000": (4000, 3000)}
TARGETS = (
    "targets (issue 13): full-frame VGA blur_map <= 5x two re-blurs; central-window mean_blur <= 2x; "
    "monitor update <= 1.3x mean_blur; 4000x3000 peak memory < 1.5 GB"
)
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
    cam = optics.paper_camera("25mm")
    return camera.render(cam, camera.Checkerboard(), 800.0, seed=1).image


def texture_frame() -> np.ndarray:
    """A 640x480 natural-texture frame (uint8): scikit-image's bundled grass (512x512)
    resized, blurred by a 1.5 px Gaussian, with noise of std 1 grey level (seed 0)."""
    from blurlib.analysis.coverage import load_texture

    img = cv2.resize(load_texture("grass").astype(np.float32), (640, 480), interpolation=cv2.INTER_LINEAR)
    img = cv2.GaussianBlur(img, (0, 0), 1.5) + np.random.default_rng(0).normal(0.0, 1.0, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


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


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=9, help="timed runs at 640x480 (a third at 1920x1080, 1 at 4000x3000)")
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
    print(f"# {started}, {platform.machine()} {os.cpu_count()} CPUs, load average {load:.1f}, one thread")
    print(f"# {TARGETS}")
    vga = base_frame()
    head = (f"{'frame':10s} {'operation':12s} {'best ms':>9s} {'median ms':>9s} {'frames/s':>9s} "
            f"{'x re-blurs':>10s} {'peak MiB':>9s} {'b2b ms':>8s} {'b2b x':>6s}")
    print(head)
    rows, res = [], {}
    for size in SIZES:
        img = frame(size, vga)
        runs = max(1, a.runs if size == "640x480" else a.runs // 3 if size == "1920x1080" else 1)
        warm = size != "4000x3000"  # caches are warm from the smaller sizes
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32) if img.ndim == 3 else img.astype(np.float32)
        mon = blurlib.LoomingMonitor(speed=20.0, r_min=300.0, history=0)

        def reblurs():
            cv2.GaussianBlur(grey, (0, 0), 1.0)
            cv2.GaussianBlur(grey, (0, 0), 2.0)

        ops = {
            "two re-blurs": reblurs,
            "own filters": lambda: estimate.pipeline._reblur_filters(img),
            "blur_map": lambda: blurlib.blur_map(img),
            "mean_blur": lambda: blurlib.mean_blur(img, 0.5),
            "monitor": lambda: mon.update(img),
        }
        if size == "640x480":  # the opt-in texture model (its tables are built in the warm-up)
            ops["map texture"] = lambda: blurlib.blur_map(img, texture=True)
            ops["win texture"] = lambda: blurlib.mean_blur(img, 0.5, texture=True)
        times = _interleaved_times(ops, runs, warm)
        t = {name: min(ts) for name, ts in times.items()}
        b2b = _back_to_back(ops, runs) if size == "640x480" else {}
        med = {name: statistics.median(ts) for name, ts in times.items()}
        traced = ("blur_map", "mean_blur", "monitor") if size != "4000x3000" else ("blur_map",)
        peaks = {name: _traced_peak(ops[name]) for name in traced}
        for name in ops:
            ratio = t[name] / t["two re-blurs"]
            pk = peaks.get(name, float("nan"))
            bb = b2b.get(name, float("nan"))
            bbr = bb / b2b["two re-blurs"] if b2b else float("nan")
            print(f"{size:10s} {name:12s} {1e3 * t[name]:9.1f} {1e3 * med[name]:9.1f} {1 / t[name]:9.1f} "
                  f"{ratio:10.2f} {pk:9.0f} {1e3 * bb:8.2f} {bbr:6.2f}")
            rows.append({"utc": started, "cpus": os.cpu_count(), "load_1min": round(load, 2),
                         "frame": size, "operation": name, "runs": runs, "ms_best": round(1e3 * t[name], 3),
                         "ms_median": round(1e3 * med[name], 3), "frames_per_s": round(1 / t[name], 3),
                         "ratio_to_two_reblurs": round(ratio, 3), "peak_traced_MiB": round(pk, 1),
                         "ms_back_to_back": round(1e3 * bb, 3), "ratio_back_to_back": round(bbr, 3)})
        res[size] = t
        if b2b:
            res["b2b"] = b2b
    before, hwm = fresh_process_peak()
    print(f"4000x3000 blur_map in a fresh process: resident {before:.0f} MiB before, peak {hwm:.0f} MiB "
          f"(+{hwm - before:.0f} MiB)")
    rows.append({"utc": started, "cpus": os.cpu_count(), "load_1min": round(load, 2), "frame": "4000x3000",
                 "operation": "blur_map peak RSS (fresh process)", "runs": 1, "ms_best": float("nan"),
                 "ms_median": float("nan"),
                 "frames_per_s": float("nan"), "ratio_to_two_reblurs": float("nan"),
                 "peak_traced_MiB": round(hwm, 1), "ms_back_to_back": float("nan"),
                 "ratio_back_to_back": float("nan")})
    v = res["640x480"]
    print("targets:")
    print(f"  full-frame VGA blur_map / two re-blurs     = {v['blur_map'] / v['two re-blurs']:6.2f}   (target <= 5)")
    print(f"  central-window mean_blur / two re-blurs    = {v['mean_blur'] / v['two re-blurs']:6.2f}   (target <= 2)")
    print(f"  monitor update / mean_blur, same frame     = {v['monitor'] / v['mean_blur']:6.2f}   (target <= 1.3)")
    print(f"  4000x3000 peak memory (fresh process RSS)  = {hwm / 1024:6.2f} GB (target < 1.5)")
    print(f"  texture=True: blur_map / two re-blurs {v['map texture'] / v['two re-blurs']:.2f} "
          f"({v['map texture'] / v['blur_map']:.2f}x texture=False), central window "
          f"{v['win texture'] / v['two re-blurs']:.2f} ({v['win texture'] / v['mean_blur']:.2f}x)  (no target)")
    w = res["b2b"]
    print(f"  (back to back: blur_map {w['blur_map'] / w['two re-blurs']:.2f}, "
          f"mean_blur {w['mean_blur'] / w['two re-blurs']:.2f}, "
          f"monitor / mean_blur {w['monitor'] / w['mean_blur']:.2f})")
    print(f"fps_vga={1 / v['blur_map']:.1f} ratio_vga={v['blur_map'] / v['two re-blurs']:.2f} "
          f"ratio_vga_own_filters={v['blur_map'] / v['own filters']:.2f}")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            fh.write(CSV_HEADER)
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        print(f"written {a.csv}")


if __name__ == "__main__":
    main()
