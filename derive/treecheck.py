"""Is a committed tree current? Regenerate it and say, per differing file, why it differs.

Two trees of one system built from the same inputs (the manifest's ``input_hash``: the code,
templates, system module and pinned versions, :mod:`derive.publish.provenance`) must be
byte-identical on any host (docs/codegen.md). So a difference is one of:

- ``stale``: the inputs differ (the code changed since the tree was written): run
  ``make update-generated``;
- ``machine``: the inputs are the same and a file still differs: machine-dependent content, a
  portability defect to report (with the host's CPU, libc and the file named);
- ``missing`` / ``extra``: a file only one tree has (stale or machine, by the same rule).

>>> import tempfile, pathlib, json
>>> a, b = (pathlib.Path(tempfile.mkdtemp()) for _ in range(2))
>>> for d, text in ((a, "x"), (b, "y")):
...     _ = (d / "manifest.json").write_text(json.dumps({"tool": "elsync", "input_hash": "1"}))
...     _ = (d / "f.c").write_text(text)
>>> [f.kind for f in compare(a, b)]
['machine']
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import ChecksFailedError, OutputError
from .publish.provenance import read_manifest

__all__ = ["Finding", "compare", "check", "regenerate", "report"]


@dataclass(frozen=True)
class Finding:
    """One differing file: ``kind`` stale | machine | missing | extra, and a one-line detail."""

    path: str
    kind: str
    detail: str

    def line(self) -> str:
        """The one-line answer for this file."""
        return f"{self.path}: {self.kind}: {self.detail}"


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _changed_inputs(old: dict, new: dict) -> list[str]:
    a, b = old.get("inputs") or {}, new.get("inputs") or {}
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def _golden_detail(old: bytes, new: bytes) -> str:
    """Where two golden files first differ: a vector's inputs or outputs, and the kernel's
    libm-dependent calls."""
    a, b = old.decode().splitlines(), new.decode().splitlines()
    libm = next((ln.split(":", 1)[1].strip() for ln in b if ln.startswith("# libm:")), "?")
    rows_a = [ln for ln in a if ln and not ln.startswith("#")]
    rows_b = [ln for ln in b if ln and not ln.startswith("#")]
    if [ln for ln in a if ln.startswith("#")] != [ln for ln in b if ln.startswith("#")]:
        return "header lines differ"
    if len(rows_a) != len(rows_b):
        return f"{len(rows_a)} vectors against {len(rows_b)}"
    for i, (x, y) in enumerate(zip(rows_a, rows_b, strict=True)):
        if x != y:
            xin, _, xout = x.partition("|")
            yin, _, yout = y.partition("|")
            part = "inputs" if xin != yin else "outputs"
            return f"vector {i}: {part} differ (kernel libm calls: {libm})"
    return "bytes differ"


def _detail(path: str, old: bytes, new: bytes) -> str:
    if path.startswith("golden/") and path.endswith(".txt"):
        return _golden_detail(old, new)
    a, b = old.splitlines(), new.splitlines()
    for i, (x, y) in enumerate(zip(a, b)):  # noqa: B905 (lengths may differ)
        if x != y:
            return f"line {i + 1} differs"
    return f"{len(a)} lines against {len(b)}"


def compare(committed: Path, fresh: Path) -> list[Finding]:
    """The differing files of two trees of one system (module docstring), sorted by path.

    Raises:
        OutputError: a folder is not an elsync tree (no elsync ``manifest.json``).
    """
    metas = []
    for folder in (committed, fresh):
        data = read_manifest(Path(folder))
        if data is None:
            raise OutputError(Path(folder), "not an elsync tree (no elsync manifest.json)")
        metas.append(data)
    old, new = metas
    changed = _changed_inputs(old, new)
    stale = old.get("input_hash") != new.get("input_hash")
    why = ("inputs changed (" + ", ".join(changed[:3]) + (", ..." if len(changed) > 3 else "")
           + "): run `make update-generated`") if stale else ""
    a, b = _files(Path(committed)), _files(Path(fresh))
    out = []
    for path in sorted(set(a) | set(b)):
        if path == "manifest.json" or a.get(path) == b.get(path):
            continue
        if path not in b:
            kind, detail = "missing", "only in the committed tree"
        elif path not in a:
            kind, detail = "extra", "only in the regenerated tree"
        else:
            kind, detail = ("stale" if stale else "machine"), _detail(path, a[path], b[path])
        if stale:
            detail = f"{detail}; {why}"
        else:
            detail = (f"{detail}; same inputs, so this is machine-dependent content: a defect "
                      "to report with the host's CPU and libc")
        out.append(Finding(path, kind, detail))
    if not out and a.get("manifest.json") != b.get("manifest.json"):
        kind = "stale" if stale else "machine"
        out.append(Finding("manifest.json", kind, why or "manifests differ with the same "
                           "inputs and outputs: a defect to report"))
    return out


def regenerate(committed: Path, into: Path) -> Path:
    """Regenerate the system of ``committed`` (its manifest names it; its override, if any, is
    allowed again, its precision and regrouping chosen again) under ``into``; returns the
    fresh tree."""
    from . import pipeline

    data = read_manifest(Path(committed))
    if data is None or not isinstance(data.get("system"), str):
        raise OutputError(Path(committed), "not an elsync tree (no elsync manifest.json)")
    allow = bool((data.get("override") or {}).get("allow_failed_checks"))
    codegen = data.get("library") != "skipped"
    try:
        out: object = pipeline.run(data["system"], into, allow_failed=allow, force=True,
                                   codegen=codegen, precision=pipeline.recorded_precision(data),
                                   regroup=bool(data.get("regroup")))
    except ChecksFailedError as err:
        out = err.outcome
        if not isinstance(out, pipeline.Outcome):
            raise
    assert isinstance(out, pipeline.Outcome)
    return Path(out.folder)


def check(committed: Path) -> list[Finding]:
    """Regenerate ``committed`` in a temporary folder and :func:`compare`."""
    with tempfile.TemporaryDirectory(prefix="elsync-check-") as tmp:
        return compare(Path(committed), regenerate(Path(committed), Path(tmp)))


def report(findings: list[Finding], name: str) -> str:
    """The lines ``elsync check-tree`` prints for one tree."""
    if not findings:
        return f"{name}: up to date"
    kinds = sorted({f.kind for f in findings})
    head = f"{name}: {len(findings)} file(s) differ ({', '.join(kinds)})"
    return "\n".join([head] + [f"  {f.line()}" for f in findings])
