"""Bounded C fuzz of a generated library under ASan/UBSan (tests/c/fuzz_entry_points.c).

    python embedded/tools/fuzz_c.py [--system spacecraft] [--calls N] [--seed S] [--folder DIR]

Builds the fuzzer against ``generated/<system>`` (or ``--folder``), double and float, runs N calls
per entry point and prints the per-entry counts (calls, OK, refused) and the failures. Exit
status 1 when an invariant failed (see the C file), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from elsync.derive import precision as P
from elsync.derive.codegen import toolchain

ROOT = Path(__file__).resolve().parent.parent.parent
SOURCE = ROOT / "tests" / "c" / "fuzz_entry_points.c"
FLAGS = [*toolchain.STRICT, "-g", "-O1",
         "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def run(folder: Path, system: str, single: bool, calls: int, seed: int = 1) -> dict:
    """Build and run the fuzzer; returns {"entries": {name: (calls, ok, refused)},
    "failures": int, "log": str}."""
    S = system.upper()
    kern = folder / P.kernels_file(system, "float" if single else "double")
    cc = toolchain.cc()
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "fuzz"
        cmd = [cc, *FLAGS, *P.defines(system, "float" if single else "double"), f"-DSYS={system}",
               f"-DSYSU={S}", "-I", str(folder), str(SOURCE), str(folder / f"{system}.c"),
               str(kern), "-lm", "-o", str(exe)]
        build = subprocess.run(cmd, capture_output=True, text=True)
        if build.returncode != 0:
            raise RuntimeError(f"fuzzer build failed:\n{build.stderr}")
        env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "halt_on_error=1"}
        proc = subprocess.run([str(exe), str(calls), str(seed)], capture_output=True, text=True,
                              env=env)
    entries = {m.group(1): (int(m.group(2)), int(m.group(3)), int(m.group(4))) for m in
               re.finditer(r"^fuzz (\w+) calls (\d+) ok (\d+) refused (\d+)$", proc.stdout, re.M)}
    m = re.search(r"^failures (\d+)$", proc.stdout, re.M)
    failures = int(m.group(1)) if m else -1  # -1: crashed (sanitizer report in the log)
    return {"entries": entries, "failures": failures if proc.returncode == 0 or m else -1,
            "log": proc.stdout[-4000:] + proc.stderr[-4000:]}


def main(argv: list[str] | None = None) -> int:
    """Command line: fuzz one system's library, double and float."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--system", default="spacecraft")
    ap.add_argument("--folder", type=Path, default=None)
    ap.add_argument("--calls", type=int, default=200_000, help="calls per entry point")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    folder = args.folder or ROOT / "generated" / args.system
    if not (folder / f"{args.system}.h").is_file() or args.calls <= 0:
        print(f"error: no generated library {args.system} in {folder} (or --calls <= 0)",
              file=sys.stderr)
        return 2
    bad = 0
    for single in (False, True):
        res = run(folder, args.system, single, args.calls, args.seed)
        prec = "float" if single else "double"
        for name, (n, ok, refused) in res["entries"].items():
            print(f"{prec:6s} {name:24s} calls {n:9d}  OK {ok:9d}  refused {refused:9d}")
        print(f"{prec:6s} failures {res['failures']}")
        if res["failures"] != 0:
            print(res["log"])
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
