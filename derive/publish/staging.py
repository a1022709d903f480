"""Publish whole or not at all, and replace only what elsync owns.

Layout inside an output root ``OUT`` for system ``s`` (all siblings, so renames are atomic):

- ``OUT/s/``                 the published tree; its ``manifest.json`` (``"tool": "elsync"``)
                             marks it as elsync's;
- ``OUT/.s.lock``            an advisory lock held for the whole run (two runs on one folder
                             are serialized);
- ``OUT/.s.staging-XXXX/``   the tree being built;
- ``OUT/.s.old-XXXX/``       the previous tree, renamed aside while the new one is renamed in;
- ``OUT/s.failed/``          the outputs of the last failed run (its report), for the user.

Publishing: rename the old tree aside, rename the new one in, delete the old one. A run that is
killed at any moment leaves either the old or the new complete tree; :func:`recover` (run under
the lock at start-up) puts a tree aside back when the published one is missing and removes every
leftover staging or old folder.
"""

from __future__ import annotations

import contextlib
import errno
import os
import secrets
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from ..errors import OutputError, SystemNameError
from . import checkpoint, locks, ownership
from .provenance import read_manifest

LEFTOVER_KINDS = ("staging", "old", "trash")


def _leftovers(root: Path, name: str) -> list[Path]:
    if not root.is_dir():
        return []
    out = []
    for kind in LEFTOVER_KINDS:
        out += [p for p in root.glob(f".{name}.{kind}-*") if p.is_dir() and not p.is_symlink()]
    return sorted(out)


def check_root(root: Path) -> None:
    """``root`` is a folder (or can be created as one) and is writable.

    Raises:
        OutputError: naming ``root``.
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise OutputError(root, "is not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(root, f"cannot be created: {err.strerror or err}") from err
    if not os.access(root, os.W_OK | os.X_OK):
        raise OutputError(root, "is not writable")


def check_case(root: Path, name: str) -> None:
    """No other entry of ``root`` has ``name`` up to case (``Arm`` beside ``arm``): both systems
    would share the C macro prefix ``<NAME>_`` (header guard, status codes), and on a
    case-insensitive file system the same folder. Reads only.

    Raises:
        SystemNameError: naming the entry it collides with.
    """
    try:
        entries = os.listdir(root)
    except OSError:  # absent or unreadable: check_root reports it
        return
    for entry in sorted(entries):
        if entry != name and entry.upper() == name.upper():
            raise SystemNameError(
                name,
                f"differs only by case from {Path(root) / entry} (same C macro prefix "
                f"{name.upper()}_, and the same folder on case-insensitive file systems); "
                "rename the system or choose another --out",
            )


def check_owned(target: Path) -> None:
    """``target`` is absent or a folder elsync wrote (its manifest says so).

    Raises:
        OutputError: ``target`` is a file, a symbolic link or a folder without an elsync manifest.
    """
    target = Path(target)
    if target.is_symlink():
        raise OutputError(target, "is a symbolic link; elsync replaces only folders it wrote")
    if not target.exists():
        return
    if not target.is_dir():
        raise OutputError(target, "exists and is not a folder; elsync replaces only folders it "
                          "wrote")
    if read_manifest(target) is None:
        raise OutputError(
            target,
            "exists and was not written by elsync (no manifest.json with \"tool\": \"elsync\"); "
            "move it away or choose another --out",
        )


@contextmanager
def lock(root: Path, name: str, waiting: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold ``root/.name.lock`` exclusively for the duration (blocks while another run holds
    it, saying who): :func:`derive.publish.locks.exclusive`."""
    with locks.exclusive(Path(root) / name, waiting=waiting):
        yield


def leftovers(target: Path, kinds: tuple[str, ...]) -> list[Path]:
    """The temp folders ``.<name>.<kind>-*`` beside ``target`` (real folders only), sorted."""
    target = Path(target)
    pre = tuple(f".{target.name}.{k}-" for k in kinds)
    try:
        return sorted(p for p in target.parent.iterdir()
                      if p.name.startswith(pre) and p.is_dir() and not p.is_symlink())
    except OSError:
        return []


