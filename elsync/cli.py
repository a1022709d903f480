"""The one command line: ``elsync derive | systems | check-tree | simulate | scenarios |
campaign | fsw``, ``--help`` on each. ``python -m derive`` and ``python -m runtime`` (in a checkout)
are aliases of it.
"""

from __future__ import annotations

import sys

DERIVE = ("derive", "systems", "check-tree")
RUNTIME = ("simulate", "scenarios", "scenario", "campaign")
USAGE = """usage: elsync COMMAND [ARGS]

Derive, prove and generate code for distributed adaptive synchronization of uncertain
Euler-Lagrange systems, and simulate networks on that code.

commands:
  derive SYSTEM       derive, prove, generate and self-test the C library of SYSTEM
  systems             list the known systems
  check-tree TREE...  regenerate elsync trees and say why each differing file differs
  simulate SCENARIO   run a scenario on the generated C (figures, metrics.json)
  scenarios           list the shipped scenarios
  scenario new SYSTEM write a scenario of SYSTEM to start from (every key listed)
  campaign ...        Monte Carlo campaigns: run | status | rerun | report
  check ROBOT         M, C qd, g of a URDF, or of a system declaring URDF, against Pinocchio
  fsw SYSTEM          flight-software glue: --target baremetal | cfs-eci | fprime (docs/flight.md)

`elsync COMMAND --help` describes each command. See README.md.
"""


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status of the command (a closed pipe, as in
    ``elsync systems | head``, ends it quietly)."""
    try:
        return _main(argv)
    except BrokenPipeError:
        sys.stderr.close()  # nothing more can be said, and Python would complain at exit
        return 0


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0 if argv else 2
    if argv[0] == "--version":
        from .derive.version import __version__

        print(f"elsync {__version__}")
        return 0
    if argv[0] in DERIVE:
        from .derive.cli import main as derive_main

        return derive_main(argv)
    if argv[0] == "check":
        from .check_cli import main as check_main

        return check_main(argv[1:])
    if argv[0] == "fsw":
        from .fsw_cli import main as fsw_main

        return fsw_main(argv[1:])
    if argv[0] in RUNTIME:
        from .runtime.cli import main as runtime_main

        return runtime_main(argv)
    print(f"elsync: unknown command {argv[0]!r}\n\n{USAGE}", end="", file=sys.stderr)
    return 2
