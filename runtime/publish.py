"""Own what you delete, publish whole or not at all: elsync's output folders.

Every folder the runtime writes carries a marker file (:data:`MARKER`: ``tool``, ``kind`` and
``files``, the SHA-256 of every file the run wrote; :mod:`derive.publish.ownership`, the design
derive and campaigns share). A folder is (re)placed only when it does not exist, is empty, or
carries the marker; anything else is refused with an OutputError naming the path. Replacing a marked
folder carries every file the marker does not list with its hash (the user's) into the new
tree, or refuses when the new tree writes a file of that name: nothing of the user's is
deleted. A new tree is built next to its target in ``.<name>.new-<id>`` and published in one
step: the old tree is renamed aside to ``.<name>.old-<id>``, the new one renamed in, then the
old one deleted. A lock file
``.<name>.lock`` (flock) serializes two runs on one folder; :func:`recover` (run under the lock
before every write and at CLI start-up) restores an old tree left aside by a killed run and
removes stale temp folders (only marked or empty ones whose names match).
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from elsync.derive.publish import locks, ownership, staging

from .errors import OutputError

MARKER = ".elsync-output"
TOOL = "elsync.runtime"
# What a run writes (the marker of an older runtime did not list its files).
RUN_FILES = {"metrics.json", "trajectories.npz", "states.png", "inputs_leaders.png",
             "inputs_followers.png", "errors.png", "inputs.json", "scenario.json"}


def marker_text(kind: str = "run", files: dict[str, str] | None = None) -> str:
    """Contents of the marker file (``files``: the run's files and their SHA-256)."""
    return json.dumps({"tool": TOOL, "kind": kind, "files": files or {}}, indent=1) + "\n"


def is_marked(folder: Path) -> bool:
    """True when ``folder`` carries the runtime's marker file (only the marker counts: a copied
    ``metrics.json`` does not make a folder elsync's)."""
    return ownership.read(folder / MARKER) is not None


def user_files(folder: Path) -> list[str]:
    """Files of the marked ``folder`` that elsync did not write there (or that changed since):
    the user's. A marker of an older runtime (no ``files``) owns the names a run writes."""
    doc = ownership.read(folder / MARKER)
    ours = ownership.listed(doc)
    if ours is None:  # an older marker: the run's own file names
        ours = {rel: h for rel, h in ownership.files_of(folder, (MARKER,)).items()
                if rel in RUN_FILES}
    return ownership.foreign(folder, ours, (MARKER,))


def _empty(folder: Path) -> bool:
    try:
        return folder.is_dir() and not any(folder.iterdir())
    except OSError:
        return False


def check_target(target: Path) -> Path:
    """The absolute target folder if elsync may (re)place it; else OutputError naming it.

    Allowed: a new path (its parent may be created), an empty folder, or an elsync-marked
    folder. Refused: a symlink, a file, a non-empty folder without the marker, a folder that
    contains the current directory, and the filesystem root.
    """
    raw = Path(os.path.abspath(target))
    if raw.is_symlink():
        raise OutputError(raw, "is a symbolic link; give the real folder")
    parent = raw.parent.resolve()
    path = parent / raw.name
    if path == Path(path.anchor) or not raw.name or raw.name in (".", ".."):
        raise OutputError(path, "not a folder elsync can replace")
    cwd = Path.cwd().resolve()
    if path == cwd or path in cwd.parents:
        raise OutputError(path, "contains the current directory; refusing to replace it")
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise OutputError(path, "exists and is not a folder")
        if not (_empty(path) or is_marked(path)):
            raise OutputError(path, f"exists and was not written by elsync (no {MARKER} "
                              "marker); move it away or choose another --out")
    return path


def inside(path: Path, root: Path) -> Path:
    """``path`` resolved; OutputError unless it lies strictly inside ``root`` (resolved)."""
    r = Path(os.path.abspath(root)).resolve()
    p = Path(os.path.abspath(path))
    p = p.parent.resolve() / p.name
    if r not in p.parents:
        raise OutputError(p, f"outside the output root {str(r)!r}")
    return p


@contextlib.contextmanager
def locked(target: Path) -> Iterator[None]:
    """The output lock of ``target`` (:func:`derive.publish.locks.exclusive`: ``.<name>.lock`` next
    to it, naming its holder; blocks while another run holds it)."""
    held = locks.exclusive(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        held.__enter__()
    except OSError as exc:
        raise OutputError(target, f"cannot lock {locks.lock_path(target).name}: "
                          f"{exc.strerror or exc}") from None
    try:
        yield
    finally:
        held.__exit__(None, None, None)


def recover(target: Path) -> list[str]:
    """Call with the lock held. Restore a complete old tree a killed publish left aside (when
    the target is missing), delete stale ``.new-*`` / ``.old-*`` folders that are elsync's
    (marked or empty): :func:`derive.publish.staging.recover_target`. Returns what was done."""
    return staging.recover_target(target, ("new", "old"), is_marked,
                                  lambda p: is_marked(p) or _empty(p))


def new_tree(target: Path, kind: str = "run") -> Path:
    """Call with the lock held: a fresh marked temp folder next to ``target``."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.new-", dir=target.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # as a plain new folder (mkdtemp makes it 0700)
    (tmp / MARKER).write_text(marker_text(kind))
    return tmp


def swap_in(tmp: Path, target: Path) -> None:
    """Call with the lock held: publish the complete tree ``tmp`` as ``target`` (rename the old
    tree aside, rename the new one in, delete the old one; the checkpoints ``publish:aside`` and
    ``publish:swapped`` of :mod:`derive.publish.checkpoint` are where the kill tests stop it)."""
    check_target(target)  # re-checked under the lock: still new, empty or ours
    doc = ownership.read(tmp / MARKER) or {}
    written = ownership.files_of(tmp, (MARKER,))  # the run's files, before any carried over
    if target.is_dir():
        clash = ownership.carry_over(target, tmp, user_files(target))
        if clash is not None:
            raise OutputError(target / clash, "is not a file this run wrote (or was changed "
                              "since), and the new run writes a file of that name: move it "
                              "away; nothing was replaced")
    (tmp / MARKER).write_text(marker_text(str(doc.get("kind", "run")), written))
    staging.swap(tmp, target)


@contextlib.contextmanager
def building(target: Path) -> Iterator[Path]:
    """Build a tree for the checked ``target`` (:func:`check_target`): under its lock, after
    :func:`recover`, yields a fresh marked temp folder (:func:`new_tree`) and, when the body
    ends, publishes it (:func:`swap_in`); on any error it removes the temp folder and the
    previous tree stays as it was. OS errors become OutputError (:func:`os_error`)."""
    try:
        with locked(target):
            for line in recover(target):
                logging.getLogger("runtime").info("%s", line)
            tmp = new_tree(target)
            try:
                yield tmp
                swap_in(tmp, target)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
    except OSError as exc:
        raise os_error(target, exc) from None


def os_error(target: Path, exc: OSError) -> OutputError:
    """An OutputError for an OS failure while writing ``target`` (disk full, read-only...)."""
    why = {errno.ENOSPC: "disk full", errno.EROFS: "read-only file system",
           errno.EACCES: "permission denied", errno.EDQUOT: "quota exceeded"}.get(
        exc.errno or 0, exc.strerror or str(exc))
    return OutputError(target, f"{why} (the previous output, if any, is unchanged)")
