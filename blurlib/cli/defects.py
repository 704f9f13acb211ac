"""``blurlib defects``: the camera's hot, dead and stuck pixels, as a mask image for ``--defects``."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..estimate.sensor.defects import DEFECT_THRESHOLD, find_defects
from ._args import Formatter, positive_float, positive_int
from ._frames import IMAGE_SUFFIXES, pick_frames, source_frames
from ._run import EXIT_OK, atomic_write, say

EXAMPLES = """\
examples:
  blurlib defects my_frames --out defects.png
  blurlib defects dark/ --out defects.png          # a few frames with the lens capped
  blurlib loom my_frames --speed 5 --r-min 150 --defects defects.png

finds the pixels that stand out from nearly all their eight neighbours frame after frame
(the scene moves, a defect does not) and writes them as a mask image: 255 at a defective
pixel. --defects MASK on blur and loom repairs each such pixel from its
neighbours before measuring (docs/own-camera.md, "Hot, dead and stuck pixels"). SOURCE is
a folder, a frame list, a video or one image (a dark frame). A frame that cannot be read,
or of another size than the first, is reported and replaced by another.
"""


def add_parser(sub, common) -> None:
    """Add ``defects`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    d = sub.add_parser("defects", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                       help="find the camera's hot, dead and stuck pixels (a mask for --defects)",
                       description="Find the pixels that stand out from their neighbours in most "
                                   "frames (blurlib.find_defects) and write them as a mask image.")
    d.add_argument("source", metavar="SOURCE",
                   help="a folder of frames, a frame list (.txt, .csv), a video file or one image: frames "
                        "in which the scene moves, or dark frames (lens capped)")
    d.add_argument("--pattern", metavar="GLOB", default=None,
                   help="glob of the frame files in a folder (default: every image file)")
    d.add_argument("--out", required=True, metavar="FILE",
                   help="the mask image to write (PNG: 255 at a defective pixel, 0 elsewhere)")
    d.add_argument("--max-frames", type=positive_int, default=50, metavar="N",
                   help="use at most N frames, evenly spaced over SOURCE")
    d.add_argument("--threshold", type=positive_float, default=None, metavar="K",
                   help="defect threshold in local robust standard deviations (default 6, "
                        "blurlib.estimate.sensor.defects.DEFECT_THRESHOLD)")
    d.set_defaults(func=run)


def run(args) -> int:
    out = Path(args.out).expanduser()
    if out.suffix.lower() not in (".png", ".tif", ".tiff", ".bmp", ".pgm"):
        raise ValueError(f"--out must be a lossless image file (.png, .tif, .bmp, .pgm), got {args.out!r}")
    src = Path(args.source).expanduser()
    if src.is_file() and src.suffix.lower() in IMAGE_SUFFIXES:  # one image: a dark frame
        if args.pattern is not None:
            raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is an image")
        frames, labels, video = [src], [src.name], None
    else:
        frames, labels, _, video = source_frames(src, args.pattern)
        if video is None:  # the mask must not become a frame of SOURCE (here, or in a later run)
            frames, labels = zip(*[(f, lab) for f, lab in zip(frames, labels)
                                   if Path(f).resolve() != out.resolve()]) if frames else ([], [])
            frames, labels = list(frames), list(labels)
            if src.is_dir() and out.resolve().parent == src.resolve() and out.suffix.lower() in IMAGE_SUFFIXES:
                say(f"warning: {out} is in SOURCE: it is not read as a frame here, but 'loom' on SOURCE "
                     "would read it; write the mask elsewhere")
    n = len(frames)
    if n == 0:
        raise ValueError(f"SOURCE {args.source!r} holds no frame")
    used, skipped = pick_frames(frames, labels, video, args.max_frames, args.source)
    threshold = DEFECT_THRESHOLD if args.threshold is None else args.threshold
    dm = find_defects(used, threshold=threshold)
    ok, buf = cv2.imencode(out.suffix.lower(), np.where(dm.mask, 255, 0).astype(np.uint8))
    if not ok:  # pragma: no cover - OpenCV encodes every suffix accepted above
        raise OSError(f"cannot encode the mask as {out.suffix}")
    atomic_write(out, lambda fh: fh.write(buf.tobytes()))
    hot = int((dm.mask & (dm.residual > 0)).sum())
    used = dm.n_frames
    print(f"{dm.count} defective pixel{'s' if dm.count != 1 else ''} of {dm.mask.size} "
          f"({100.0 * dm.count / dm.mask.size:.3g} %): {hot} hot, {dm.count - hot} dead, "
          f"from {used} frame{'s' if used != 1 else ''} of {args.source}"
          + (f" ({len(skipped)} left out)" if skipped else ""))
    if used < 5:
        print("fewer than 5 frames: unless they are dark frames, a still scene's sharp points can be "
              "taken for defects (use frames in which the scene moves)")
    print(f"wrote {out}")
    return EXIT_OK
