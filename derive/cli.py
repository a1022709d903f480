"""Command line: ``elsync derive SYSTEM``, ``elsync systems`` (also ``python -m derive``)."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from . import __version__, pipeline, systems
from .errors import ChecksFailedError, ElsyncError
from .precision import DEFAULT as PRECISION_DEFAULT
from .precision import PRECISIONS

MARK = {True: "ok  ", False: "FAIL", None: "??  "}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="elsync",
        description="Derive, prove and generate code for distributed adaptive synchronization "
        "of uncertain Euler-Lagrange systems.",
        epilog="See README.md; `python -m runtime --help` simulates networks on the generated C.",
    )
    p.add_argument("--version", action="version", version=f"elsync {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    d = sub.add_parser(
        "derive",
        help="derive, prove, generate and self-test the C library of SYSTEM",
        description="Derive M, C, G and the regressors of SYSTEM, prove the matching conditions "
        "and Lyapunov theorems, write generated/SYSTEM/derivation.{json,md}, then generate, "
        "compile and self-test the C library (unless required checks fail).",
        epilog="exit status: 0 success, 1 required checks failed (report published, no C), "
        "2 bad input or a failed run (the published tree is unchanged; the failed run's outputs "
        "are in OUT/SYSTEM.failed). Examples: elsync derive pendulum --out gen; "
        "elsync derive path/to/my_arm.py --out gen",
    )
    d.add_argument(
        "system",
        nargs="?",
        default="spacecraft",
        help="a registered system name (`elsync systems`) or the path of a system module file "
        "(e.g. path/to/my_arm.py; the file name is the system name). Default: spacecraft",
    )
    d.add_argument(
        "--out",
        type=Path,
        default=Path("generated"),
        help="output root (default: generated); OUT/SYSTEM is replaced only if elsync wrote it",
    )
    d.add_argument(
        "--allow-failed-checks",
        action="store_true",
        help="write outputs even when required checks fail (recorded in the manifest)",
    )
    d.add_argument(
        "--precision",
        choices=PRECISIONS,
        default=PRECISION_DEFAULT,
        help="the builds of the C library: both (default), double (no float build: for a "
        "double-precision FPU, or when the float self-test fails) or float (a single-precision "
        "FPU; the double reference is still checked, and simulation needs the double build); "
        "recorded in the manifest and layout.json",
    )
    d.add_argument(
        "--regroup",
        action="store_true",
        help="regroup parameters that the Lagrangian cannot tell apart (linear but not "
        "identifiable: the warning names the combinations) into base parameters theta_k; "
        "identifiable parameters are kept as given; recorded in the manifest",
    )
    d.add_argument("--force", action="store_true", help="ignore the input-hash cache")
    d.add_argument("--no-codegen", action="store_true", help="stop after the derivation report")
    d.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    sub.add_parser("systems", help="list the known systems (broken modules are marked)")
    c = sub.add_parser(
        "check-tree",
        help="regenerate elsync trees and say why each differing file differs",
        description="Regenerate each TREE (its manifest names the system and any override) in "
        "a temporary folder and compare byte for byte. Each differing file is `stale` (the "
        "inputs changed: run `make update-generated`) or `machine` (same inputs, different "
        "bytes: machine-dependent content, a defect to report).",
        epilog="exit status: 0 every tree up to date, 1 some file differs, 2 bad input. "
        "Example: elsync check-tree generated/spacecraft generated/spacecraft_full",
    )
    c.add_argument("trees", nargs="+", type=Path, metavar="TREE", help="an elsync tree")
    c.add_argument("--against", type=Path, metavar="FRESH",
                   help="compare the one TREE with this tree instead of regenerating it")
    c.add_argument("--update", action="store_true",
                   help="regenerate each TREE in place instead (what `make update-generated` "
                   "runs)")
    return p


def _check_tree(args: argparse.Namespace) -> int:
    from . import treecheck

    if args.against is not None and len(args.trees) != 1:
        print("elsync: error: --against takes exactly one TREE", file=sys.stderr)
        return 2
    differ = False
    for tree in args.trees:
        if args.update:
            treecheck.regenerate(tree, tree.parent)
            print(f"{tree}: regenerated")
            continue
        if args.against is not None:
            found = treecheck.compare(tree, args.against)
        else:
            found = treecheck.check(tree)
        differ = differ or bool(found)
        print(treecheck.report(found, str(tree)))
    return 1 if differ else 0


def _table(outcome: pipeline.Outcome) -> None:
    """The check table, with a one-line reason under every failed required check."""
    for row in outcome.checks:
        took = f"{row.seconds:6.2f} s" if row.seconds is not None else "  cached"
        need = "required" if row.required else "        "
        print(f"  {MARK[row.holds]} {row.name:<34} {need} {took}  {row.note}".rstrip())
        if row.required and row.holds is not True and row.reason:
            print(f"       reason: {row.reason}")
        if row.required and row.holds is not True and row.fix:
            print(f"       fix: {row.fix}")


def _summary(outcome: pipeline.Outcome, seconds: float) -> None:
    if outcome.cached:
        print(f"{outcome.system}: up to date ({outcome.folder}), {seconds:.2f} s; checks as "
              "recorded:")
    else:
        print(f"{outcome.system}: derived and checked in {seconds:.2f} s -> {outcome.folder}")
    _table(outcome)
    der = outcome.derivation
    if der is not None:
        from .regressors.base_parameters import identifiability

        idf = identifiability(der.spec.lagrangian, tuple(der.spec.parameters))
        for h in idf.hidden:
            dirs = ", ".join(f"d{p} = {v}" for p, v in h.items())
            print(f"  warning: parameters not identifiable: L is unchanged along ({dirs}); "
                  f"rank {idf.rank} of {len(idf.parameters)} (see derivation.md; --regroup "
                  "regroups them into base parameters)")
        for name, reg in der.regressors.items():
            size = f"{len(reg.theta)} parameters, {reg.m} rows" if reg.phi is not None else "-"
            print(f"  regressor {name:<8} {'exists' if reg.exists else 'absent'}  {size}")
    if outcome.selftest:
        f = outcome.selftest
        keys = ("kernels", "golden_vectors", "max_ulp", "float_bound_max", "float_max_rel",
                "exported", "seconds")
        figures = ", ".join(
            f"{k}={f[k]:.2g}" if isinstance(f.get(k), float) else f"{k}={f.get(k)}"
            for k in keys
            if k in f
        )
        builds = " + ".join(f.get("builds", ["double", "float"]))
        print(f"  C library: generated, compiled (strict, {builds}) and self-tested: {figures}")
    elif outcome.library == "generated":
        print("  C library: generated, compiled and self-tested (recorded in the manifest)")
    elif outcome.library == "refused":
        print("  C library: not generated (required checks failed)")
    else:
        print("  C library: not generated (--no-codegen)")
    absent = _follower_absent(outcome)
    if absent:
        print(f"  LEADERS ONLY: no follower side (missing {', '.join(absent['regressors'])}); "
              "every agent of a network on this library must be a leader")


def _follower_absent(outcome: pipeline.Outcome) -> dict | None:
    """layout.json ``follower_absent`` of a published leaders-only library, else None."""
    import json

    if outcome.library != "generated":
        return None
    try:
        doc = json.loads((outcome.folder / "layout.json").read_text())
    except (OSError, ValueError):
        return None
    absent = doc.get("follower_absent") if isinstance(doc, dict) else None
    return absent if isinstance(absent, dict) and absent.get("regressors") else None


def _systems() -> int:
    """List the registered systems; a module that fails to load is marked, not fatal."""
    broken = 0
    for name, spec in systems.scan():
        if isinstance(spec, ElsyncError):
            broken += 1
            print(f"{name:<16} BROKEN: {spec}")
        else:
            print(f"{name:<16} {spec.description}")
    if broken:
        print(f"({broken} broken system module(s); `elsync derive NAME` shows the error)",
              file=sys.stderr)
    return 0


def _terminate(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 ok, 1 checks failed, 2 bad input or a
    failed run)."""
    args = _parser().parse_args(argv)
    if args.command == "systems":
        return _systems()
    pipeline.isolate_from_make()
    if args.command == "check-tree":
        try:
            return _check_tree(args)
        except ElsyncError as err:
            print(f"elsync: error: {err}", file=sys.stderr)
            return 2
    # SIGTERM unwinds like Ctrl-C: the staging folder is removed, the published tree untouched.
    signal.signal(signal.SIGTERM, _terminate)
    t0 = time.perf_counter()
    progress = None if args.quiet else pipeline.Progress()
    try:
        outcome = pipeline.run(
            args.system,
            args.out,
            allow_failed=args.allow_failed_checks,
            force=args.force,
            codegen=not args.no_codegen,
            progress=progress,
            precision=args.precision,
            regroup=args.regroup,
        )
    except ChecksFailedError as err:
        if isinstance(err.outcome, pipeline.Outcome):
            _summary(err.outcome, time.perf_counter() - t0)
            where = err.outcome.folder / "derivation.md"
        else:
            where = args.out / args.system / "derivation.md"
        print(f"elsync: {err}", file=sys.stderr)
        print(f"elsync: the derivation report is in {where}", file=sys.stderr)
        return 1
    except ElsyncError as err:
        print(f"elsync: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # safety net: the pipeline turns OS errors into OutputError
        print(f"elsync: error: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("elsync: interrupted; the published tree is unchanged", file=sys.stderr)
        return 130
    _summary(outcome, time.perf_counter() - t0)
    spec = outcome.derivation.spec if outcome.derivation is not None else None
    if args.regroup and spec is not None and spec.physical is not None:
        pairs = ", ".join(f"{b} = {e}" for b, e in spec.physical.mapping())
        print(f"  regrouped: {len(spec.physical.physical)} parameters -> "
              f"{len(spec.parameters)} base parameters: {pairs}")
    if outcome.failed:
        print(f"  override: required checks failed and were allowed: {', '.join(outcome.failed)}")
    return 0
