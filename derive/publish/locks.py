"""The one lock of elsync's output folders: ``<parent>/.<name>.lock`` beside the folder it
guards, so renaming, replacing or deleting the folder never drops the lock.

:func:`exclusive` holds an advisory ``flock`` on that file for the whole operation and writes
the holder's pid and command line into it, so a refusal can name who holds it. A killed holder's
lock is released by the kernel. The file is unlinked on release; a waiter that then holds a lock
on an unlinked inode notices (inode check) and locks the new file, so two holders never overlap.
Every command that replaces, clears or writes an output takes it first: ``elsync derive``
(:mod:`derive.publish.staging`), ``simulate`` (:mod:`runtime.publish`) and campaigns
(:mod:`runtime.campaign.store`).
"""

from __future__ import annotations

import fcntl
import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import ElsyncError

__all__ = ["LockedError", "exclusive", "lock_path", "holder"]


class LockedError(ElsyncError):
    """Another process holds the lock of an output folder (and the caller would not wait)."""

    def __init__(self, target: Path, who: str) -> None:
        self.target = target
        self.who = who
        super().__init__(f"{target}: in use by {who}; wait for it to finish or stop it")


def lock_path(target: Path) -> Path:
    """The lock file guarding ``target`` (a sibling: ``.<name>.lock``)."""
    target = Path(target)
    return target.with_name(f".{target.name}.lock")


def holder(target: Path) -> str:
    """Who holds (or last held) ``target``'s lock, as the lock file says ("another process"
    when it says nothing)."""
    try:
        text = lock_path(target).read_text(errors="replace").strip()
    except OSError:
        text = ""
    pid, _, cmd = text.partition("\n")
    if not pid.isdigit():
        return "another process"
    return f"process {pid}" + (f" ({' '.join(cmd.split())[:160]})" if cmd.strip() else "")


@contextmanager
def exclusive(target: Path, *, wait: bool = True,
              waiting: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold ``target``'s lock for the duration (module docstring).

    Args:
        wait: block until the holder releases it (True), or raise :class:`LockedError` naming
            the holder at once (False).
        waiting: called with a message before blocking.

    Raises:
        LockedError: ``wait`` is False and another process holds the lock.
        OSError: the lock file cannot be created (the caller turns it into its typed error).
    """
    path = lock_path(target)
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                who = holder(target)
                os.close(fd)
                raise LockedError(Path(target), who) from None
            if waiting:
                waiting(f"waiting for {holder(target)}, which holds {target}")
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the previous holder removed the file: lock the new one
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n{' '.join(sys.argv)}\n".encode(errors="replace"))
    except OSError:
        pass  # the lock holds without the note
    try:
        yield
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
        finally:
            os.close(fd)
