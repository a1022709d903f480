"""Command line: ``elsync derive SYSTEM``, ``elsync systems`` (also ``python -m derive``)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__, pipeline, systems
from .errors import ChecksFailedError, ElsyncError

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
        epilog="exit status: 0 success, 1 required checks failed (report written), 2 bad input. "
        "Example: elsync derive pendulum --out /tmp/gen",
    )
    d.add_argument(
        "system", nargs="?", default="spacecraft", help="system name (default: spacecraft)"
    )
    d.add_argument(
        "--out", type=Path, default=Path("generated"), help="output root (default: generated)"
    )
    d.add_argument(
        "--allow-failed-checks",
        action="store_true",
        help="write outputs even when required checks fail (recorded in the manifest)",
    )
    d.add_argument("--force", action="store_true", help="ignore the input-hash cache")
    d.add_argument("--no-codegen", action="store_true", help="stop after the derivation report")
    d.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    sub.add_parser("systems", help="list the known systems")
    return p


def _summary(outcome: pipeline.Outcome, seconds: float) -> None:
    if outcome.cached:
        print(f"{outcome.system}: up to date ({outcome.folder}), {seconds:.2f} s")
        return
    der = outcome.derivation
    assert der is not None
    print(f"{outcome.system}: derived and checked in {seconds:.2f} s -> {outcome.folder}")
    for name, check in der.checks.items():
        print(f"  {MARK[check.holds]} {name:<28} {check.seconds:6.2f} s  {check.note}")
    for name, reg in der.regressors.items():
        size = f"{len(reg.theta)} parameters, {reg.m} rows" if reg.phi is not None else "-"
        print(f"  regressor {name:<8} {'exists' if reg.exists else 'absent'}  {size}")
    if outcome.selftest:
        f = outcome.selftest
        keys = ("kernels", "golden_vectors", "max_ulp", "float_max_rel", "exported", "seconds")
        figures = ", ".join(
            f"{k}={f[k]:.2g}" if isinstance(f.get(k), float) else f"{k}={f.get(k)}"
            for k in keys
            if k in f
        )
        print(
            f"  C library: generated, compiled (strict, double + float) and self-tested: {figures}"
        )
    else:
        print("  C library: not generated")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code (0 ok, 1 checks failed, 2 bad input)."""
    args = _parser().parse_args(argv)
    if args.command == "systems":
        for name in systems.names():
            print(f"{name:<16} {systems.load(name).description}")
        return 0
    t0 = time.perf_counter()
    progress = None if args.quiet or not sys.stderr.isatty() else pipeline.say
    try:
        outcome = pipeline.run(
            args.system,
            args.out,
            allow_failed=args.allow_failed_checks,
            force=args.force,
            codegen=not args.no_codegen,
            progress=progress,
        )
    except ChecksFailedError as err:
        print(f"elsync: {err}", file=sys.stderr)
        print(
            f"elsync: the derivation report was written to {args.out / args.system}/derivation.md",
            file=sys.stderr,
        )
        return 1
    except ElsyncError as err:
        print(f"elsync: error: {err}", file=sys.stderr)
        return 2
    _summary(outcome, time.perf_counter() - t0)
    if outcome.failed:
        print(f"  override: required checks failed and were allowed: {', '.join(outcome.failed)}")
    return 0
