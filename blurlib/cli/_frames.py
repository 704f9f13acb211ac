"""Where the frames come from: a folder, a frame list or a video, and the measuring options.

Shared by ``loom``, ``noise`` and ``defects`` (the SOURCE argument) and by ``blur`` and
``loom`` (the estimator's keyword arguments from ``--psf``, ``--lines``, ``--texture``,
``--noise`` and ``--defects``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..estimate.sensor.defects import check_defects
from ..io.datasets import load_image_folder, load_video, natural_sort_key, read_image
from ._run import one_line, say

#: File suffixes ``blurlib loom`` reads from a folder when no ``--pattern`` is given.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm")

def estimator_settings(args) -> dict:
    """The estimator's keyword arguments from the measuring options (only those given)."""
    settings = {} if args.psf is None else {"psf": args.psf}
    for name in ("lines", "texture"):
        if getattr(args, name, False):
            settings[name] = True
    if getattr(args, "defects", None) is not None:
        settings["defects"] = read_defects(Path(args.defects).expanduser())
    if getattr(args, "noise", None) is not None:
        settings["noise"] = args.noise
    return settings

def read_defects(path: Path):
    """A defect mask written by ``blurlib defects``, or any mask image: with two grey levels
    at most (0/1, 0/255, any bit depth) nonzero is defective, with more (a lossy copy's
    ringing) above half the grey scale; an alpha channel is ignored."""

    if not path.is_file():
        raise FileNotFoundError(f"--defects file not found: {str(path)!r} (write one with 'blurlib defects')")
    try:
        mask = np.asarray(read_image(path))
    except (TypeError, ValueError, OSError) as exc:
        raise type(exc)(f"--defects: {exc}") from None
    if mask.ndim == 3:
        mask = mask[..., :3].max(axis=2)  # an alpha channel says nothing about the pixels
    if np.unique(mask).size <= 2:
        out = mask > 0
    else:  # a mask saved lossy (JPEG) rings around its pixels
        out = mask > ((np.iinfo(mask.dtype).max // 2) if mask.dtype.kind in "ui" else 0.5)
    try:
        return check_defects(out)
    except ValueError as exc:
        raise ValueError(f"--defects {str(path)!r}: {exc}") from None

def folder_frames(folder: Path, pattern):
    """The frame files of ``folder`` in natural order (every image file, or those matching)."""

    if pattern is not None:
        return list(load_image_folder(folder, pattern).paths)
    files = sorted((q for q in folder.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES),
                   key=lambda q: natural_sort_key(q.name))
    if not files:
        n = sum(1 for _ in folder.iterdir())
        raise FileNotFoundError(
            f"no image files in folder {str(folder)!r} (it holds {n} entries; looked for "
            f"{', '.join(IMAGE_SUFFIXES)}; choose files with --pattern)")
    return files

def known_ranges(folder: Path, files) -> "list[float] | None":
    """Ranges (mm) of ``files`` from ``folder/metadata.csv`` (frame, range_mm), if it covers them."""
    meta = folder / "metadata.csv"
    if not meta.is_file():
        return None
    try:
        with open(meta, newline="") as fh:
            table = {row["frame"]: float(row["range_mm"]) for row in csv.DictReader(fh)}
    except (KeyError, ValueError, TypeError, OSError, csv.Error):
        return None
    if not all(f.name in table for f in files):
        return None
    return [table[f.name] for f in files]

#: Suffixes of a frame list (one frame a line, or a CSV table with a frame column).
LIST_SUFFIXES = (".txt", ".csv", ".lst")

FRAME_COLUMNS = ("frame", "file", "path", "image")

def listed_frames(path: Path):
    """Frames (and ranges, mm, when given) of a frame list, in its order.

    A ``.txt``/``.lst`` file holds one image path a line (blank lines and ``#`` comments are
    skipped); a ``.csv`` file has a column ``frame`` (or ``file``, ``path``, ``image``) and
    optionally ``range_mm``, as ``blurlib simulate`` writes ``metadata.csv``. Relative paths
    are relative to the list's folder.
    """
    base = path.parent
    ranges = None
    with open(path, newline="") as fh:
        if path.suffix.lower() == ".csv":
            reader = csv.DictReader(fh)
            cols = reader.fieldnames or []
            col = next((c for c in FRAME_COLUMNS if c in cols), None)
            if col is None:
                raise ValueError(f"frame list {str(path)!r} needs a column named one of "
                                 f"{', '.join(FRAME_COLUMNS)}, got columns {cols}")
            rows = list(reader)
            names = [r[col].strip() for r in rows]
            if "range_mm" in cols:
                try:
                    ranges = [float(r["range_mm"]) for r in rows]
                except (TypeError, ValueError):
                    raise ValueError(f"frame list {str(path)!r}: column range_mm must hold a number "
                                     "(mm) on every row") from None
        else:
            names = [ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    if not names:
        raise ValueError(f"frame list {str(path)!r} lists no frame")
    files = [q if q.is_absolute() else base / q for q in (Path(n).expanduser() for n in names)]
    if not any(f.is_file() for f in files):
        raise FileNotFoundError(f"none of the {len(files)} files listed in {str(path)!r} exists "
                                f"(relative paths are relative to {str(base)!r}), e.g. {str(files[0])!r}")
    return files, ranges

def source_frames(src: Path, pattern):
    """``(frames, labels, ranges, video)`` of a SOURCE: a folder, a frame list or a video.

    ``frames`` are file paths (each read where it is used, so an unreadable one costs only
    itself) or a video's lazy frames; ``ranges`` (mm) where the folder's metadata.csv or the
    list gives them, else None; ``video`` the :class:`blurlib.VideoFrames`, or None.
    """
    if not src.exists():
        raise FileNotFoundError(f"SOURCE not found: {str(src)!r} (expected a folder of frames, a frame list "
                                "or a video file)")
    if src.is_dir():
        files = folder_frames(src, pattern)
        return files, [f.name for f in files], known_ranges(src, files), None
    if src.suffix.lower() in LIST_SUFFIXES:
        if pattern is not None:
            raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is a frame list")
        files, ranges = listed_frames(src)
        return files, [f.name for f in files], ranges, None
    if pattern is not None:
        raise ValueError(f"--pattern selects files in a folder, but SOURCE {str(src)!r} is a file (a video)")

    video = load_video(src)
    return video.frames, [f"{src.name}#{i}" for i in range(len(video.frames))], None, video

def check_defects_shape(mask, frames, video, name) -> None:
    """A --defects mask of another shape than the frames fails once, not as a NaN per frame."""

    for i in range(min(len(frames), 5)):  # the first readable frame decides
        try:
            f = frames[i] if video is not None else read_image(frames[i])
        except (TypeError, ValueError, OSError):
            continue
        if tuple(f.shape[:2]) != tuple(mask.shape):
            raise ValueError(f"--defects mask {name!r} is {mask.shape[0]} x {mask.shape[1]} px, but the "
                             f"frames are {f.shape[0]} x {f.shape[1]} px: find the defects on this camera's "
                             "frames ('blurlib defects')")
        return

def pick_frames(frames, labels, video, max_frames: int, source, min_side: int = 3):
    """Up to ``max_frames`` readable frames of one shape, evenly spaced over ``frames``; an
    unreadable one (or one of another size, or smaller than ``min_side``) is reported and
    replaced by the next frame not yet used. Returns ``(used arrays, skipped indices)``."""

    n = len(frames)
    picks = np.unique(np.linspace(0, n - 1, min(n, max_frames)).round().astype(int)).tolist()
    order = picks + [i for i in range(n) if i not in set(picks)]
    used, skipped, shape = [], [], None
    for i in order:
        if len(used) == max_frames:
            break
        try:
            f = frames[i] if video is not None else read_image(frames[i])
        except (TypeError, ValueError, OSError) as exc:
            say(f"warning: frame {labels[i]} left out: {one_line(exc)}")
            skipped.append(i)
            continue
        if min(f.shape[:2]) < min_side:
            say(f"warning: frame {labels[i]} left out: {f.shape[0]} x {f.shape[1]} px, smaller than "
                 f"{min_side} x {min_side}")
            skipped.append(i)
            continue
        if shape is None:
            shape = (f.shape, f.dtype)
        elif (f.shape, f.dtype) != shape:
            say(f"warning: frame {labels[i]} left out: {frame_kind(f.shape, f.dtype)}, the first frame is "
                 f"{frame_kind(*shape)}")
            skipped.append(i)
            continue
        used.append(f)
    if not used:
        raise ValueError(f"no frame of SOURCE {source!r} could be used ({len(skipped)} tried, each left out above)")
    return used, skipped

def frame_kind(shape, dtype) -> str:
    chans = f", {shape[2]} channels" if len(shape) == 3 else ", grey"
    return f"{shape[0]} x {shape[1]} px{chans}, {dtype}"
