"""Writing files and folders atomically: an interrupted run never leaves half a result.

A file is written to a temporary name in the same folder, flushed and ``fsync``-ed, then
moved over its final name with :func:`os.replace`, which is atomic on POSIX and Windows: a
reader sees the old file or the new one, never a mixture nor a truncated one, whenever the
writer is killed. A folder (a rendered image sequence) is built the same way: under a
temporary name beside it, every file ``fsync``-ed, a completeness marker written *last*
(:data:`MARKER`, listing every file with its size and SHA-256), then swapped in by
renames. So a folder at its final name is always complete, and :func:`is_complete` can
check it against its marker.

Temporary names start with a dot and hold ``.partial-`` (or ``.old-`` for the folder being
replaced), so globbing for frames never sees them; a killed writer's leftovers are removed
by the next write of the same target (:func:`remove_stale`).

Everything written is a pure function of the content: the marker holds no time, host or
process id, so a re-run after an interruption gives byte-identical files.

Use::

    from blurlib.io.atomic import atomic_folder, atomic_open, atomic_write_text

    with atomic_open("table.csv", "w", newline="") as fh:   # a file
        df.to_csv(fh, index=False)
    with atomic_folder("out/seq1") as tmp:                   # a whole folder
        cv2.imwrite(str(tmp / "frame_000.png"), image)
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import shutil
from pathlib import Path

__all__ = [
    "MARKER",
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_folder",
    "is_complete",
    "remove_stale",
    "fsync_dir",
]

#: Name of the completeness marker written last into a folder by :func:`atomic_folder`.
MARKER = ".complete"


def _path(name: str, value) -> Path:
    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{name} must be a str or os.PathLike, got {value!r} ({type(value).__name__})")
    return Path(value)


def _temp_sibling(path: Path, kind: str = "partial") -> Path:
    return path.with_name(f".{path.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}")


def fsync_dir(folder) -> None:
    """``fsync`` a directory, so the renames inside it survive a crash (no-op where the OS
    cannot open a directory, e.g. Windows)."""
    try:
        fd = os.open(str(folder), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_stale(path) -> list[Path]:
    """Remove what a killed writer of ``path`` left beside it; return what was removed.

    Only this target's temporaries (``.<name>.partial-*`` and ``.<name>.old-*``) are
    touched, so writers of other targets in the same folder are safe.
    """
    p = _path("path", path)
    removed = []
    if not p.parent.is_dir():
        return removed
    for q in p.parent.glob(f".{p.name}.*"):
        if q.name.startswith((f".{p.name}.partial-", f".{p.name}.old-")):
            if q.is_dir() and not q.is_symlink():
                shutil.rmtree(q, ignore_errors=True)
            else:
                with contextlib.suppress(FileNotFoundError):
                    q.unlink()
            removed.append(q)
    return removed


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", **kwargs):
    """Open a temporary file beside ``path``; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The final file. Its folder must exist.
    mode : str
        A writing mode of :func:`open`: ``"w"`` (text, default) or ``"wb"`` (bytes).
    **kwargs
        Passed to :func:`open` (``newline``, ``encoding``, ...).

    Yields
    ------
    file object
        Write to it. When the block ends normally the file is flushed, ``fsync``-ed, closed
        and renamed over ``path`` (and the folder ``fsync``-ed); when it raises, the
        temporary file is removed and ``path`` is left as it was.
    """
    p = _path("path", path)
    if not isinstance(mode, str) or mode not in ("w", "wb", "wt", "w+", "wb+", "w+b"):
        raise ValueError(f"mode must be a writing mode such as 'w' or 'wb', got {mode!r}")
    if not p.parent.is_dir():
        raise FileNotFoundError(f"folder of {str(p)!r} does not exist")
    tmp = _temp_sibling(p)
    fh = open(tmp, mode, **kwargs)
    try:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
        fh.close()
        os.replace(tmp, p)
        fsync_dir(p.parent)
    except BaseException:
        fh.close()
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`); return the path."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"data must be bytes, got {type(data).__name__}")
    with atomic_open(path, "wb") as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_open`); return the path."""
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    with atomic_open(path, "w", encoding=encoding, newline="") as fh:
        fh.write(text)
    return Path(path)


def _manifest(folder: Path) -> dict:
    files = {}
    for q in sorted(folder.rglob("*")):
        if q.is_file() and q.name != MARKER:
            digest = hashlib.sha256(q.read_bytes()).hexdigest()
            files[q.relative_to(folder).as_posix()] = {"bytes": q.stat().st_size, "sha256": digest}
    return {"complete": True, "files": files}


@contextlib.contextmanager
def atomic_folder(path):
    """Build a folder under a temporary name; on success swap it in, complete, at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The final folder. Its parent is created if missing. An existing folder there is
        replaced, as a whole, only once the new one is complete.

    Yields
    ------
    pathlib.Path
        The temporary folder (empty) to write into. When the block ends normally every file
        in it is ``fsync``-ed, the marker :data:`MARKER` (sizes and SHA-256 of every file,
        JSON) is written last, and the folder is renamed to ``path`` (an old folder there is
        first renamed aside and then deleted). When the block raises, the temporary folder
        is deleted and ``path`` is left as it was.

    Notes
    -----
    If the process is killed, ``path`` holds either the old complete folder or nothing
    (killed between the two renames); never a partial one. Leftover temporaries are
    removed by the next :func:`atomic_folder` on the same path.
    """
    p = _path("path", path)
    p.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(p)
    tmp = _temp_sibling(p)
    tmp.mkdir()
    try:
        yield tmp
        for q in sorted(tmp.rglob("*")):
            if q.is_file():
                with open(q, "rb") as fh:
                    os.fsync(fh.fileno())
        text = json.dumps(_manifest(tmp), indent=1, sort_keys=True) + "\n"
        with open(tmp / MARKER, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        fsync_dir(tmp)
        old = None
        if p.exists():
            old = _temp_sibling(p, "old")
            os.replace(p, old)
        os.replace(tmp, p)
        fsync_dir(p.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def is_complete(folder) -> bool:
    """True if ``folder`` holds its marker and every file the marker lists, at its size.

    (Sizes only, so the check is cheap; the marker's SHA-256 sums are there for a full
    verification by whoever needs it.)
    """
    f = _path("folder", folder)
    marker = f / MARKER
    if not marker.is_file():
        return False
    try:
        files = json.loads(marker.read_text(encoding="utf-8"))["files"]
    except (ValueError, KeyError, TypeError):
        return False
    for name, info in files.items():
        q = f / name
        if not q.is_file() or q.stat().st_size != info.get("bytes"):
            return False
    return True
