"""``python -m derive.codegen SYSTEM [--out generated] [--allow-failed-checks] [--selftest]``.

Interim driver until the pipeline calls :func:`derive.codegen.generate`: derives SYSTEM and writes
its C library into ``<out>/<SYSTEM>/`` (replacing only the files code generation owns).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .. import systems
from ..derivation import derive
from ..errors import ElsyncError
from . import emit_library, selftest


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m derive.codegen")
    ap.add_argument("system")
    ap.add_argument("--out", default="generated", type=Path)
    ap.add_argument("--allow-failed-checks", action="store_true")
    ap.add_argument("--selftest", action="store_true")
    args = ap.parse_args(argv)
    try:
        der = derive(systems.load(args.system))
        override = der.failed() if args.allow_failed_checks else []
        folder = args.out / args.system
        lib = emit_library(der, folder, override)
        print(f"wrote {len(lib.files)} files into {folder}")
        if args.selftest:
            figures = selftest(folder, lib.kernels)
            figures.pop("example", None)
            print(json.dumps(figures, indent=2, sort_keys=True))
    except ElsyncError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
