"""Crash-safe file handling: atomic writes by rename, folder fsync, clean-up of dead writers' temp files.

A writer puts its bytes in a temp file in the target's folder, named `.{name}.{pid}.tmp`, fsyncs it and
renames it over the target, so a reader only ever sees the old or the new whole file. A writer killed
mid-write leaves its temp file behind; `remove_stale_temp` deletes such a file once the process named in it is gone.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

TEMP_SUFFIX = ".tmp"


def fsync_dir(path: Path) -> None:
    """Flush a folder's entries (files created, renamed or deleted in it) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temp_path(path: Path, pid: int | None = None) -> Path:
    """The temp file `path` is written through: `.{name}.{pid}.tmp` in the same folder (pid: this process)."""
    return path.with_name(f".{path.name}.{os.getpid() if pid is None else pid}{TEMP_SUFFIX}")


def is_temp_name(name: str) -> bool:
    """Whether a file name is one of `temp_path`'s temp files (or any other `.tmp` leftover)."""
    return name.endswith(TEMP_SUFFIX)


def temp_owner(path: Path) -> int | None:
    """Process id written in a temp file's name by `temp_path`, None if the name holds none."""
    try:
        pid = int(path.name.rsplit(".", 2)[-2])
    except (ValueError, IndexError):
        return None
    return pid if pid > 0 else None


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (one owned by another user counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def atomic_write(path: Path, chunks: Iterable[bytes]) -> None:
    """Write byte chunks to `path` via a same-folder temp file, fsync, os.replace and fsync of the folder.

    The folder is created (and its parent fsynced) if missing. On any error the temp file is removed and the
    old `path`, if there was one, is left untouched.
    """
    if not path.parent.is_dir():
        path.parent.mkdir(parents=True, exist_ok=True)
        fsync_dir(path.parent.parent)
    tmp = temp_path(path)
    try:
        with open(tmp, "wb") as f:
            for chunk in chunks:
                f.write(chunk)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def remove_stale_temp(path: Path) -> bool:
    """Delete a temp file unless its writer (this process or another live one) may still be writing it.

    A temp file whose name holds no process id is treated as stale. Returns whether the file was deleted.
    """
    pid = temp_owner(path)
    if pid is not None and (pid == os.getpid() or pid_alive(pid)):
        return False  # maybe a live writer
    path.unlink(missing_ok=True)
    return True
