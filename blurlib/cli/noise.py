"""``blurlib noise``: the camera's noise std from frames of a still scene (for ``--noise``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..estimate import jpeg_steps, measure_noise
from ..estimate.luminance import _image_noise, as_luminance
from ..estimate.sensor.noise import _grey_scale
from ..io.images import estimator_input
from ._args import Formatter, positive_int
from ._frames import IMAGE_SUFFIXES, pick_frames, source_frames
from ._run import EXIT_OK, say

EXAMPLES = """\
examples:
  blurlib noise still/                              # 5-20 frames of a still scene, tripod
  blurlib loom my_jpeg_frames --speed 5 --r-min 150 --noise 1.3

measures how much each pixel's gradient fluctuates from one frame to the next (the scene
does not move, the noise does) and prints it as a noise std in grey levels. A JPEG frame's
own noise estimate reads far too low (the compression removes the finest noise but leaves
its own errors): pass the measured value as --noise to blur and loom (docs/own-camera.md,
"JPEG frames"). Frames of a moving scene read high, and a warning says so.
"""


def add_parser(sub, common) -> None:
    """Add ``noise`` to the subcommands ``sub`` (``common``: the options every command takes)."""
    nz = sub.add_parser("noise", parents=[common], formatter_class=Formatter, epilog=EXAMPLES,
                        help="measure the camera's noise from still frames (for --noise on JPEG frames)",
                        description="Measure the camera's noise std (grey levels) from frames of a still "
                                    "scene (blurlib.measure_noise), compression included.")
    nz.add_argument("source", metavar="SOURCE",
                    help="a folder of frames, a frame list (.txt, .csv) or a video file: two or more frames "
                         "of a scene that does not move, at one exposure (a tripod)")
    nz.add_argument("--pattern", metavar="GLOB", default=None,
                    help="glob of the frame files in a folder (default: every image file)")
    nz.add_argument("--max-frames", type=positive_int, default=20, metavar="N",
                    help="use at most N frames, evenly spaced over SOURCE")
    nz.set_defaults(func=run)


#: Video codecs that code every frame alone (what ``blurlib noise`` can read the noise of).
_INTRA_CODECS = ("MJPG", "MJPEG", "FFV1", "HFYU", "PNG", "MPNG", "RAW", "I420", "IYUV", "YUY2", "Y800", "GREY",
                 "RGBA", "DIB", "TIFF")

def run(args) -> int:
    src = Path(args.source).expanduser()
    if src.is_file() and src.suffix.lower() in IMAGE_SUFFIXES:
        raise ValueError(f"SOURCE {args.source!r} is one image: the noise is measured from two or more frames of "
                         "a still scene (a folder, a frame list or a video)")
    frames, labels, _, video = source_frames(src, args.pattern)
    if len(frames) < 2:
        raise ValueError(f"SOURCE {args.source!r} holds {len(frames)} frame{'s' if len(frames) != 1 else ''}: "
                         "the noise is measured from two or more frames of a still scene")
    fourcc = str(getattr(video.frames, "fourcc", "") or "") if video is not None else ""
    if video is not None and fourcc.upper() not in _INTRA_CODECS:
        say(f"warning: the video's codec ({fourcc or 'unknown'}) may predict frames from the last one and "
             "copy unchanged blocks, and the noise then reads low: use still images or an intra-frame codec "
             "(MJPG, FFV1)")
    used, skipped = pick_frames(frames, labels, video, args.max_frames, args.source, min_side=11)
    if len(used) < 2:
        raise ValueError(f"only {len(used)} frame of SOURCE {args.source!r} could be read ({len(skipped)} left "
                         "out): the noise is measured from two or more frames of a still scene")
    sigma = measure_noise(used)
    if not math.isfinite(sigma):
        raise ValueError(f"the noise of SOURCE {args.source!r} could not be measured (the warning above says why)")
    if sigma == 0:
        raise ValueError(f"the frames of SOURCE {args.source!r} are identical: copies of one frame, not a camera's "
                         "successive frames; no noise measured")
    own = []
    for f in used:  # the estimate blur and loom make of each frame (_prepare's), in grey levels
        img = estimator_input(f)
        lum, clipped = as_luminance(img)
        own.append(_image_noise(img, lum, clipped, check_jpeg=False) * _grey_scale(f, img))
    steps = jpeg_steps(used[0])
    print(f"noise std {sigma:.2f} grey levels, frame to frame at the 1 px gradient scale, from {len(used)} frames "
          f"of {args.source}" + (f" ({len(skipped)} left out)" if skipped else ""))
    print(f"each frame's own estimate (what blur and loom use without --noise): {float(np.median(own)):.2f} "
          "grey levels (median)")
    if steps:
        low = steps.get((0, 1), steps.get((1, 0), max(steps.values())))
        print(f"the frames are JPEG (quantiser step {low} at the lowest frequency), whose own estimate reads "
              f"too low: pass --noise {sigma:.2f} to blur and loom (docs/own-camera.md, 'JPEG frames')")
    else:
        print(f"pass --noise {sigma:.2f} to blur and loom to use it (needed for JPEG frames; for others the "
              "frame's own estimate serves)")
    return EXIT_OK
