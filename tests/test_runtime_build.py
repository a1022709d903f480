"""runtime.build: the compiled-library cache follows the sources' bytes."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from elsync.runtime import build

GEN = Path(__file__).resolve().parents[1] / "generated" / "spacecraft"


@pytest.fixture()
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("ELSYNC_RUNTIME_CACHE", str(tmp_path / "cache"))
    dst = tmp_path / "spacecraft"
    shutil.copytree(GEN, dst)
    return dst


def test_unchanged_sources_reuse_the_library_without_rereading(
        folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lib = build.library_path("spacecraft", folder)
    assert lib.is_file()
    reads: list[Path] = []
    real = Path.read_bytes

    def spy(self: Path) -> bytes:
        reads.append(self)
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", spy)
    assert build.library_path("spacecraft", folder) == lib
    assert reads == []


def test_a_rewritten_source_of_the_same_size_builds_a_new_library(folder: Path) -> None:
    lib = build.library_path("spacecraft", folder)
    src = folder / "spacecraft.c"
    text = src.read_bytes()
    st = src.stat()
    # same length, different bytes (one comment character), rewritten in place (same inode)
    # with a later mtime: the generator replaces files by rename, which changes the inode too.
    i = text.index(b"Do not edit")
    new = text[:i] + b"Do_not edit" + text[i + len(b"Do not edit"):]
    assert len(new) == len(text)
    src.write_bytes(new)
    os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))
    lib2 = build.library_path("spacecraft", folder)
    assert lib2 != lib and lib2.is_file()
    # back to the first bytes: the first library again (content-addressed)
    src.write_bytes(text)
    os.utime(src, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000))
    assert build.library_path("spacecraft", folder) == lib
