"""An output folder's neighbours: its lock and the temporary folders of its writes.

A run that writes ``DIR`` holds an advisory lock (fcntl.flock) on ``.NAME.lock`` beside it
for its whole duration, its pid in the file; a second run to the same ``DIR`` is refused
before any work. Its writes go through temporary folders beside ``DIR`` named
``.NAME.tmp-PID-*`` (the new output) and ``.NAME.old-PID-*`` (the output it replaces); those
of a run that was killed (SIGKILL, a power cut) are cleaned by the next run that holds the
lock: a ``tmp`` removed, an ``old`` put back as ``DIR`` when ``DIR`` is missing (killed
between its two renames) or else removed.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import secrets
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path as FsPath
from typing import IO

from mpfc_drake.config import ConfigError


def write_atomically(path: str | os.PathLike, write: Callable[[IO], object],
                     mode: str = "wb", **open_args) -> FsPath:
    """``write(f)`` into a part file beside ``path`` (``.NAME.PID-HEX.part``, opened with
    ``mode`` and ``open_args`` as open() would), then renamed onto ``path``: the file is
    there whole or not at all; a failed write leaves ``path`` as it was and no part file."""
    path = FsPath(path)
    part = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.part")
    try:
        with open(part, mode.replace("w", "x"), **open_args) as f:
            write(f)
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return path


def temp_prefix(out: FsPath, kind: str) -> str:
    """The name prefix of a temporary folder of this process beside ``out`` (``kind``: tmp
    for the new output, old for the one it replaces)."""
    return f".{out.name}.{kind}-{os.getpid()}-"


def lock_path(out: FsPath) -> FsPath:
    """The lock file of the output folder ``out``."""
    return out.parent / f".{out.name}.lock"


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder(path: FsPath) -> str:
    try:
        text = path.read_text().strip()
    except OSError:
        return "pid unknown"
    return f"pid {text}" if text.isdigit() else "pid unknown"


def clean_stale(out: FsPath) -> list[FsPath]:
    """Remove the temporary folders beside ``out`` of runs that are dead (their pid gone);
    put a dead run's ``old`` folder back as ``out`` when ``out`` is missing. Call it while
    holding the lock. Returns the folders removed or put back."""
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(tmp|old)-(\d+)-")
    done = []
    try:
        entries = sorted(out.parent.iterdir())
    except OSError:
        return done
    for entry in entries:
        m = pattern.match(entry.name)
        if not m or pid_alive(int(m.group(2))) or entry.is_symlink() or not entry.is_dir():
            continue
        if m.group(1) == "old" and not os.path.lexists(out):
            os.replace(entry, out)
        else:
            shutil.rmtree(entry, ignore_errors=True)
        done.append(entry)
    return done


@contextmanager
def lock_out_dir(out_dir: str | os.PathLike, key: str = "--out") -> Iterator[FsPath]:
    """Hold ``DIR``'s lock for the block (creating the folders above DIR it needs: those
    still empty at the end are removed again) and clean the stale temporary folders of dead
    runs. A lock held by another run: ConfigError naming its pid."""
    out = FsPath(os.path.abspath(out_dir))
    created = []
    parent = out.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"{key}: cannot create {out.parent} ({e.strerror})") from None
    path = lock_path(out)
    try:
        while True:  # the file may be unlinked by its holder between open and flock
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise ConfigError(f"{key}: {out_dir} is being written by another run "
                                      f"({_holder(path)})") from None
                raise ConfigError(f"{key}: cannot lock {path} ({e.strerror})") from None
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
    except BaseException:
        _remove_created(created)
        raise
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        clean_stale(out)
        yield out
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
        os.close(fd)
        _remove_created(created)


def _remove_created(created: list[FsPath]) -> None:
    for folder in created:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            return