def recover_target(target: Path, kinds: tuple[str, ...], restorable: Callable[[Path], bool],
                   removable: Callable[[Path], bool]) -> list[str]:
    """The one recovery of elsync's publishers (derive, simulate; call under the lock): when
    ``target`` is missing and a tree was left aside by an interrupted swap (``.<name>.old-*``,
    ``restorable``), it is put back; every other leftover of ``kinds`` that is ``removable``
    (elsync's) is deleted. Returns what was done."""
    target, done = Path(target), []
    found = leftovers(target, kinds)
    if not target.exists():
        for old in reversed([p for p in found if p.name.startswith(f".{target.name}.old-")]):
            if restorable(old):
                old.rename(target)
                found.remove(old)
                done.append(f"restored {target} from an interrupted publish")
                break
    for p in found:
        if removable(p):
            shutil.rmtree(p, ignore_errors=True)
            done.append(f"removed stale {p.name}")
    return done


def recover(root: Path, name: str) -> list[str]:
    """Undo what an interrupted ``elsync derive`` left (call under :func:`lock`): a complete
    tree aside (its manifest says so) comes back when the published one is missing; every
    other staging, old or trash folder of ``name`` is removed (:func:`recover_target`)."""
    def complete(old: Path) -> bool:
        data = read_manifest(old)
        return data is not None and data.get("complete", True) is True

    return recover_target(Path(root) / name, LEFTOVER_KINDS, complete, lambda p: True)


def new_staging(root: Path, name: str) -> Path:
    """An empty staging folder beside ``root/name`` (mode as for a plain new folder)."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.staging-", dir=root))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    return tmp


def user_files(target: Path) -> list[Path]:
    """Files of the published ``target`` that are not elsync's: not listed in its manifest with
    their current hash (the user's: notes, the generated Makefile's build folder, a file the
    user edited), relative to ``target`` (:mod:`derive.publish.ownership`)."""
    data = read_manifest(target)
    if data is None:
        return []
    ours = ownership.listed(data) or {}
    return [Path(rel) for rel in ownership.foreign(target, ours, ("manifest.json",))]


def carry_over(target: Path, staging: Path) -> list[Path]:
    """Copy the user's files of ``target`` into ``staging`` (the old tree stays untouched, so a
    kill at any moment loses nothing).

    Raises:
        OutputError: a user file has the name of a file the new tree writes (a generated file
            the user edited, say); nothing is replaced.
    """
    if not target.is_dir():
        return []
    kept = user_files(target)
    clash = ownership.carry_over(target, staging, [k.as_posix() for k in kept])
    if clash is not None:
        raise OutputError(target / clash, "is not elsync's (not in the manifest, or changed "
                          "since it was written) but the new outputs write a file of this "
                          "name; move it away")
    return kept


def swap(new: Path, target: Path) -> None:
    """The one publishing step of elsync (derive and simulate; call under the lock): flush the
    complete tree ``new``, rename ``target`` aside, rename ``new`` in, delete the old tree. A kill
    at any moment leaves the old or the new tree (:func:`recover_target` finishes the job); the
    checkpoints ``publish:aside`` and ``publish:swapped`` are where the kill tests stop it."""
    new, target = Path(new), Path(target)
    _fsync_tree(new)
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{secrets.token_hex(4)}")
        target.rename(old)
        checkpoint.reached("publish:aside")
    try:
        new.rename(target)
    except OSError:
        if old is not None:
            old.rename(target)
        raise
    _fsync_dir(target.parent)
    if old is not None:
        checkpoint.reached("publish:swapped")
        shutil.rmtree(old, ignore_errors=True)


def publish(staging: Path, target: Path) -> None:
    """Replace ``target`` by the complete tree ``staging`` in one step (:func:`swap`)."""
    swap(staging, target)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """Every file of ``folder`` and the folder itself on disk before the rename."""
    for f in Path(folder).rglob("*"):
        if f.is_file() and not f.is_symlink():
            with contextlib.suppress(OSError), f.open("rb") as fh:
                os.fsync(fh.fileno())
    _fsync_dir(folder)


def set_aside_failed(staging: Path, root: Path, name: str) -> Path | None:
    """Move a failed run's staging tree to ``root/name.failed`` (replacing an older one elsync
    wrote); returns it, or None (staging removed) when that is not possible."""
    dest = Path(root) / f"{name}.failed"
    try:
        if dest.is_symlink() or (dest.exists() and read_manifest(dest) is None):
            raise OSError(errno.EEXIST, "not elsync's")
        trash = None
        if dest.exists():
            trash = dest.with_name(f".{name}.trash-{secrets.token_hex(4)}")
            dest.rename(trash)
        Path(staging).rename(dest)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
        return dest
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        return None
