"""Image sequences from disk: the real fpd-xp005 approach, rendered sequences, a user's folder.

Every loader returns an :class:`ImageSequence`: the frame paths in approach order (far to
near), a lazy view of the frames (read from disk on access, so memory stays constant in the
length of the sequence), the ground-truth range when it is known, and the blur-estimator
settings chosen for that camera.

Frames are returned as stored: ``cv2.IMREAD_UNCHANGED`` keeps 8- and 16-bit depth and an
alpha channel; only the channel order is changed from OpenCV's BGR(A) to RGB(A).

The real frames are a public data set with its own licence (MIT, (c) 2014 firepick1). They
are never copied into this repository: :func:`load_fpd_xp005` reads them where they are, see
``data/README.md`` and :func:`fpd_xp005_root`.

References
----------
.. [1] firepick1, *fpd-vision*, experiment XP005 "focal range determination",
       https://github.com/firepick1/fpd-vision (folder XP005-focal-range), MIT licence, 2014.
"""

from __future__ import annotations

import csv
import math
import operator
import os
import re
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .._checks import _int

__all__ = [
    "ImageSequence",
    "LazyFrames",
    "read_image",
    "natural_sort_key",
    "load_image_folder",
    "load_video",
    "VideoFrames",
    "load_synthetic",
    "load_fpd_xp005",
    "fpd_xp005_root",
    "FPD_XP005_ENV",
    "FPD_XP005_RANGE_OFFSET_MM",
    "FPD_XP005_PINHOLE_K_PX_MM",
    "FPD_XP005_LAST_USABLE_Z_MM",
    "FPD_XP005_FRAMES_PER_Z",
    "FPD_XP005_SETTINGS",
    "FPD_XP005_SOURCE",
    "fpd_xp005_frames",
    "SYNTHETIC_COLUMNS",
]

#: The repository root: the parent of the ``blurlib`` package. Relative data paths resolve here.
_REPO_ROOT = Path(__file__).resolve().parents[2]

# --- fpd-xp005 constants -------------------------------------------------------------------
#: Environment variable that points at the fpd-xp005 folder (the one holding ``img/``).
FPD_XP005_ENV = "BLURLIB_FPD_XP005"
#: z0 (mm) of the pinhole fit gridx = k / (Z + z0) to ``img/rep1/img1/gridx.csv`` (measured
#: grid pitch in pixels for Z = -10 ... -58; largest residual 2.3 %, data README). The
#: lens-to-target range is then R = Z + z0 (mm), Z the machine coordinate in the file name.
FPD_XP005_RANGE_OFFSET_MM = 106.1
#: k (pixel mm) of the same fit: the grid pitch in pixels at range R (mm) is about k / R.
FPD_XP005_PINHOLE_K_PX_MM = 594.8
#: Lowest machine Z (mm) whose frames are usable. Below it the camera nearly touches the
#: target and the frames go dark (mean grey falls from about 95 at Z = -95 to 0 at Z = -107),
#: and the pinhole fit gives R <= 10 mm, then negative ranges below Z = -106.
FPD_XP005_LAST_USABLE_Z_MM = -95.0
#: Frames taken at each Z in every repetition (folders img1, img2, img3).
FPD_XP005_FRAMES_PER_Z = 3
#: Keyword arguments for the blur estimator on this camera (OV5647, 400x400 JPEG crops).
#: Empty means the library defaults: the settings are chosen, once and for all, in the
#: real-frames work, and recorded here so every consumer uses the same ones.
FPD_XP005_SETTINGS: dict = {}
#: Provenance of the real frames, copied into every sequence's ``metadata``.
FPD_XP005_SOURCE = {
    "source": "https://github.com/firepick1/fpd-vision",
    "folder": "XP005-focal-range",
    "licence": "MIT",
    "copyright": "Copyright (c) 2014 firepick1",
    "camera": "Raspberry Pi camera module (OV5647, fixed-focus lens) on a FirePick Delta robot",
    "target": "printed planar calibration grid with a quartered-circle fiducial",
}
_FPD_NAME = re.compile(
    r"^XP005_Z(?P<z>[-+]?\d+(?:\.\d+)?)X(?P<x>[-+]?\d+(?:\.\d+)?)Y(?P<y>[-+]?\d+(?:\.\d+)?)"
    r"@(?P<rep>\d+)#(?P<n>\d+)\.jpe?g$",
    re.IGNORECASE,
)
_FPD_HOWTO = (
    "The repository carries a sample in data/fpd-xp005 (restore it with `git checkout -- "
    "data/fpd-xp005`); `make data-real` fetches the full set (a sparse clone of the public "
    "repository firepick1/fpd-vision, folder XP005-focal-range) into the same folder; or set "
    f"the environment variable {FPD_XP005_ENV} to a folder that holds img/rep1/..."
)

# --- synthetic sequences -------------------------------------------------------------------
#: Columns ``metadata.csv`` of a rendered sequence must have (more are kept).
SYNTHETIC_COLUMNS = ("frame", "range_mm", "focus_mm", "blur_circle_px", "sigma_px", "seed")
_SYNTH_FRAME = re.compile(r"^frame_(\d+)\.png$", re.IGNORECASE)


