"""Writing into a run folder safely: one writer at a time (`run_lock`); files are replaced whole
with `symrl.files.write_atomic`, so that a reader, a killed process or a full disk never leaves
half a file where a whole one was.

Train and compare hold a folder's lock for their whole life; checkpoints, config.json,
summary.json, compare.json and the report tables are written atomically. metrics.csv and
eval.jsonl are appended a row at a time (a resume drops the rows past its checkpoint).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import sys
import threading
from pathlib import Path
from typing import Iterator

LOCK = ".symrl.lock"
"""The lock file inside a run or compare folder; while a writer holds it, it holds the writer's PID."""


class FolderLocked(Exception):
    """Another process holds the folder's lock (one line naming the folder and its PID)."""

    def __init__(self, folder: Path, pid: int | None):
        who = f"PID {pid}" if pid is not None else "a PID it has not written yet"
        super().__init__(f"{folder} is being written by another symrl process ({who}); wait for it to end, "
                         f"stop it (kill {pid if pid is not None else '<PID>'}: it checkpoints), or use another --out")
        self.folder, self.pid = folder, pid


# folder (resolved) -> [open lock file, depth]: this process's locks, so that nested holders (the CLI
# and the trainer it calls) share one
_HELD: dict[Path, list] = {}
_HELD_LOCK = threading.Lock()


def _read_pid(f) -> int | None:
    f.seek(0)
    text = f.read().strip()
    try:
        return int(text) if text else None
    except ValueError:
        return None


def _acquire(folder: Path):
    """The open lock file of `folder`, flock'ed, with this process's PID in it."""
    path = folder / LOCK
    while True:
        f = open(path, "a+")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            pid = _read_pid(f)
            f.close()
            if e.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise FolderLocked(folder, pid) from None
            raise
        # the holder before us removes the file on release: a lock on a file no longer at `path` is no lock
        try:
            same = os.stat(path).st_ino == os.fstat(f.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            f.close()
            continue
        stale = _read_pid(f)
        if stale is not None and stale != os.getpid():
            # the kernel drops a flock when its holder dies: a PID left in a lock nobody holds is a dead writer's
            print(f"{folder}: taking over a stale lock left by PID {stale} (it ended without releasing it)",
                  file=sys.stderr)
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        os.fsync(f.fileno())
        return f


def _release(folder: Path, f) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(folder / LOCK)  # while still holding it: see `_acquire`
    f.close()


@contextlib.contextmanager
def run_lock(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold `folder`'s writer lock for the ``with`` block: an advisory `fcntl.flock` on
    ``<folder>/.symrl.lock``, which holds the holder's PID. Nested holds in one process (the CLI,
    then the trainer it calls) share the lock. The file is removed on release; one that a killed
    process left behind is stale (the kernel released its flock) and is taken over, saying so on
    stderr. Creates `folder`.

    Raises:
        FolderLocked: another process holds it (the message names its PID).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = folder.resolve()
    with _HELD_LOCK:
        held = _HELD.get(key)
        if held is None:
            held = _HELD[key] = [_acquire(folder), 0]
        held[1] += 1
    try:
        yield folder
    finally:
        with _HELD_LOCK:
            held[1] -= 1
            if held[1] == 0:
                del _HELD[key]
                _release(folder, held[0])

