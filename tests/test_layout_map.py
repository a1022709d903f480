"""The README's layout map lists every module of the packages with one line each (issue 20): a
module added without its line fails here."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Every package folder of the three roots, found on disk: a new sub-package needs its block.
PACKAGES = sorted(
    f.parent.relative_to(ROOT).as_posix()
    for root in ("elsync", "derive", "runtime")
    for f in (ROOT / root).rglob("__init__.py")
    if not (ROOT / root).is_symlink() and not f.relative_to(ROOT).parts[0] == "elsync"
    or f.parent == ROOT / "elsync"
)


def test_every_module_has_its_line() -> None:
    text = (ROOT / "README.md").read_text()
    layout = text[text.index("## Layout"):text.index("## How the proofs work")]
    lines = layout.splitlines()
    for pkg in PACKAGES:
        folder = Path(pkg).name + "/"
        start = next(i for i, ln in enumerate(lines) if ln.strip().startswith(folder))
        depth = len(lines[start]) - len(lines[start].lstrip())
        block = []
        for ln in lines[start + 1:]:
            if ln.strip() and len(ln) - len(ln.lstrip()) <= depth:
                break
            block.append(ln)
        own = [ln for ln in block if len(ln) - len(ln.lstrip()) == depth + 2]
        listed = {m.group(1) for ln in own if (m := re.match(r"\s+(\w+\.py)\s", ln))}
        modules = {p.name for p in (ROOT / pkg).glob("*.py")}
        assert modules == listed, (pkg, sorted(modules ^ listed))