# --- reading one image ---------------------------------------------------------------------
def _check_complete(path: Path) -> None:
    """Raise ValueError if a PNG or JPEG file lacks its end marker (a truncated file).

    libpng and libjpeg decode a truncated file without failing (the missing rows come back
    grey or black), so truncation is checked on the bytes: a PNG must end in its IEND chunk,
    a JPEG must hold an end-of-image marker FFD9 in its last bytes.
    """
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(8)
        fh.seek(max(0, size - 4096))
        tail = fh.read()
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        if b"IEND" not in tail:
            raise ValueError(
                f"cannot read image {str(path)!r}: truncated PNG (no IEND chunk at the end)"
            )
    elif head.startswith(b"\xff\xd8"):
        if b"\xff\xd9" not in tail:
            raise ValueError(
                f"cannot read image {str(path)!r}: truncated JPEG (no end-of-image marker)"
            )


def read_image(path) -> np.ndarray:
    """Read one frame as stored, in RGB(A) channel order.

    Parameters
    ----------
    path : str or os.PathLike
        An image file OpenCV can decode (PNG, JPEG, TIFF, ...).

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` for grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA, in the stored dtype
        (uint8 or uint16 for 8- and 16-bit files; float32 for floating-point TIFF). Read with
        ``cv2.IMREAD_UNCHANGED``, so nothing is rescaled, converted to grey or flattened.

    Raises
    ------
    FileNotFoundError
        The file does not exist (the message names it).
    ValueError
        The file exists but is not a readable image: not an image at all, a format OpenCV
        cannot decode, a directory, or a truncated PNG/JPEG. The message names the file and
        says what is wrong. (ValueError rather than OSError: the file was read; its content
        is what is wrong.)
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {path!r} ({type(path).__name__})")
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"image file not found: {str(p)!r}")
    if not p.is_file():
        raise ValueError(f"cannot read image {str(p)!r}: not a regular file")
    if p.stat().st_size == 0:
        raise ValueError(f"cannot read image {str(p)!r}: the file is empty (0 bytes)")
    _check_complete(p)
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(
            f"cannot read image {str(p)!r}: OpenCV could not decode it "
            "(not an image, an unsupported format, or a corrupt file)"
        )
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
    return img


# --- the lazy frame view -------------------------------------------------------------------
def _frame_index(index, n: int, what: str) -> int:
    """An int index into ``n`` frames (negative counts from the end), or a clear error."""
    try:
        i = operator.index(index)
    except TypeError:
        raise TypeError(
            f"index must be an int or a slice, got {index!r} ({type(index).__name__})"
        ) from None
    if not -n <= i < n:
        raise IndexError(f"frame index {i} out of range for a {what} of {n} frames")
    return i


class LazyFrames(Sequence):
    """A read-only sequence of frames that reads each image from disk when it is accessed.

    Holds only the paths, never pixel data: ``len()`` is free, ``frames[i]`` and iteration
    call :func:`read_image` every time (no cache), so memory stays constant in the length of
    the sequence. Slicing gives another ``LazyFrames``. ``np.stack(list(frames))`` reads all.

    Parameters
    ----------
    paths : sequence of path-like
        The image files, in order.
    """

    __slots__ = ("_paths",)

    def __init__(self, paths):
        object.__setattr__(self, "_paths", tuple(Path(p) for p in paths))

    def __setattr__(self, name, value):
        raise AttributeError("LazyFrames is read-only")

    def __reduce__(self):  # picklable (process pools, Dask workers) despite the read-only guard
        return (LazyFrames, (self._paths,))

    @property
    def paths(self) -> tuple[Path, ...]:
        """The image files (tuple of pathlib.Path)."""
        return self._paths

    def __len__(self) -> int:
        return len(self._paths)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return LazyFrames(self._paths[index])
        return read_image(self._paths[_frame_index(index, len(self._paths), "sequence")])

    def __iter__(self):
        for p in self._paths:
            yield read_image(p)

    def __repr__(self) -> str:
        first = f", first={self._paths[0].name!r}" if self._paths else ""
        return f"LazyFrames(n={len(self._paths)}{first})"


# --- the sequence --------------------------------------------------------------------------
def _per_frame(name: str, values, n: int):
    """None, or ``values`` as a read-only 1-D float array of length ``n`` (else ValueError)."""
    if values is None:
        return None
    arr = np.array(values, dtype=float)  # a copy, so the caller's array stays theirs
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D (one value per frame), got shape {arr.shape}")
    if arr.shape[0] != n:
        raise ValueError(
            f"{name} has {arr.shape[0]} values but the sequence has {n} frames; "
            "expected one value per frame"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ImageSequence:
    """An approach sequence: frames in approach order (far to near) and what is known of them.

    Parameters
    ----------
    paths : tuple of pathlib.Path
        The image files in approach order. May be empty when ``frames`` is given in memory.
    frames : sequence of numpy.ndarray, optional
        The frames. Default: a :class:`LazyFrames` over ``paths`` (read on access).
    range_mm : numpy.ndarray or None
        Lens-to-target distance of each frame (mm), read-only float array; None when unknown.
    z_mm : numpy.ndarray or None
        Machine coordinate of each frame (mm) when the rig has one (fpd-xp005); else None.
    settings : dict
        Keyword arguments for the blur estimator, chosen once for this camera. Empty means
        the library defaults.
    name : str
        A label for tables and plots.
    metadata : dict
        Provenance and extras: source, licence, per-frame columns.

    Notes
    -----
    Equality is identity (``eq=False``): the fields hold arrays, whose ``==`` is elementwise.
    """

    paths: tuple = ()
    frames: Sequence | None = None
    range_mm: np.ndarray | None = None
    z_mm: np.ndarray | None = None
    settings: dict = field(default_factory=dict)
    name: str = ""
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        if isinstance(self.paths, (str, os.PathLike)):
            raise TypeError(f"paths must be a sequence of paths, got a single path {self.paths!r}")
        paths = tuple(Path(p) for p in self.paths)
        object.__setattr__(self, "paths", paths)
        frames = self.frames
        if frames is None:
            frames = LazyFrames(paths)
        elif not hasattr(frames, "__len__") or not hasattr(frames, "__getitem__"):
            raise TypeError(f"frames must be a sequence of images, got {type(frames).__name__}")
        if paths and len(frames) != len(paths):
            raise ValueError(
                f"frames has {len(frames)} entries but paths has {len(paths)}; "
                "expected equal lengths"
            )
        object.__setattr__(self, "frames", frames)
        n = len(frames)
        object.__setattr__(self, "range_mm", _per_frame("range_mm", self.range_mm, n))
        object.__setattr__(self, "z_mm", _per_frame("z_mm", self.z_mm, n))
        for nm in ("settings", "metadata"):
            v = getattr(self, nm)
            if v is None:
                v = {}
            if not isinstance(v, dict):
                raise TypeError(f"{nm} must be a dict, got {v!r} ({type(v).__name__})")
            object.__setattr__(self, nm, dict(v))
        if not isinstance(self.name, str):
            raise TypeError(f"name must be a str, got {self.name!r}")

    def __len__(self) -> int:
        return len(self.frames)

    def __repr__(self) -> str:
        rng = ""
        if self.range_mm is not None and len(self.range_mm):
            rng = f", range_mm={self.range_mm[0]:g}..{self.range_mm[-1]:g}"
        return f"ImageSequence(name={self.name!r}, n={len(self)}{rng}, settings={self.settings!r})"


# --- a user's folder -----------------------------------------------------------------------
def natural_sort_key(name: str) -> tuple:
    """Sort key putting ``frame_2`` before ``frame_10``: digit runs compare as integers.

    Text compares case-insensitively; the name itself breaks ties, so the order is total.
    """
    parts = re.split(r"(\d+)", name)
    key = tuple((0, int(s), "") if s.isdigit() else (1, 0, s.lower()) for s in parts if s)
    return (key, name)


def _folder(name: str, folder) -> Path:
    if not isinstance(folder, (str, os.PathLike)):
        raise TypeError(f"{name} must be a str or os.PathLike, got {folder!r}")
    p = Path(folder).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"{name} not found: {str(p)!r}")
    if not p.is_dir():
        raise NotADirectoryError(f"{name} is not a directory: {str(p)!r}")
    return p


def load_image_folder(folder, pattern: str = "*.png", *, range_mm=None, settings=None,
                      sort: str = "natural") -> ImageSequence:
    """A user's own approach sequence: the images in ``folder`` that match ``pattern``.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder holding the frames.
    pattern : str
        Glob pattern for the frame files, relative to ``folder`` (``Path.glob``). Default
        ``"*.png"``. Only regular files count.
    range_mm : array_like, optional
        Lens-to-target distance of each frame in the sorted order (mm), one per file.
    settings : dict, optional
        Blur-estimator keyword arguments for this camera; default: library defaults.
    sort : {"natural", "name"}
        ``"natural"`` (default): digit runs compare as numbers, so ``frame_2`` precedes
        ``frame_10``. ``"name"``: plain string order of the file names.

    Returns
    -------
    ImageSequence
        Lazy frames in the sorted order; ``name`` is the folder name.

    Raises
    ------
    FileNotFoundError
        ``folder`` does not exist, or no file in it matches ``pattern`` (both named).
    ValueError
        ``range_mm`` has a different length from the number of files (both lengths given),
        or ``sort`` is unknown.
    """
    p = _folder("folder", folder)
    if not isinstance(pattern, str) or not pattern:
        raise TypeError(f"pattern must be a non-empty glob string, got {pattern!r}")
    if sort == "natural":
        key = lambda q: natural_sort_key(q.name)  # noqa: E731
    elif sort == "name":
        key = lambda q: q.name  # noqa: E731
    else:
        raise ValueError(f"sort must be 'natural' or 'name', got {sort!r}")
    files = sorted((q for q in p.glob(pattern) if q.is_file()), key=key)
    if not files:
        raise FileNotFoundError(
            f"no files in folder {str(p)!r} match pattern {pattern!r} "
            f"(the folder holds {sum(1 for _ in p.iterdir())} entries)"
        )
    if range_mm is not None:
        r = np.asarray(range_mm, dtype=float)
        if r.ndim != 1 or r.shape[0] != len(files):
            raise ValueError(
                f"range_mm has {r.size} values (shape {r.shape}) but folder {str(p)!r} has "
                f"{len(files)} files matching {pattern!r}; expected one range per frame"
            )
    return ImageSequence(
        paths=tuple(files),
        range_mm=range_mm,
        settings={} if settings is None else settings,
        name=p.name,
        metadata={"source": str(p), "pattern": pattern, "sort": sort},
    )


# --- a video file --------------------------------------------------------------------------
class VideoFrames(Sequence):
    """A read-only sequence of the frames of a video file, decoded by OpenCV on access.

    Holds the path and one open ``cv2.VideoCapture``, never pixel data: ``len()`` is free,
    ``frames[i]`` decodes frame ``i`` (seeking only when ``i`` is not the next frame, so
    iteration and increasing indices decode sequentially), frames come back in RGB order like
    :func:`read_image`. Slicing gives another ``VideoFrames`` over the same file. Picklable
    (the capture is reopened where it is unpickled), so a process pool or a Dask worker can
    take it.

    Parameters
    ----------
    path : str or os.PathLike
        The video file.
    index : range, optional
        The video's frame numbers this view covers (default all, from the header's count).
    grey : bool, optional
        Return grey ``(H, W)`` frames instead of RGB. Default False.

    Attributes
    ----------
    fps : float
        Frame rate from the container (frames per second; NaN when it gives none).
    frame_count : int
        Frames in the file according to the container (``len`` of the full view).
    """

    def __init__(self, path, index=None, grey: bool = False):
        self._path = Path(path)
        self._grey = bool(grey)
        self._lock = threading.Lock()
        self._cap = None
        self._pos = -1
        cap = self._open()
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if n <= 0:  # the container does not say: count by demuxing every frame
            n = 0
            while cap.grab():
                n += 1
            cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        self.fps = fps if fps > 0 and math.isfinite(fps) else math.nan
        self.frame_count = n
        self.width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        code = int(cap.get(cv2.CAP_PROP_FOURCC))
        self.fourcc = "".join(chr((code >> 8 * i) & 0xFF) for i in range(4)).strip("\x00 ") if code > 0 else ""
        self._index = range(n) if index is None else index
        self._pos = 0

    def _open(self):
        cap = cv2.VideoCapture(str(self._path))
        if not cap.isOpened():
            cap.release()
            raise ValueError(
                f"cannot open video {str(self._path)!r}: OpenCV could not open it (not a video, "
                "a container or codec this OpenCV build cannot decode, or a corrupt file)"
            )
        self._cap = cap
        self._pos = 0
        return cap

    @property
    def path(self) -> Path:
        """The video file."""
        return self._path

    def __len__(self) -> int:
        return len(self._index)

    def _read(self, j: int) -> np.ndarray:
        with self._lock:
            cap = self._cap if self._cap is not None else self._open()
            if j != self._pos:
                cap.set(cv2.CAP_PROP_POS_FRAMES, j)
            ok, img = cap.read()
            if not ok or img is None:
                self._pos = -1  # unknown: seek next time
                raise ValueError(
                    f"cannot read frame {j} of video {str(self._path)!r} ({self.frame_count} frames "
                    "in its header): OpenCV returned no frame (a truncated or corrupt file)"
                )
            self._pos = j + 1
        if img.ndim == 3 and img.shape[2] == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if self._grey else cv2.COLOR_BGR2RGB)
        return img

    def __getitem__(self, index):
        if isinstance(index, slice):
            view = object.__new__(VideoFrames)
            view.__setstate__({**self.__getstate__(), "_index": self._index[index]})
            return view
        return self._read(self._index[_frame_index(index, len(self._index), "video")])

    def __iter__(self):
        for j in self._index:
            yield self._read(j)

    def close(self) -> None:
        """Release the OpenCV capture (it reopens on the next access)."""
        with self._lock:
            if self._cap is not None:
                self._cap.release()
            self._cap = None

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items() if k not in ("_cap", "_lock")}
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._lock = threading.Lock()
        self._cap = None
        self._pos = -1

    def __del__(self):
        cap = self.__dict__.get("_cap")
        if cap is not None:
            cap.release()

    def __repr__(self) -> str:
        return f"VideoFrames({self._path.name!r}, n={len(self)}, fps={self.fps:g})"


def load_video(path, *, range_mm=None, settings=None, grey: bool = False) -> ImageSequence:
    """A video file as an approach sequence: lazy frames decoded by OpenCV.

    ``sequence_blur``, :class:`blurlib.LoomingMonitor` and the rest take the result as they
    take a folder of images (:func:`load_image_folder`); see docs/realtime.md.

    Parameters
    ----------
    path : str or os.PathLike
        A video file OpenCV (its FFmpeg back end) can decode: AVI (MJPG, FFV1, XVID), MP4
        (mp4v), ... A live camera is not a file: read it with ``cv2.VideoCapture(0)`` and
        feed the frames to the monitor (docs/realtime.md).
    range_mm : array_like, optional
        Lens-to-target distance of each frame (mm), one per frame.
    settings : dict, optional
        Blur-estimator keyword arguments for this camera; default: library defaults.
    grey : bool, optional
        Decode to grey ``(H, W)`` uint8 frames instead of RGB. Default False.

    Returns
    -------
    ImageSequence
        ``frames`` a :class:`VideoFrames` (``len`` the frame count from the container);
        ``paths`` empty; ``name`` the file's stem; ``metadata`` holds ``source`` (the path),
        ``fps`` (frames/s, NaN if unknown), ``frame_count``, ``width``, ``height`` (px),
        ``fourcc`` and ``duration_s``.

    Raises
    ------
    TypeError
        ``path`` is not a str or os.PathLike, or ``grey`` is not a bool.
    FileNotFoundError
        The file does not exist (named).
    ValueError
        OpenCV cannot open it (not a video, an unsupported codec, a corrupt file), it holds
        no frame, or its first frame cannot be decoded; ``range_mm`` does not have one value
        per frame. Each message names the file.

    Notes
    -----
    The frame count is the container's; where a truncated file holds fewer frames than its
    header says, reading a missing frame raises ``ValueError`` naming the frame and the file
    (``sequence_blur(on_error="nan")`` and ``LoomingMonitor(on_error="nan")`` turn it into a
    NaN row).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {path!r} ({type(path).__name__})")
    if not isinstance(grey, (bool, np.bool_)):
        raise TypeError(f"grey must be a bool, got {grey!r}")
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"video file not found: {str(p)!r}")
    if not p.is_file():
        raise ValueError(f"cannot open video {str(p)!r}: not a regular file")
    frames = VideoFrames(p, grey=bool(grey))
    if len(frames) == 0:
        raise ValueError(f"video {str(p)!r} holds no frame")
    try:
        frames[0]
    except ValueError:
        raise ValueError(
            f"cannot read video {str(p)!r}: OpenCV opened it but could not decode its first "
            "frame (a corrupt file or a codec this OpenCV build lacks)"
        ) from None
    n = len(frames)
    if range_mm is not None:
        r = np.asarray(range_mm, dtype=float)
        if r.ndim != 1 or r.shape[0] != n:
            raise ValueError(
                f"range_mm has {r.size} values (shape {r.shape}) but video {str(p)!r} has "
                f"{n} frames; expected one range per frame"
            )
    fps = frames.fps
    return ImageSequence(
        frames=frames,
        range_mm=range_mm,
        settings={} if settings is None else settings,
        name=p.stem,
        metadata={"source": str(p), "fps": fps, "frame_count": n, "width": frames.width,
                  "height": frames.height, "fourcc": frames.fourcc,
                  "duration_s": n / fps if fps == fps else math.nan},
    )


