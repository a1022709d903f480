"""``python -m runtime``: simulate a scenario, list scenarios."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from . import publish, scenario
from .errors import OutputError, RuntimeElsyncError
from .output import write
from .simulate import simulate

OUT_ROOT = Path("out")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m runtime",
                                description="elsync runtime: simulate leader-follower networks")
    sub = p.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("simulate", help="run a scenario and write out/<scenario>/",
                       description="Run SCENARIO (a name in scenarios/ or a .toml path) and write "
                       "states.png, inputs_leaders.png, inputs_followers.png, errors.png, "
                       "trajectories.npz and metrics.json.")
    s.add_argument("scenario", metavar="SCENARIO")
    s.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    s.add_argument("--out", type=Path, default=None,
                   help="output folder (default out/SCENARIO); must be new, empty or a folder "
                   "elsync wrote (it is replaced whole)")
    s.add_argument("--generated", type=Path, default=None, metavar="DIR",
                   help="generated system folder (holding layout.json) instead of the "
                   "scenario's system")
    s.add_argument("--trust", type=Path, action="append", default=[], metavar="DIR",
                   help="trust DIR as code: a scenario may then name it as its system "
                   "(repeatable; also ELSYNC_TRUSTED_SYSTEMS)")
    s.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    s.add_argument("--stream", action="store_true",
                   help="write the run in chunks to OUT/trajectories.zarr (memory bounded by "
                        "[output] buffer_mb; estimates every [output] estimates_every samples; "
                        "read it with elsync.runtime.stream.open_run); no figures")
    s.add_argument("-v", "--verbose", action="store_true", help="log every chunk")
    sub.add_parser("scenarios", help="list the shipped scenarios")
    n = sub.add_parser("scenario", help="scenario tools: `scenario new SYSTEM` writes a scenario "
                       "to start from")
    n.add_argument("action", choices=["new"])
    n.add_argument("system", help="a system name (generated/SYSTEM) or a library folder")
    n.add_argument("--out", type=Path, default=None, help="file (default <system>_network.toml)")
    n.add_argument("--leaders", type=int, default=2)
    n.add_argument("--followers", type=int, default=2)
    n.add_argument("--force", action="store_true", help="replace an existing --out file")
    sub.add_parser("campaign", help="Monte Carlo campaigns: run|status|rerun|report (see "
                   "`python -m runtime campaign --help`)", add_help=False)
    return p


def _scenario_new(args: argparse.Namespace) -> int:
    from . import template
    from .errors import ScenarioError
    from .system import load_system, resolve

    try:
        if args.leaders < 1 or not 0 <= args.followers <= args.leaders:
            raise ScenarioError("arguments", "--leaders/--followers",
                                         "need leaders >= 1 and 0 <= followers <= leaders")
        sysi = load_system(resolve(args.system, None, None))
        out = args.out or Path(f"{sysi.name}_network.toml")
        template.write(sysi, out, args.leaders, args.followers, args.force)
    except RuntimeElsyncError as exc:
        print(f"elsync: error: {exc}", file=sys.stderr)
        return 2
    print(f"{out}: a scenario of {sysi.name}; run it with `elsync simulate {out}`")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on a scenario/runtime error)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["campaign"]:
        from .campaign.cli import main as campaign_main

        return campaign_main(argv[1:])
    args = _parser().parse_args(argv)
    if args.cmd == "scenarios":
        for name in scenario.known():
            print(name)
        return 0
    if args.cmd == "scenario":
        return _scenario_new(args)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(name)s: %(message)s")
    from .system import trust

    for folder in args.trust:
        trust(folder)
    try:
        sc = scenario.load(args.scenario, generated=args.generated)
        root = None if args.out else OUT_ROOT
        out = publish.check_target(args.out or publish.inside(OUT_ROOT / sc.name, OUT_ROOT))
        try:
            with publish.locked(out):
                publish.recover(out)
        except OSError as exc:
            raise publish.os_error(out, exc) from None
        if args.stream:
            from .stream import stream

            summary = stream(sc, out, progress=not args.quiet and sys.stderr.isatty(),
                             root=root)
            if not args.quiet:
                st = summary["stats"]
                print(f"{sc.name}: {summary['samples']} samples streamed in blocks of "
                      f"{summary['block_samples']}; {st['accepted']} steps ({st['rejected']} "
                      f"rejected), {summary['wall_s']:.3f} s wall -> {out}/")
            return 0
        res = simulate(sc, quiet=args.quiet)
        m = write(res, out, figures=not args.no_figures, root=root)
    except RuntimeElsyncError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {OutputError(exc.filename or '?', exc.strerror or str(exc))}",
              file=sys.stderr)
        return 2
    except MemoryError:
        print("error: out of memory (raise output.dt or shorten t_final)", file=sys.stderr)
        return 2
    if not args.quiet:
        print(f"{sc.name}: structure {sc.structure}; {res.integrator}; "
              f"{res.stats['accepted']} steps "
              f"({res.stats['rejected']} rejected), {res.wall_s:.3f} s wall -> {out}/")
        for aid, a in m["agents"].items():
            print(f"  agent {aid} ({a['role']}): max|tau_c| {a['max_abs_tau_c']:.4g}, "
                  f"max|tau| {a['max_abs_tau']:.4g}, max|u| {a['max_abs_plant_input']:.4g}, "
                  f"sat {a['saturated_fraction']:.3f}, final err {a['final_error']:.3g}, "
                  f"to ref {a['final_error_to_reference']:.3g}")
    return 0
