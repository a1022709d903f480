"""``elsync fsw SYSTEM --target T [--out DIR]``: write the flight-software glue of a generated
library (``elsync.derive.fsw``) into ``DIR/<system>_<target>/``, whole or not at all, replacing
only a folder elsync wrote."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .derive.errors import ElsyncError
from .derive.fsw import generate, interface, registry


def _parser() -> argparse.ArgumentParser:
    targets = registry()
    p = argparse.ArgumentParser(
        prog="elsync fsw", description="Write the flight-software glue of a generated library: "
        "the framework-neutral core and the wrapper of one target. " + "; ".join(
            f"{k}: {m.DESCRIPTION}" for k, m in targets.items()) + ".",
        epilog="exit status: 0 written, 2 bad input. Example: elsync fsw spacecraft --target "
        "cfs-eci --out out/fsw")
    p.add_argument("system", help="a system name (generated/SYSTEM) or a library folder")
    p.add_argument("--target", required=True, choices=sorted(targets))
    p.add_argument("--out", type=Path, default=Path("out") / "fsw",
                   help="parent folder (default out/fsw)")
    p.add_argument("--generated", type=Path, default=None,
                   help="the folder holding generated/<system> (default: the checkout's)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .runtime import publish
    from .runtime.build import generated_dir

    try:
        folder = Path(args.system)
        if not (folder / "layout.json").is_file():
            folder = generated_dir(args.system, args.generated)
        files = generate(folder, args.target)
        system = interface(folder).system
        target = args.out / f"{system}_{args.target.replace('-', '_')}"
        target.parent.mkdir(parents=True, exist_ok=True)
        publish.check_target(target)
        with publish.locked(target):
            publish.recover(target)
            tmp = publish.new_tree(target, "fsw")
            for name, text in files.items():
                (tmp / name).write_text(text)
            publish.swap_in(tmp, target)
    except ElsyncError as err:
        print(f"elsync fsw: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"elsync fsw: error: {err.filename or ''}: {err.strerror or err}", file=sys.stderr)
        return 2
    print(f"{target}: {', '.join(files)}")
    return 0
