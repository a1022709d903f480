"""Publishing: ownership marker, atomic replace, recovery from every interrupted state, lock."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from elsync.derive.errors import OutputError
from elsync.derive.publish import staging


def _tree(folder: Path, tag: str, complete: bool = True) -> Path:
    folder.mkdir(parents=True)
    (folder / "a.txt").write_text(tag)
    (folder / "manifest.json").write_text(
        json.dumps({"tool": "elsync", "complete": complete,
                    "files": {"a.txt": hashlib.sha256(tag.encode()).hexdigest()}})
    )
    return folder


def _content(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_check_owned_refuses_what_elsync_did_not_write(tmp_path: Path) -> None:
    staging.check_owned(tmp_path / "absent")  # absent: fine
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not written by elsync") as err:
        staging.check_owned(user)
    assert err.value.path == user
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        staging.check_owned(tmp_path / "file")
    (tmp_path / "link").symlink_to(user)
    with pytest.raises(OutputError, match="symbolic link"):
        staging.check_owned(tmp_path / "link")
    (user / "manifest.json").write_text('{"tool": "someone else"}')
    with pytest.raises(OutputError):
        staging.check_owned(user)
    staging.check_owned(_tree(tmp_path / "ours", "old"))
    assert (user / "notes.txt").read_text() == "mine"


def test_check_root(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="not a folder"):
        staging.check_root(tmp_path / "f")
    with pytest.raises(OutputError, match="cannot be created"):
        staging.check_root(tmp_path / "f" / "sub")
    staging.check_root(tmp_path / "new" / "deep")
    assert (tmp_path / "new" / "deep").is_dir()


def test_publish_replaces_whole_tree(tmp_path: Path) -> None:
    _tree(tmp_path / "s", "old")
    (tmp_path / "s" / "stale.c").write_text("ours, listed before")
    new = _tree(staging.new_staging(tmp_path, "s") / "x", "new").parent
    (new / "x").rename(new / "y")
    staging.publish(new, tmp_path / "s")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
    assert (tmp_path / "s" / "y" / "a.txt").read_text() == "new"


def test_publish_rolls_back_when_the_second_rename_fails(tmp_path: Path, monkeypatch) -> None:
    old = _content(_tree(tmp_path / "s", "old"))
    missing = tmp_path / ".s.staging-gone"  # renaming it in fails
    with pytest.raises(OSError):
        staging.publish(missing, tmp_path / "s")
    assert _content(tmp_path / "s") == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


@pytest.mark.parametrize(
    "state", ["aside_only", "aside_and_staging", "published_and_aside", "staging_only"]
)
def test_recover_every_interrupted_state(tmp_path: Path, state: str) -> None:
    """A kill between any two steps of publish leaves one of these; recovery gives one tree."""
    if state == "aside_only":  # killed between 'rename old aside' and 'rename new in'
        _tree(tmp_path / ".s.old-1234", "old")
    elif state == "aside_and_staging":
        _tree(tmp_path / ".s.old-1234", "old")
        _tree(tmp_path / ".s.staging-abcd", "new")
    elif state == "published_and_aside":  # killed while deleting the old tree
        _tree(tmp_path / "s", "new")
        (tmp_path / ".s.old-1234").mkdir()
        (tmp_path / ".s.old-1234" / "half.c").write_text("x")
    else:  # killed while building
        _tree(tmp_path / "s", "old")
        (tmp_path / ".s.staging-abcd").mkdir()
    (tmp_path / ".other.staging-1").mkdir()  # another system's: untouched
    done = staging.recover(tmp_path, "s")
    assert done
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.staging-1", "s"]
    want = "new" if state == "published_and_aside" else "old"
    assert (tmp_path / "s" / "a.txt").read_text() == want
    assert staging.recover(tmp_path, "s") == []


def test_recover_never_restores_an_incomplete_tree(tmp_path: Path) -> None:
    _tree(tmp_path / ".s.old-1", "failed", complete=False)
    staging.recover(tmp_path, "s")
    assert not (tmp_path / "s").exists() and not list(tmp_path.iterdir())


def test_user_files_are_carried_over_not_deleted(tmp_path: Path) -> None:
    old = _tree(tmp_path / "s", "old")
    (old / "notes.md").write_text("mine")
    (old / "build").mkdir()
    (old / "build" / "lib.a").write_text("obj")
    assert staging.user_files(old) == [Path("build/lib.a"), Path("notes.md")]  # files
    new = staging.new_staging(tmp_path, "s")
    (new / "a.txt").write_text("new")
    (new / "manifest.json").write_text((old / "manifest.json").read_text())
    assert staging.carry_over(old, new) == [Path("build/lib.a"), Path("notes.md")]
    staging.publish(new, old)
    assert (old / "notes.md").read_text() == "mine" and (old / "build" / "lib.a").is_file()
    # A user file with the name of a new output is refused, not overwritten.
    new = staging.new_staging(tmp_path, "s")
    (new / "notes.md").write_text("generated")
    with pytest.raises(OutputError, match="notes.md"):
        staging.carry_over(old, new)


def test_set_aside_failed_replaces_only_its_own(tmp_path: Path) -> None:
    first = staging.set_aside_failed(_tree(tmp_path / ".s.staging-1", "f1", False), tmp_path, "s")
    assert first == tmp_path / "s.failed" and (first / "a.txt").read_text() == "f1"
    second = staging.set_aside_failed(_tree(tmp_path / ".s.staging-2", "f2", False), tmp_path, "s")
    assert (second / "a.txt").read_text() == "f2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.failed"]
    (second / "manifest.json").unlink()  # now it is not recognisably ours: left alone
    assert staging.set_aside_failed(_tree(tmp_path / ".s.staging-3", "f3"), tmp_path, "s") is None
    assert (second / "a.txt").read_text() == "f2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.failed"]


HOLD = """
import sys, time
from pathlib import Path
from elsync.derive.publish import staging
with staging.lock(Path(sys.argv[1]), "s"):
    print("locked", flush=True)
    time.sleep(float(sys.argv[2]))
"""


def test_lock_serializes_two_processes(tmp_path: Path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path), "1.5"],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    t0 = time.monotonic()
    waits: list[str] = []
    with staging.lock(tmp_path, "s", waiting=waits.append):
        waited = time.monotonic() - t0
    holder.wait(timeout=30)
    assert waits and f"waiting for process {holder.pid}" in waits[0]  # names the holder
    assert waited > 0.5  # it blocked until the holder released
    assert not list(tmp_path.iterdir())  # the lock file is removed on release


def test_lock_of_a_killed_holder_is_released(tmp_path: Path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path), "60"],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    holder.kill()
    holder.wait(timeout=30)
    with staging.lock(tmp_path, "s"):
        pass
    assert not list(tmp_path.iterdir())
