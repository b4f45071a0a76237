"""Output folders of ``epiopt reproduce``: a lock, a manifest, and files written only if new.

The rules, for any folder ``OUT`` that figures are regenerated into:

- **One run at a time.** :class:`FolderLock` holds ``OUT/.epiopt-lock`` (an exclusive
  :func:`fcntl.flock` on it, with the holder's pid inside) for the whole run; a second
  run into the same folder stops at once with :class:`FolderInUseError` ("folder in
  use"). The operating system drops the lock when its process dies, so the lock file of
  a dead run (a stale lock) is simply taken over. Where ``fcntl`` does not exist the
  file is created with ``O_CREAT | O_EXCL`` and a stale one (its pid is not running) is
  replaced.
- **Only files epiopt made.** Each figure folder ``OUT/<key>`` holds a manifest,
  :data:`MANIFEST_FILE`, listing the files the last run put there. A new run replaces
  and removes only files the manifest lists; any other file in the folder (a user's
  notes, say) is left untouched and reported by :func:`install`. A new output whose
  name is taken by a file the manifest does not list stops the installation before
  anything changes.
- **Unchanged bytes are not rewritten.** A file whose new bytes equal the old ones is
  left in place (its modification time kept), so regenerating a figure from unchanged
  inputs leaves ``git status`` clean.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from .errors import EpioptError

__all__ = [
    "LOCK_FILE",
    "MANIFEST_FILE",
    "FolderInUseError",
    "FolderLock",
    "Installed",
    "install",
    "read_manifest",
    "same_bytes",
    "write_if_changed",
]

#: The lock file of an output folder (present only while a run holds it).
LOCK_FILE = ".epiopt-lock"
#: The manifest of a figure folder: the files epiopt put there (JSON, sorted names).
MANIFEST_FILE = ".epiopt-manifest.json"


class FolderInUseError(EpioptError):
    """Another run holds the output folder's lock."""


# ------------------------------------------------------------------------------- lock


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def _read_pid(path: Path) -> int | None:
    try:
        return int(path.read_text(encoding="ascii").split()[0])
    except (OSError, ValueError, IndexError):
        return None


