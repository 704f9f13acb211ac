"""``blurlib simulate``: render a simulated approach (PNG frames, metadata.csv, focus_sweep.csv)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..analysis.experiment import ApproachConfig, simulate_approach, write_sequence
from ..simulate import optics
from ._args import Formatter, int_at_least, nonnegative_int, positive_float, positive_int
from ._run import EXIT_OK, replace_into

EXAMPLES = """\
examples:
  blurlib simulate --lens 25mm --out run25
      the paper's approach (1000 mm to 200 mm in 20 mm steps): 41 VGA frames, the same
      bytes as `make data` writes to data/synthetic/25mm/test1
  blurlib simulate --lens 8mm --out quick --start-mm 1000 --stop-mm 600 --step-mm 40 --focus-settings 5
      a short run (11 frames) with a coarse hand focus

writes DIR/frame_000.png ... (8-bit grey), DIR/metadata.csv (range, focus, true blur per
frame) and DIR/focus_sweep.csv (the hand-focus sweep). Every file is written to a temporary
name and renamed, so an interrupted run leaves no half-written file and a re-run gives the
same bytes (the rendering is seeded).
"""


def add_parser(sub, common) -> None:
    """Add ``simulate`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    lenses = optics.LENS_PRESETS  # every preset the camera knows
    s = sub.add_parser("simulate", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                       help="render a simulated approach to a checkerboard (PNG frames + metadata.csv)",
                       description="Render the paper's approach with one lens: hand focus at the start "
                                   "range, then one frame per step towards the checkerboard.")
    s.add_argument("--lens", required=True, choices=sorted(lenses), help="lens preset (blurlib.simulate.optics)")
    s.add_argument("--out", required=True, metavar="DIR", help="folder for the frames (created)")
    s.add_argument("--start-mm", type=positive_float, default=1000.0, metavar="MM",
                   help="first range, where the camera is focused by hand (mm)")
    s.add_argument("--stop-mm", type=positive_float, default=200.0, metavar="MM", help="closest range (mm)")
    s.add_argument("--step-mm", type=positive_float, default=20.0, metavar="MM", help="approach step (mm per frame)")
    s.add_argument("--seed", type=nonnegative_int, default=2026, metavar="N",
                   help="base seed (the run's seed is derived from it, the lens and --test)")
    s.add_argument("--test", type=positive_int, default=1, metavar="K",
                   help="test number: an independent hand focus and noise draw")
    s.add_argument("--focus-settings", type=int_at_least(2), default=25, metavar="N",
                   help="the most readings of the returned blur the hand focus takes (a continuous ring, turned while the blur visibly falls: blurlib.analysis.experiment.hand_focus)")
    s.add_argument("--psf", dest="render_psf", choices=("disc", "gaussian"), default="disc",
                   help="defocus PSF of the simulated lens")
    s.set_defaults(func=run)


def _written_files(folder: Path):
    """The files write_sequence produced in ``folder`` (it may build a folder of its own there)."""
    return [q for q in folder.iterdir() if q.is_file()]

def run(args) -> int:
    config = ApproachConfig(start_mm=args.start_mm, step_mm=args.step_mm, stop_mm=args.stop_mm,
                            lenses=(args.lens,), tests=args.test, focus_settings=args.focus_settings,
                            psf=args.render_psf, seed=args.seed)
    out = Path(args.out).expanduser()
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out must be a folder, got the file {str(out)!r}")
    n = len(config.ranges_mm)
    frames, info = simulate_approach(config, args.lens, args.test, progress=args.progress)
    out.mkdir(parents=True, exist_ok=True)
    # render into a temporary folder beside DIR, then rename each file into DIR (metadata last)
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
        write_sequence(frames, info, tmp)
        # frames first, then the tables, then any completeness marker (a dot file) last
        order = {"focus_sweep.csv": 1, "metadata.csv": 2}
        names = sorted((q.name for q in _written_files(Path(tmp))),
                       key=lambda x: (x.startswith("."), order.get(x, 0), x))
        for name in names:
            replace_into(Path(tmp) / name, out / name)
    fresh = {f"frame_{i:03d}.png" for i in range(n)}
    stale = sorted(q for q in out.glob("frame_*.png") if q.name not in fresh)
    for q in stale:  # frames of an earlier, longer run: they would not match metadata.csv
        q.unlink()
    print(f"{args.lens} lens, hand focus {info['focus_mm']:.1f} mm (seed {info['seed']}): "
          f"{n} frames from {config.ranges_mm[0]:g} mm to {config.ranges_mm[-1]:g} mm "
          f"in {config.step_mm:g} mm steps")
    print(f"wrote {out}/frame_000.png .. frame_{n - 1:03d}.png, metadata.csv, focus_sweep.csv"
          + (f" (removed {len(stale)} stale frames)" if stale else ""))
    return EXIT_OK
