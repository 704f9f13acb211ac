"""640x480 only, bench_blur.py's interleaved rounds with the disc map as a sixth operation and
the opt-in texture model (``texture=True``: the map and the central window, on the benchmark
frame and on bench_blur.texture_frame(), a natural texture, with its texture=False map and
window, the window's single-frame texture reading, ``window_texture``, and the window with
0.1 % of its pixels given as defects, ``mean_blur(defects=...)``); prints best/median ms
and the ratios to the re-blurs and of texture=True to texture=False (asserts nothing). Short
(about 25 s, 10 s of it building the window tables), to compare two checkouts run
alternately in the same session, e.g. before/after a change:

    PYTHONPATH=/path/to/other/checkout .venv/bin/python benchmarks/bench_vga.py 25
    .venv/bin/python benchmarks/bench_vga.py 25

(each line starts with the name of the checkout whose blurlib ran).
"""
import statistics
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_blur as bb  # noqa: E402

import blurlib  # noqa: E402
from blurlib import estimate  # noqa: E402

cv2.setNumThreads(1)
img = bb.base_frame()
nat = bb.texture_frame()
grey = img.astype(np.float32)
mon = blurlib.LoomingMonitor(speed=20.0, r_min=300.0, history=0)
defects = np.random.default_rng(0).random(img.shape[:2]) < 0.001  # 307 pixels repaired a frame


def reb():
    cv2.GaussianBlur(grey, (0, 0), 1.0)
    cv2.GaussianBlur(grey, (0, 0), 2.0)


ops = {"reb": reb, "filters": lambda: estimate.pipeline._reblur_filters(img), "map": lambda: blurlib.blur_map(img),
       "win": lambda: blurlib.mean_blur(img, 0.5), "mon": lambda: mon.update(img),
       "disc_map": lambda: blurlib.blur_map(img, psf="disc"),
       "map_tex": lambda: blurlib.blur_map(img, texture=True),
       "win_tex": lambda: blurlib.mean_blur(img, 0.5, texture=True),
       "nat_map": lambda: blurlib.blur_map(nat), "nat_win": lambda: blurlib.mean_blur(nat, 0.5),
       "nat_map_tex": lambda: blurlib.blur_map(nat, texture=True),
       "nat_win_tex": lambda: blurlib.mean_blur(nat, 0.5, texture=True),
       "nat_win_track": lambda: blurlib.window_texture(nat, 0.5),
       "win_defects": lambda: blurlib.mean_blur(img, 0.5, defects=defects)}
blurlib.window_texture(nat, 0.5)  # its tables (about 10 s, once per process)
t = bb._interleaved_times(ops, int(sys.argv[1]) if len(sys.argv) > 1 else 25, True)
b = {k: min(v) for k, v in t.items()}
m = {k: statistics.median(v) for k, v in t.items()}
tag = Path(blurlib.__file__).resolve().parents[1].name + " "
print(tag + " ".join(f"{k} {1e3*b[k]:.2f}/{1e3*m[k]:.2f}ms" for k in ops))
print(tag + f"ratios best: map {b['map']/b['reb']:.2f} win {b['win']/b['reb']:.2f} mon/win {b['mon']/b['win']:.2f} | median: map {m['map']/m['reb']:.2f} win {m['win']/m['reb']:.2f}")
for lab, (m_, w_, mt, wt) in (("bench", ("map", "win", "map_tex", "win_tex")),
                              ("natural", ("nat_map", "nat_win", "nat_map_tex", "nat_win_tex"))):
    print(tag + f"texture=True {lab} frame, best: map {b[mt]/b['reb']:.2f}x re-blurs ({b[mt]/b[m_]:.2f}x texture=False, "
          f"+{1e3*(b[mt]-b[m_]):.2f} ms), win {b[wt]/b['reb']:.2f}x ({b[wt]/b[w_]:.2f}x, +{1e3*(b[wt]-b[w_]):.2f} ms) | "
          f"median: map {m[mt]/m[m_]:.2f}x, win {m[wt]/m[w_]:.2f}x texture=False")
print(tag + f"window_texture natural frame, best: {b['nat_win_track']/b['reb']:.2f}x re-blurs, "
      f"{b['nat_win_track']/b['nat_win_tex']:.2f}x the texture=True window, {b['nat_win_track']/b['nat_win']:.2f}x the "
      f"texture=False window")
print(tag + f"defects: the window with 0.1 % of the pixels repaired first, best: {b['win_defects']/b['win']:.2f}x "
      f"the window (+{1e3*(b['win_defects']-b['win']):.2f} ms)")
