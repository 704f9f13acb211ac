"""``blurlib blur``: the mean blur (px) of images, a table, a drawing of the map, the PSF that fits."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from tqdm import tqdm

from .. import plotting
from ..estimate import PSF_NAMES, BlockStatus, blur_map, psf_fit
from ..estimate import repair_defects as blurlib_repair
from ..io.datasets import read_image
from ._args import Formatter, measure_options
from ._frames import estimator_settings
from ._run import EXIT_INPUT, EXIT_OK, atomic_write, check_csv, one_line, say

EXAMPLES = """\
examples:
  blurlib blur run25/frame_000.png run25/frame_020.png
  blurlib blur photos/*.jpg --window 0.8 --csv blur.csv
  blurlib blur frame.png --window 100,80,540,400 --map-png frame_map.png
  blurlib blur run25/frame_015.png run25/frame_025.png run25/frame_035.png --fit-psf

prints one line per image: its mean blur sigma (px) over the valid blocks of the central
window and how many of the window's blocks are valid; an image with no valid block shows
"nan" and the blocks' reasons (NO_EDGE, BEYOND_RANGE, ...). An image that cannot be read is
reported on stderr and the others are still measured (exit status 1).
"""


def add_parser(sub, common) -> None:
    """Add ``blur`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    b = sub.add_parser("blur", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                       help="measure the mean blur (px) of images",
                       description="Measure each image's blur with the re-blur estimator "
                                   "(blurlib.blur_map) and average it over a window.")
    b.add_argument("images", nargs="+", metavar="IMAGE", help="image files (PNG, JPEG, TIFF, ...)")
    measure_options(b)
    b.add_argument("--csv", metavar="FILE", help="also write a table: one row per image")
    b.add_argument("--fit-psf", action="store_true",
                   help="also say which PSF model fits the images best (blurlib.psf_fit: the model "
                        "whose re-blur levels agree; blurred images tell the models apart best)")
    b.add_argument("--map-png", metavar="FILE",
                   help="also draw the image beside its blur map; with several images, each "
                        "image's name is added: FILE 'map.png' gives map_<image>.png")
    b.set_defaults(func=run)


def _reasons(bm, window) -> str:
    m = bm.block_mask(window)
    codes, counts = np.unique(bm.status[m], return_counts=True)
    return ", ".join(f"{BlockStatus(int(c)).name}: {int(k)}" for c, k in zip(codes, counts))

#: ``blur`` suggests ``--texture`` when, in an image's window, more than this share of the
#: blocks with structure (not ``NO_EDGE``) are ones only the texture model could read.
TEXTURE_HINT_SHARE = 0.5

def _texture_share(bm, window) -> float:
    """Share of the window's blocks with structure that are AMBIGUOUS or TOO_FINE."""

    st = bm.status[bm.block_mask(window)]
    structured = st != BlockStatus.NO_EDGE
    if not structured.any():
        return 0.0
    dense = np.isin(st, (BlockStatus.AMBIGUOUS, BlockStatus.TOO_FINE))
    return float(dense.sum() / structured.sum())

def _map_png_path(template: str, image: Path, several: bool) -> Path:
    t = Path(template).expanduser()
    if not several:
        return t
    return t.with_name(f"{t.stem}_{image.stem}{t.suffix or '.png'}")

def run(args) -> int:
    paths = [Path(p).expanduser() for p in args.images]
    check_csv(args.csv)
    if args.map_png is not None and not Path(args.map_png).suffix:
        raise ValueError(f"--map-png must be a file name with an image suffix such as .png, got {args.map_png!r}")
    settings = estimator_settings(args)
    rows, failed, readable, dense = [], 0, [], 0
    width = max(len(str(p)) for p in paths)
    it = paths
    if args.progress and len(paths) > 1:

        it = tqdm(paths, desc="blur", unit="image", leave=False, file=sys.stderr)
    for p in it:
        try:
            image = read_image(p)
            if "defects" in settings and settings["defects"].shape != image.shape[:2]:
                raise ValueError(f"--defects mask {args.defects!r} is {settings['defects'].shape[0]} x "
                                 f"{settings['defects'].shape[1]} px, but {str(p)!r} is {image.shape[0]} x "
                                 f"{image.shape[1]} px: find the defects on this camera's frames")
            bm = blur_map(image, **settings)
            st = bm.stats(args.window)
        except (TypeError, ValueError, OSError) as exc:
            if args.debug:
                raise
            say(f"error: {one_line(exc)}")
            failed += 1
            rows.append({"image": str(p), "blur_mean_px": math.nan, "blur_std_px": math.nan,
                         "blur_median_px": math.nan, "n_valid_blocks": 0, "n_window_blocks": 0,
                         "reason": one_line(exc)})
            continue
        if args.fit_psf:  # the PSF is fitted on what was measured: the repaired image
            d = settings.get("defects")
            readable.append(image if d is None else blurlib_repair(image, d))
        if not settings.get("texture", False) and _texture_share(bm, args.window) > TEXTURE_HINT_SHARE:
            dense += 1
        reason = "" if st.n_valid else f"no valid block ({_reasons(bm, args.window)})"
        rows.append({"image": str(p), "blur_mean_px": st.mean, "blur_std_px": st.std,
                     "blur_median_px": st.median, "n_valid_blocks": st.n_valid,
                     "n_window_blocks": st.n_blocks, "reason": reason})
        line = f"{str(p):<{width}}  {st.mean:7.3f} px  {st.n_valid:4d}/{st.n_blocks} valid blocks"
        print(line + (f"  {reason}" if reason else ""), flush=True)
        if args.map_png is not None:
            dst = _map_png_path(args.map_png, p, len(paths) > 1)
            _draw_blur_map(image, bm, args.window, dst)
    if dense:
        say(f"hint: in {dense} of {len(paths)} image{'s' if len(paths) != 1 else ''} most blocks with "
             "structure are AMBIGUOUS or TOO_FINE (fine texture, thin lines, junctions), which the edge "
             "models do not read: try --texture (docs/lines_and_texture.md, 'The texture model')")
    if args.fit_psf and readable:

        fit = psf_fit(readable, models=PSF_NAMES)
        print(f"PSF models on {len(readable)} image{'s' if len(readable) != 1 else ''} "
              "(misfit: how much the re-blur levels disagree; the smaller fits better):")
        print(fit.table())
    if args.csv is not None:

        table = pd.DataFrame(rows)
        atomic_write(Path(args.csv).expanduser(),
                      lambda fh: table.to_csv(fh, index=False, float_format="%.6g"), mode="w")
    if failed:
        if len(paths) > 1:
            say(f"error: {failed} of {len(paths)} images could not be measured")
        return EXIT_INPUT
    return EXIT_OK

def _draw_blur_map(image, bm, window, path: Path) -> None:
    matplotlib.use("Agg")  # a file, never a window, whatever backend the user's matplotlib chose
    plotting.use_style()
    fig, _ = plotting.fig02_blur_map(image, bm, window=window)
    try:
        atomic_write(path, lambda fh: fig.savefig(fh, dpi=plotting.DPI, format=path.suffix.lstrip(".") or "png"))
    finally:
        plt.close(fig)
