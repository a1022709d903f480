"""What elsync owns in an output folder, one design for derive, simulate and campaigns.

A folder elsync writes carries a marker: a JSON file written for that purpose (derive: the
tree's ``manifest.json``; simulate: ``.elsync-output``; campaigns: ``campaign.json``) with
``"tool"`` starting with ``"elsync"`` and ``"files"``: relative path -> SHA-256 of every file
elsync wrote there. A file is elsync's only when the marker lists it with its current hash;
every other file in the folder (a user's notes, a file the user edited, a copied
``metrics.json``) is the user's: replacing the folder carries it over into the new tree, or the
command refuses, naming it (when the new tree writes a file of that name); it is never deleted.
A folder without a marker is not elsync's at all (refused unless empty).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

__all__ = ["read", "listed", "files_of", "foreign", "carry_over", "sha256"]

MAX_MARKER = 16 << 20  # a marker larger than this is not one


def sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read(marker: Path) -> dict[str, Any] | None:
    """The marker document at ``marker`` when it is elsync's (a regular file, JSON object,
    ``tool`` starting with "elsync"), else None."""
    p = Path(marker)
    try:
        if p.is_symlink() or not p.is_file() or p.stat().st_size > MAX_MARKER:
            return None
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(doc, dict) or not str(doc.get("tool", "")).startswith("elsync"):
        return None
    return doc


def listed(doc: dict[str, Any] | None) -> dict[str, str] | None:
    """The ``files`` table of a marker document (None: no such table)."""
    files = (doc or {}).get("files")
    if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                              for k, v in files.items()):
        return None
    return files


def files_of(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """Relative path -> SHA-256 of every regular file under ``folder`` (symbolic links are not
    followed and count as files), sorted, without the names in ``skip``."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if rel in skip:
            continue
        if p.is_symlink():
            out[rel] = "symlink"
        elif p.is_file():
            out[rel] = sha256(p)
    return out


def foreign(folder: Path, ours: dict[str, str], skip: tuple[str, ...] = ()) -> list[str]:
    """Files under ``folder`` that are not elsync's: not listed in ``ours`` with their current
    hash (``skip``: the marker itself), sorted."""
    out = []
    for p in sorted(Path(folder).rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if rel in skip or (p.is_dir() and not p.is_symlink()):
            continue
        if p.is_symlink() or ours.get(rel) != sha256(p):
            out.append(rel)
    return out


def carry_over(old: Path, new: Path, files: list[str]) -> str | None:
    """Copy the user's ``files`` of the tree ``old`` into ``new`` (the old tree stays as it is,
    so a kill at any moment loses nothing). Returns the first of them whose name the new tree
    already has (nothing is copied then), or None."""
    for rel in files:
        if (Path(new) / rel).exists() or (Path(new) / rel).is_symlink():
            return rel
    for rel in files:
        src, dst = Path(old) / rel, Path(new) / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst, follow_symlinks=False)
    return None