class FolderLock:
    """An exclusive lock on an output folder, for the time of a ``with`` block.

    Parameters
    ----------
    folder : path
        The output folder (it must exist).

    Raises
    ------
    FolderInUseError
        on entering, when another live process holds the lock.
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self._fd: int | None = None

    def _busy(self, pid: int | None) -> FolderInUseError:
        who = f" (pid {pid})" if pid else ""
        return FolderInUseError(
            f"folder in use: {self.folder} is being written by another epiopt "
            f"reproduce{who}; wait for it to finish or choose another --out")

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover (not POSIX)
            self._acquire_exclusive()
            return
        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise self._busy(_read_pid(self.path)) from None
                raise
            # The holder before us may have removed the file as it let go: then we
            # lock a file nobody else sees, and must start again on the new one.
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
            self._fd = fd
            return
        raise self._busy(_read_pid(self.path))  # pragma: no cover (a storm of runs)

    def _acquire_exclusive(self) -> None:  # pragma: no cover (not POSIX)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                pid = _read_pid(self.path)
                if pid is not None and _pid_alive(pid):
                    raise self._busy(pid) from None
                self.path.unlink(missing_ok=True)  # stale: its run is gone
                continue
            os.write(fd, f"{os.getpid()}\n".encode("ascii"))
            self._fd = fd
            return
        raise self._busy(_read_pid(self.path))

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # removed while still held: see acquire
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


# --------------------------------------------------------------------------- manifest


def read_manifest(folder: str | os.PathLike) -> set[str] | None:
    """The files the manifest of ``folder`` lists (relative paths); None without one."""
    try:
        with open(Path(folder) / MANIFEST_FILE, encoding="utf-8") as f:
            record = json.load(f)
    except (OSError, ValueError):
        return None
    files = record.get("files") if isinstance(record, dict) else None
    if not isinstance(files, list) or not all(isinstance(x, str) for x in files):
        return None
    return set(files)


def _manifest_text(files: Iterable[str]) -> str:
    return json.dumps({"made_by": "epiopt reproduce", "files": sorted(set(files))},
                      indent=1) + "\n"


def same_bytes(a: Path, b: Path) -> bool:
    """Whether two files exist and hold the same bytes."""
    try:
        if a.stat().st_size != b.stat().st_size:
            return False
        with open(a, "rb") as fa, open(b, "rb") as fb:
            while True:
                x, y = fa.read(1 << 20), fb.read(1 << 20)
                if x != y:
                    return False
                if not x:
                    return True
    except OSError:
        return False


def write_if_changed(path: str | os.PathLike, data: bytes) -> bool:
    """Write ``data`` to ``path`` (atomically) unless it already holds exactly that.

    Returns
    -------
    bool
        Whether the file was written.
    """
    path = Path(path)
    try:
        if path.read_bytes() == data:
            return False
    except OSError:
        pass
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return True


@dataclass(frozen=True)
class Installed:
    """What :func:`install` did in a figure folder (relative paths, sorted).

    Attributes
    ----------
    written : tuple of str
        Outputs that are new or whose bytes changed.
    unchanged : tuple of str
        Outputs whose bytes equal the old file's (left in place, modification time kept).
    removed : tuple of str
        Files of the previous manifest that this run did not make again.
    foreign : tuple of str
        Files no manifest lists (not made by epiopt): left untouched.
    """

    written: tuple[str, ...]
    unchanged: tuple[str, ...]
    removed: tuple[str, ...]
    foreign: tuple[str, ...]


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")
            if p.is_file() or p.is_symlink()}


def install(
    source: str | os.PathLike, target: str | os.PathLike, outputs: Iterable[str], *,
    ours: Iterable[str] = (), previous: Iterable[str] = (), keep: Iterable[str] = (),
    invalidate: Callable[[], None] | None = None,
) -> Installed:
    """Move a run's ``outputs`` from ``source`` into the figure folder ``target``.

    Parameters
    ----------
    source : path
        The folder the outputs were made in (removed at the end).
    target : path
        The figure folder (made if absent). Files its manifest lists and this run did
        not make again are removed; files no manifest lists are left untouched.
    outputs : iterable of str
        Relative paths of the new outputs in ``source``.
    ours : iterable of str
        Names epiopt always owns in ``target`` (its cache record): never foreign, never
        moved or removed here.
    previous : iterable of str
        More files to count as made by epiopt (the outputs a cache record of an older
        epiopt lists, from before manifests).
    keep : iterable of str
        Outputs whose present version in ``target`` stays even though the bytes differ
        (the caller found them equivalent: numbers that differ only in wall times).
    invalidate : callable, optional
        Called once nothing can stop the installation any more, before the first file
        changes (the caller removes its cache record there).

    Returns
    -------
    Installed

    Raises
    ------
    EpioptError
        before anything changes, when ``target`` is not a folder or a new output's
        name is taken by a file epiopt did not make.
    """
    source, target = Path(source), Path(target)
    outputs = sorted(set(outputs))
    ours = set(ours) | {MANIFEST_FILE}
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise EpioptError(f"{target} exists and is not a folder; move it away")
    old = (read_manifest(target) or set()) | set(previous)
    present = _files(target) if target.is_dir() else set()
    taken = [rel for rel in outputs if rel in present and rel not in old]
    if taken:
        raise EpioptError(
            f"{target / taken[0]} is in the way: epiopt did not make it (no manifest lists "
            f"it); move it away and run again (the new output is in {source})")
    target.mkdir(parents=True, exist_ok=True)
    # While files move, the manifest lists the old and the new ones: an interrupted
    # installation is cleaned up by the next one.
    write_if_changed(target / MANIFEST_FILE, _manifest_text(old | set(outputs)).encode())
    if invalidate is not None:
        invalidate()
    written, unchanged = [], []
    keep = set(keep) & old
    for rel in outputs:
        src, dst = source / rel, target / rel
        if (rel in keep and dst.is_file()) or same_bytes(src, dst):
            unchanged.append(rel)
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        os.replace(src, dst)
        written.append(rel)
    removed = []
    for rel in sorted(old - set(outputs) - ours):
        path = target / rel
        if path.is_file() or path.is_symlink():
            path.unlink()
            removed.append(rel)
    write_if_changed(target / MANIFEST_FILE, _manifest_text(outputs).encode())
    shutil.rmtree(source, ignore_errors=True)
    foreign = sorted(_files(target) - set(outputs) - ours)
    return Installed(tuple(written), tuple(unchanged), tuple(removed), tuple(foreign))