# --- rendered sequences (make data) --------------------------------------------------------
def _repo_path(path) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else _REPO_ROOT / p


def _parse_column(values: list[str]):
    """A CSV column as an int array, else a float array, else a list of str."""
    for kind in (int, float):
        try:
            return np.array([kind(v) for v in values])
        except ValueError:
            pass
    return list(values)


def _rendered_psf_settings(columns: dict) -> dict:
    """``{"psf": name}`` when every frame was rendered with the same built-in PSF (the CSV's
    ``psf`` column), so that ``blur_map(frame, **seq.settings)`` inverts the model the frames
    were drawn with; ``{}`` (the library defaults) when the column is absent or mixed."""
    names = {str(v) for v in columns.get("psf", [])}
    return {"psf": names.pop()} if len(names) == 1 and names <= {"disc", "gaussian"} else {}


def load_synthetic(root="data/synthetic", lens: str = "25mm", test: int = 1) -> ImageSequence:
    """A rendered approach sequence written by ``make data``.

    Reads ``<root>/<lens>/test<k>/frame_NNN.png`` and ``<root>/<lens>/test<k>/metadata.csv``.

    Parameters
    ----------
    root : str or os.PathLike
        Folder of the rendered sequences. A relative path resolves against the repository
        root (the parent of the ``blurlib`` package), so the default ``"data/synthetic"``
        works from the repository and from ``notebooks/`` alike.
    lens : str
        The lens folder, e.g. ``"25mm"``, ``"8mm"``, ``"4.3mm"``.
    test : int
        The test number k >= 1 (folder ``test<k>``).

    Returns
    -------
    ImageSequence
        Lazy frames in frame-number order (the approach order); ``range_mm`` from the CSV;
        ``metadata["columns"]`` holds every CSV column as an array in the same order
        (``focus_mm`` (mm), ``blur_circle_px`` (px), ``sigma_px`` (px), ``seed``, ...).
        ``settings`` is ``{"psf": name}`` when the CSV's ``psf`` column names one built-in
        PSF for every frame (``make data`` writes ``disc``): the estimator then inverts the
        model the frames were rendered with; otherwise ``{}``.

    Raises
    ------
    FileNotFoundError
        The sequence folder or its ``metadata.csv`` is missing (the message says to run
        ``make data``), or a frame listed in the CSV has no file.
    ValueError
        ``metadata.csv`` lacks a required column (:data:`SYNTHETIC_COLUMNS`), lists a frame
        twice, or the folder holds frames the CSV does not list.

    Notes
    -----
    The ``frame`` column may hold the frame number (``12``) or the file name
    (``frame_012.png``); rows are matched to files by number. Lines starting with ``#`` are
    comments. The CSV is parsed with the standard ``csv`` module.
    """
    if not isinstance(root, (str, os.PathLike)):
        raise TypeError(f"root must be a str or os.PathLike, got {root!r}")
    if not isinstance(lens, str) or not lens or any(c in lens for c in "/\\"):
        raise ValueError(f"lens must be a lens folder name such as '25mm', got {lens!r}")
    if isinstance(test, bool) or not isinstance(test, (int, np.integer)) or test < 1:
        raise ValueError(f"test must be an integer >= 1, got {test!r}")
    folder = _synthetic_folder(_repo_path(root), lens, test)
    csv_path = folder / "metadata.csv"
    header, rows = _read_synthetic_csv(csv_path)
    files, numbered = _synthetic_frames(folder, csv_path, rows)
    columns = {c: _parse_column([row.get(c, "") for _, row in numbered]) for c in header}
    return ImageSequence(
        paths=tuple(files[n] for n, _ in numbered),
        range_mm=np.asarray(columns["range_mm"], dtype=float),
        settings=_rendered_psf_settings(columns),
        name=f"synthetic {lens} test{int(test)}",
        metadata={"source": str(folder), "lens": lens, "test": int(test), "columns": columns},
    )


