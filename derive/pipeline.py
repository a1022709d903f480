"""The main job for one system: derive -> prove -> report -> generate C -> compile -> self-test,
published as one complete tree ``<out>/<system>/``.

Inputs are hashed (:mod:`derive.publish.provenance`); when the manifest of the published tree says
the run completed, records the same inputs and every listed output is intact, nothing is redone.
Every run builds a complete tree in a staging folder and publishes it in one step
(:mod:`derive.publish.staging`); a run that fails or is killed leaves the previous tree as it was.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import checks, report, systems
from .derivation import REQUIRED, Derivation, derive
from .errors import (
    ChecksFailedError,
    ElsyncError,
    OutputError,
    PrecisionError,
    RunFailedError,
    SystemNameError,
)
from .mechanics.model import SystemSpec
from .precision import DEFAULT as PRECISION_DEFAULT
from .precision import PRECISIONS
from .publish import checkpoint, staging
from .publish.provenance import (
    Source,
    banner,
    combined_hash,
    input_hashes,
    intact,
    manifest,
    output_hashes,
    read_manifest,
    write_manifest,
)

ROOT = Path(__file__).resolve().parent.parent
__all__ = ["run", "Outcome", "CheckRow", "banner", "say", "ROOT"]


@dataclass(frozen=True)
class CheckRow:
    """One line of the check table: from a fresh derivation or from ``derivation.json``."""

    name: str
    holds: bool | None
    required: bool
    note: str
    reason: str
    seconds: float | None = None
    fix: str = ""  # the registry's one-line known fix of a failed required check (derive.checks)


@dataclass
class Outcome:
    """What a run produced.

    Attributes:
        derivation: the derivation (None when the published tree was up to date).
        library: "generated", "refused" (required checks failed), or "skipped" (no codegen).
        checks: the check table (always filled, from the cache when up to date).
        notes: what start-up recovery did (leftovers of interrupted runs).
    """

    system: str
    folder: Path
    derivation: Derivation | None
    cached: bool
    failed: list[str]
    library: str = "skipped"
    checks: list[CheckRow] = field(default_factory=list)
    selftest: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _one_line(text: object, limit: int = 160) -> str:
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[: limit - 3] + "..."


def _rows_from_derivation(der: Derivation) -> list[CheckRow]:
    rows = []
    fixes = checks.fixes(der)
    for name, c in der.checks.items():
        d = c.decision
        reason = d.why or ("" if d.residual is None else f"residual {d.residual}")
        rows.append(CheckRow(name, c.holds, name in REQUIRED, c.note, _one_line(reason),
                             c.seconds, fixes.get(name, "")))
    return rows


def _rows_from_json(folder: Path, order: list[str]) -> list[CheckRow]:
    data = json.loads((folder / "derivation.json").read_text())
    checks = data.get("checks", {})
    names = [n for n in order if n in checks] + sorted(set(checks) - set(order))
    rows = []
    for name in names:
        c = checks[name]
        reason = c.get("why") or (f"residual {c['residual']}" if c.get("residual") else "")
        rows.append(CheckRow(name, c.get("holds"), bool(c.get("required")), c.get("note", ""),
                             _one_line(reason), None, c.get("fix") or ""))
    return rows


def _expected(failed: list[str], allow_failed: bool, codegen: bool) -> tuple[str, list[str]]:
    """The library state and recorded override a run with these inputs publishes."""
    if not codegen:
        return "skipped", []
    if failed and not allow_failed:
        return "refused", []
    return "generated", list(failed)


def _recorded_override(data: dict) -> list[str]:
    return list((data.get("override") or {}).get("allow_failed_checks", []))


def recorded_precision(data: dict) -> str:
    """The ``--precision`` a manifest records (trees written before the choice: both)."""
    return str(data.get("precision") or PRECISION_DEFAULT)


def _up_to_date(folder: Path, digest: str, allow_failed: bool, codegen: bool,
                precision: str = PRECISION_DEFAULT, regroup: bool = False) -> dict | None:
    """The manifest of ``folder`` when it satisfies this run, else None."""
    data = read_manifest(folder)
    if data is None or data.get("complete") is not True or data.get("input_hash") != digest:
        return None
    failed = list(data.get("failed_checks", []))
    library, override = _expected(failed, allow_failed, codegen)
    same = (data.get("library") == library and _recorded_override(data) == override
            and (library != "generated" or recorded_precision(data) == precision)
            and bool(data.get("regroup")) == regroup)
    report_only = not codegen and data.get("library") in ("generated", "refused")
    if not (same or report_only) or not intact(folder, data):
        return None
    return data


def _spec_text(spec: SystemSpec) -> str:
    """Canonical text of a system built in Python (its provenance)."""
    import sympy as sp

    return json.dumps({
        "kind": spec.kind, "description": spec.description,
        "q": [sp.srepr(s) for s in spec.q], "qd": [sp.srepr(s) for s in spec.qd],
        "parameters": [sp.srepr(s) for s in spec.parameters],
        "lagrangian": sp.srepr(spec.lagrangian),
        "nominal": {sp.srepr(k): sp.srepr(v) for k, v in spec.nominal.items()},
        "labels": spec.labels, "units": spec.units,
        "base_parameters": None if spec.physical is None else spec.physical.document(),
    }, sort_keys=True)


def _build(tmp: Path, der: Derivation, library: str, override: list[str], step,
           keep: Path | None = None, precision: str = PRECISION_DEFAULT) -> dict:
    """Write the report and (when ``library == "generated"``) the self-tested C into ``tmp``."""
    (tmp / "derivation.json").write_text(report.json_text(der))
    (tmp / "derivation.md").write_text(report.markdown(der, banner("derive.report")))
    if library != "generated":
        return {}
    from . import codegen as cg  # late: CasADi emission is not needed to derive

    step("generate C")
    lib = cg.emit_library(der, tmp, override, precision)
    step("compile and self-test")
    return cg.selftest(tmp, lib.kernels, keep, lib.reference)


def _os_error(err: OSError, fallback: Path) -> OutputError:
    where = err.filename or fallback
    return OutputError(where, err.strerror or str(err))


def run(
    system: str | SystemSpec,
    out_root: Path,
    *,
    allow_failed: bool = False,
    force: bool = False,
    codegen: bool = True,
    progress: Callable[[str], None] | None = None,
    derivation: Derivation | None = None,
    keep_objects: Path | None = None,
    precision: str = PRECISION_DEFAULT,
    regroup: bool = False,
) -> Outcome:
    """Derive and prove ``system``, generate and self-test its C library, publish
    ``out_root/<system>/``.

    Args:
        system: a registered name, a path to a system module file, or a :class:`SystemSpec`.
        derivation: an existing derivation of ``system`` (skips deriving again).
        keep_objects: keep the self-test's shared objects (``k64.so``, ``k32.so``) there.
        precision: the builds of the C library, ``both`` (default), ``double`` or ``float``
            (:mod:`derive.precision`; recorded in the manifest and layout.json).
        regroup: regroup linear but non-identifiable parameters into base parameters
            (:mod:`derive.mechanics.regroup`; recorded in the manifest).

    The report is published whether or not the required checks hold; the C library only when
    they hold or ``allow_failed`` is set (the override is then recorded in the manifest and in
    every generated file's banner). ``codegen=False`` publishes the report alone.

    Raises:
        UnknownSystemError, SystemFileError, SystemNameError, SystemDefinitionError,
        NotLinearInParametersError, NotPositiveDefiniteError: bad input (nothing is written;
            SystemNameError also when ``out_root`` holds a system differing only by case).
        OutputError: the output folder is not elsync's, not writable, or the disk is full
            (the published tree is unchanged).
        ChecksFailedError: required checks fail and ``allow_failed`` is False (report
            published, no C).
        RunFailedError: code generation, compilation or self-test failed (published tree
            unchanged; the failed run's outputs are in ``out_root/<system>.failed``).
    """
    if isinstance(system, SystemSpec) and system.origin is not None:
        spec, source = system, Source(module=system.origin)
    elif isinstance(system, SystemSpec):
        spec, source = system, Source(text=_spec_text(system))
    else:
        spec, source = systems.resolve(system)
    if regroup:
        from .mechanics.regroup import regrouped

        spec = dataclasses.replace(regrouped(spec), origin=spec.origin)
    name = spec.name
    root = Path(out_root)
    folder = root / name
    if precision not in PRECISIONS:
        raise PrecisionError("--precision", f"{precision!r}: expected one of "
                             f"{', '.join(PRECISIONS)}")
    _refuse_shadowing(spec, source, root)
    report_step = progress or (lambda _m: None)

    def step(msg: str) -> None:
        report_step(msg)
        checkpoint.reached(f"stage:{msg.split()[0] if msg.startswith('publish ') else msg}")

    staging.check_case(root, name)
    staging.check_root(root)
    try:
        with staging.lock(root, name, waiting=step):
            return _locked(spec, source, root, folder, allow_failed, force, codegen, step,
                           derivation, keep_objects, precision, regroup)
    except OSError as err:
        raise _os_error(err, folder) from None


def _refuse_shadowing(spec: SystemSpec, source: Source, root: Path) -> None:
    """A user's system file named like a registered system may not be published over the
    checkout's ``generated/<name>`` (the shipped tree of the registered one)."""
    module = source.module
    if module is None or Path(module).resolve().parent == systems.FOLDER.resolve():
        return
    if spec.name in systems.names() and root.resolve() == (ROOT / "generated").resolve():
        raise SystemNameError(spec.name, f"is the name of the registered system "
                              f"derive/systems/{spec.name}.py, and {module} would replace its "
                              f"tree {root / spec.name}: rename the file or give --out DIR "
                              "(`make derive SYSTEM=... OUT=DIR`)")


def _locked(spec, source, root, folder, allow_failed, force, codegen, step, derivation,
            keep_objects=None, precision=PRECISION_DEFAULT, regroup=False):
    name = spec.name
    notes = staging.recover(root, name)
    for note in notes:
        step(note)
    staging.check_owned(folder)
    hashes = input_hashes(name, source)
    digest = combined_hash(hashes)
    data = None if force else _up_to_date(folder, digest, allow_failed, codegen, precision,
                                          regroup)
    if data is not None:
        _drop_failed(root, name)
        failed = list(data.get("failed_checks", []))
        out = Outcome(name, folder, None, True, failed, data.get("library", "skipped"),
                      _rows_from_json(folder, list(data.get("checks", []))), notes=notes)
        return _verdict(out, allow_failed)
    der = derivation if derivation is not None else derive(spec, step)
    failed = der.failed()
    library, override = _expected(failed, allow_failed, codegen)
    tmp = staging.new_staging(root, name)
    try:
        figures = _build(tmp, der, library, override, step, keep_objects, precision)
        lay = tmp / "layout.json"  # codegen's estimate structures (the mask is data)
        doc = json.loads(lay.read_text()) if lay.is_file() else {}
        # leaders-only libraries also record why they have no follower side
        structures = {k: doc[k] for k in ("structures", "default_structure", "follower_absent")
                      if k in doc}
        if library == "generated":
            structures["precision"] = precision
        if regroup:
            structures["regroup"] = True
        write_manifest(tmp, {**manifest(name, hashes, output_hashes(tmp), override=override,
                                        library=library, failed=failed, complete=True,
                                        checks=list(der.checks)), **structures})
        staging.carry_over(folder, tmp)
        step(f"publish {folder}")
        staging.publish(tmp, folder)
    except (ElsyncError, OSError) as err:
        if isinstance(err, OutputError) or not tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        kept = None
        try:
            write_manifest(tmp, {**manifest(name, hashes, output_hashes(tmp), override=override,
                                            library="failed", failed=failed, complete=False,
                                            checks=list(der.checks)),
                                 "error": str(err)})
            kept = staging.set_aside_failed(tmp, root, name)
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(err, OSError):
            raise _os_error(err, folder) from None
        raise RunFailedError(name, err, kept) from err
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _drop_failed(root, name)
    out = Outcome(name, folder, der, False, failed, library, _rows_from_derivation(der), figures,
                  notes)
    return _verdict(out, allow_failed)


def _drop_failed(root: Path, name: str) -> None:
    """Remove ``root/name.failed`` (elsync's) once a run of ``name`` succeeded."""
    stale = root / f"{name}.failed"
    if stale.is_dir() and not stale.is_symlink() and read_manifest(stale) is not None:
        shutil.rmtree(stale, ignore_errors=True)


def _missing_regressors(out: Outcome) -> list[tuple[str, bool]]:
    """The regressors code generation cannot form, each with whether its absence is decided
    (True: "no finite form"; False: "not formed within the budget"), from the derivation or
    from its JSON."""
    if out.derivation is not None:
        return [(n, r.decided is not False) for n, r in out.derivation.regressors.items()
                if not r.exists]
    try:
        regs = json.loads((out.folder / "derivation.json").read_text()).get("regressors", {})
    except (OSError, ValueError, AttributeError):
        return []
    return [(n, r.get("decided") is not False) for n, r in regs.items()
            if isinstance(r, dict) and r.get("exists") is False]


def _verdict(out: Outcome, allow_failed: bool) -> Outcome:
    """``out``, or ChecksFailedError (carrying ``out``) when required checks failed unallowed."""
    if out.failed and not allow_failed:
        missing = _missing_regressors(out)
        text = [f"{n} ({'no finite form' if d else 'not formed within the budget'})"
                for n, d in missing]
        # Only cross-agent regressors missing, one provably: the override gives a leaders-only
        # library (derive.codegen.laws.follower_absent decides the same from the derivation).
        own = {"M", "C", "G"}
        leaders_only = any(d for _, d in missing) and not own & {n for n, _ in missing}
        fixes = [r.fix for r in out.checks if r.fix and r.name in out.failed]
        err = ChecksFailedError(out.system, out.failed, text, leaders_only,
                                fixes[0] if fixes and not text else None)
        err.outcome = out
        raise err
    return out


class Progress:
    """Progress lines on stderr with the elapsed time since the start (any output, not only a
    terminal): ``  ... [  1.2 s] theorem_1``."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        print(f"  ... [{time.perf_counter() - self.t0:6.1f} s] {msg}", file=sys.stderr,
              flush=True)


def say(msg: str) -> None:
    """Progress line on stderr."""
    print(f"  ... {msg}", file=sys.stderr, flush=True)


def isolate_from_make() -> None:
    """Drop the caller's make variables (``MAKEFLAGS`` ...) so that the self-test's sub-make of
    the generated Makefile is not steered by the make that started elsync."""
    for var in ("MAKEFLAGS", "MFLAGS", "MAKEOVERRIDES", "MAKELEVEL", "GNUMAKEFLAGS"):
        os.environ.pop(var, None)