def _synthetic_folder(base: Path, lens: str, test: int) -> Path:
    """The folder ``<base>/<lens>/test<k>`` of one rendered sequence, or FileNotFoundError
    naming the sequences ``base`` does hold and saying to run ``make data``."""
    folder = base / lens / f"test{int(test)}"
    if not folder.is_dir():
        have = ""
        if base.is_dir():
            found = sorted(
                f"{d.parent.name}/{d.name}" for d in base.glob("*/test*") if d.is_dir()
            )
            have = f" Available: {', '.join(found) if found else 'none'}."
        raise FileNotFoundError(
            f"synthetic sequence folder not found: {str(folder)!r} (lens={lens!r}, test={test!r})."
            f"{have} Run `make data` to render the synthetic sequences."
        )
    return folder


def _read_synthetic_csv(csv_path: Path) -> tuple[list[str], list[dict]]:
    """A sequence's ``metadata.csv``: its header (stripped column names) and rows (dicts of
    stripped strings), ``#`` comment lines and blank lines skipped.

    Raises
    ------
    FileNotFoundError
        The file is missing (the sequence is incomplete: run ``make data``).
    ValueError
        A column of :data:`SYNTHETIC_COLUMNS` is missing, or there are no rows.
    """
    if not csv_path.is_file():
        raise FileNotFoundError(
            f"{str(csv_path)!r} not found: the sequence is incomplete. "
            "Run `make data` to render it."
        )
    with open(csv_path, newline="") as fh:
        lines = (ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#"))
        reader = csv.DictReader(lines)
        header = [c.strip() for c in (reader.fieldnames or [])]
        rows = [{(k or "").strip(): (v or "").strip() for k, v in row.items()} for row in reader]
    missing = [c for c in SYNTHETIC_COLUMNS if c not in header]
    if missing:
        raise ValueError(
            f"{str(csv_path)!r} lacks column(s) {missing}; "
            f"expected at least {list(SYNTHETIC_COLUMNS)}, "
            f"got {header}"
        )
    if not rows:
        raise ValueError(f"{str(csv_path)!r} has a header but no rows; expected one row per frame")
    return header, rows


def _synthetic_frames(folder: Path, csv_path: Path, rows: list[dict]) -> tuple[dict, list]:
    """The CSV's rows matched to the folder's ``frame_NNN.png`` files by frame number.

    Returns
    -------
    files : dict
        Frame number -> file path, every frame file of the folder.
    numbered : list of (int, dict)
        ``(frame number, row)`` in frame-number order (the approach order).

    Raises
    ------
    ValueError
        A row's ``frame`` is neither a number nor ``frame_NNN.png``, a frame is listed
        twice, or the folder holds frames the CSV does not list.
    FileNotFoundError
        A frame the CSV lists has no file (run ``make data``).
    """
    files = {}
    for q in folder.iterdir():
        m = _SYNTH_FRAME.match(q.name)
        if m and q.is_file():
            files[int(m.group(1))] = q
    numbered = []
    for i, row in enumerate(rows):
        v = row["frame"]
        m = _SYNTH_FRAME.match(v)
        try:
            num = int(m.group(1)) if m else int(v)
        except ValueError:
            raise ValueError(
                f"{str(csv_path)!r} row {i + 1}: frame must be a frame number or "
                f"'frame_NNN.png', got {v!r}"
            ) from None
        numbered.append((num, row))
    nums = [n for n, _ in numbered]
    if len(set(nums)) != len(nums):
        dup = sorted({n for n in nums if nums.count(n) > 1})
        raise ValueError(f"{str(csv_path)!r} lists frame(s) {dup} more than once")
    absent = [n for n in nums if n not in files]
    if absent:
        raise FileNotFoundError(
            f"{str(folder)!r}: metadata.csv lists frame(s) {absent[:5]} with no "
            "frame_NNN.png file. "
            "Run `make data` to re-render the sequence."
        )
    extra = sorted(set(files) - set(nums))
    if extra:
        raise ValueError(
            f"{str(folder)!r} holds frame file(s) {[files[n].name for n in extra[:5]]} "
            "that metadata.csv does not list"
        )
    numbered.sort(key=lambda t: t[0])
    return files, numbered


# --- the real frames: fpd-xp005 ------------------------------------------------------------
def _has_img(p: Path) -> bool:
    return (p / "img").is_dir()


def fpd_xp005_root(root=None) -> Path:
    """The fpd-xp005 folder (the one holding ``img/rep1/...``).

    Resolution order:

    1. ``root``, when given;
    2. the environment variable ``BLURLIB_FPD_XP005``, when set;
    3. ``<repo>/data/fpd-xp005``: the sample the repository carries (rep 1: img1 at even Z,
       img2 at odd Z), completed to the full set by ``make data-real``.

    Nothing outside the repository is looked in unless the argument or the environment
    variable says so.

    An explicit ``root`` or environment variable is taken at its word: if it does not hold
    ``img/``, that is an error rather than a silent fall-back to another copy.

    Raises
    ------
    FileNotFoundError
        Lists every place looked in and how to get the data (``make data-real`` or the
        environment variable).
    """
    if root is not None:
        if not isinstance(root, (str, os.PathLike)):
            raise TypeError(f"root must be a str or os.PathLike, got {root!r}")
        p = Path(root).expanduser()
        if _has_img(p):
            return p
        raise FileNotFoundError(
            f"fpd-xp005 data not found at root={str(p)!r} (expected {str(p / 'img')!r}). "
            f"{_FPD_HOWTO}"
        )
    env = os.environ.get(FPD_XP005_ENV)
    if env:
        p = Path(env).expanduser()
        if _has_img(p):
            return p
        raise FileNotFoundError(
            f"fpd-xp005 data not found at {FPD_XP005_ENV}={env!r} (expected {str(p / 'img')!r}). "
            f"{_FPD_HOWTO}"
        )
    candidates = [_REPO_ROOT / "data" / "fpd-xp005"]
    for p in candidates:
        if _has_img(p):
            return p
    looked = "; ".join(
        ["root argument (not given)", f"${FPD_XP005_ENV} (not set)"] + [str(p) for p in candidates]
    )
    raise FileNotFoundError(f"fpd-xp005 data not found. Looked in: {looked}. {_FPD_HOWTO}")


def fpd_xp005_frames(root=None, rep: int = 1) -> list[int]:
    """The frame folders (``img<n>``, n in 1-3) that repetition ``rep`` holds at ``root``.

    The repository's sample gives ``[1, 2]`` (img1 at even Z, img2 at odd Z); the full
    data set (``make data-real``) gives ``[1, 2, 3]``. ``root`` is resolved as in
    :func:`fpd_xp005_root`; a missing repetition gives an empty list.
    """
    rep = _int("rep", rep, 1)
    rep_dir = fpd_xp005_root(root) / "img" / f"rep{rep}"
    return [n for n in range(1, FPD_XP005_FRAMES_PER_Z + 1)
            if any(_FPD_NAME.match(q.name) for q in (rep_dir / f"img{n}").glob("XP005_Z*.jpg"))]




def _read_gridx(path: Path) -> dict[float, float]:
    out = {}
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                out[float(row["Z"])] = float(row["gridx"])
            except (KeyError, TypeError, ValueError):
                continue
    return out


def load_fpd_xp005(
    root=None, rep: int = 1, frame: int = 1, *, usable_only: bool = True
) -> ImageSequence:
    """The real approach: a fixed-focus Raspberry Pi camera stepping toward a printed grid.

    Experiment XP005 of firepick1/fpd-vision [1]_: the camera is moved from machine Z = +20
    down to -110 mm in 1 mm steps and three frames are taken at each Z. The target is a
    planar grid (thin dashed lines, a quartered-circle fiducial); best focus is near
    Z = -50 (R about 56 mm), so the sequence crosses focus: blur falls, then rises.

    Parameters
    ----------
    root : str or os.PathLike, optional
        The fpd-xp005 folder (holding ``img/``). Default: resolved by :func:`fpd_xp005_root`
        (argument, then ``$BLURLIB_FPD_XP005``, then the repository's ``data/fpd-xp005``).
    rep : int
        Repetition N >= 1 (folder ``img/rep<N>``; the repository's sample holds rep 1 only,
        the upstream repository reps 1-3).
    frame : int
        Which of the three frames taken at each Z, 1-3 (folder ``img<n>``). The repository's
        sample holds img1 at even Z and img2 at odd Z (:func:`fpd_xp005_frames` lists the
        folders a root holds); the full set holds all three at every Z.
    usable_only : bool
        Drop the frames below Z = -95 mm (:data:`FPD_XP005_LAST_USABLE_Z_MM`), where the
        camera nearly touches the target and the frames go dark (data README: unusable).
        Default True. With False, all Z = +20 ... -110 are returned; note that the range
        model then gives R <= 0 below Z = -106.

    Returns
    -------
    ImageSequence
        Lazy frames, uint8 RGB 400 x 400 JPEGs as stored, in approach order (Z decreasing,
        so range decreasing); ``z_mm`` the machine Z (mm); ``range_mm`` = Z + 106.1 (mm)
        (:data:`FPD_XP005_RANGE_OFFSET_MM`, a pinhole fit, not a measurement);
        ``settings`` a copy of :data:`FPD_XP005_SETTINGS`; ``metadata`` the licence and
        source, plus ``grid_pitch_px``: the measured grid pitch (px) per frame from
        ``img/rep<N>/img1/gridx.csv`` where present (NaN elsewhere), a size (looming) cue.

    Raises
    ------
    FileNotFoundError
        No data (the message lists where it looked and says ``make data-real`` or set
        ``BLURLIB_FPD_XP005``), the repetition folder is missing (the message lists the
        repetitions present), or the frame folder holds no XP005 images.
    TypeError, ValueError
        ``rep`` or ``frame`` is not an integer >= 1, or ``frame`` is not in 1-3.

    Notes
    -----
    A 1 mm command in raw machine coordinates is not guaranteed to be exactly 1 mm
    (SOURCE-README.md); the range is good to a few per cent (largest fit residual 2.3 %).
    Exposure and white balance drift along the sweep (greenish far, pinkish near).

    References
    ----------
    .. [1] firepick1, *fpd-vision*, XP005-focal-range, https://github.com/firepick1/fpd-vision
           (MIT licence, (c) 2014 firepick1).
    """
    rep = _int("rep", rep, 1)
    frame = _int("frame", frame, 1)
    if frame > FPD_XP005_FRAMES_PER_Z:
        raise ValueError(
            f"frame must be in 1..{FPD_XP005_FRAMES_PER_Z} "
            f"(folders img1-img{FPD_XP005_FRAMES_PER_Z}), got {frame!r}"
        )
    base = fpd_xp005_root(root)
    img = base / "img"
    rep_dir = img / f"rep{rep}"
    if not rep_dir.is_dir():
        reps = sorted(
            int(d.name[3:]) for d in img.iterdir() if d.is_dir() and re.fullmatch(r"rep\d+", d.name)
        )
        raise FileNotFoundError(
            f"repetition rep={rep} not found: no folder {str(rep_dir)!r}; available reps: "
            f"{reps if reps else 'none'}"
        )
    frame_dir = rep_dir / f"img{frame}"
    if not frame_dir.is_dir():
        raise FileNotFoundError(
            f"frame={frame} of rep={rep} not found: no folder {str(frame_dir)!r}"
        )

    entries = []
    for q in frame_dir.iterdir():
        m = _FPD_NAME.match(q.name)
        if m and q.is_file() and int(m.group("n")) == frame:
            entries.append((float(m.group("z")), q))
    if not entries:
        raise FileNotFoundError(
            f"no XP005 images (XP005_Z<Z>X0Y0@<rep>#{frame}.jpg) in {str(frame_dir)!r}"
        )
    zs = [z for z, _ in entries]
    if len(set(zs)) != len(zs):
        dup = sorted({z for z in zs if zs.count(z) > 1})
        raise ValueError(f"{str(frame_dir)!r} holds more than one image for Z = {dup}")
    entries.sort(key=lambda t: -t[0])  # approach order: Z (and range) decreasing
    n_all = len(entries)
    if usable_only:
        entries = [(z, q) for z, q in entries if z >= FPD_XP005_LAST_USABLE_Z_MM]
    z = np.array([z for z, _ in entries], dtype=float)

    grid_csv = rep_dir / "img1" / "gridx.csv"
    grid = _read_gridx(grid_csv) if grid_csv.is_file() else {}
    pitch = np.array([grid.get(v, np.nan) for v in z], dtype=float)
    pitch.setflags(write=False)

    meta = dict(FPD_XP005_SOURCE)
    meta.update(
        root=str(base),
        rep=rep,
        frame=frame,
        usable_only=bool(usable_only),
        n_frames_on_disk=n_all,
        range_model=(
            f"range_mm = z_mm + {FPD_XP005_RANGE_OFFSET_MM} (pinhole fit gridx = k / (Z + z0), "
            f"k = {FPD_XP005_PINHOLE_K_PX_MM} px mm, z0 = {FPD_XP005_RANGE_OFFSET_MM} mm)"
        ),
        grid_pitch_px=pitch,
    )
    return ImageSequence(
        paths=tuple(q for _, q in entries),
        range_mm=z + FPD_XP005_RANGE_OFFSET_MM,
        z_mm=z,
        settings=dict(FPD_XP005_SETTINGS),
        name=f"fpd-xp005 rep{rep} img{frame}",
        metadata=meta,
    )
