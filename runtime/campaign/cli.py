"""``python -m runtime campaign run|status|rerun|report``: Monte Carlo campaigns on Dask.

Exit codes: 0 done; 1 runs failed to be stored or a rerun did not reproduce; 2 bad input (typed
error, no traceback); 130 interrupted (the stored runs are kept; the same command resumes).
"""

from __future__ import annotations

import argparse
import json
import logging
import re
import signal
import sys
import threading
from pathlib import Path

from ..errors import RuntimeElsyncError
from . import spec
from .errors import RerunMismatchError, SchedulerError, StoreError
from .store import default_folder, foreign_rows, read_marker, read_table


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign", metavar="CAMPAIGN",
                   help="a name in campaigns/ or a path to a campaign .toml")
    p.add_argument("--root", type=Path, default=None,
                   help="results root (default out/campaigns); results go to ROOT/<name>/")


def parser() -> argparse.ArgumentParser:
    """The campaign command line."""
    p = argparse.ArgumentParser(prog="python -m runtime campaign", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run (or resume) a campaign",
                       description="Run every run of CAMPAIGN not yet stored in "
                       "out/campaigns/<name>/ on a Dask LocalCluster (127.0.0.1 only, one "
                       "single-threaded worker process per CPU) or on --scheduler; then write the "
                       "report. Interrupt with Ctrl-C at any time; the same command resumes.")
    _common(r)
    r.add_argument("--runs", type=int, default=None,
                   help="number of runs (default: the file's; the first N are the same "
                   "whatever N)")
    r.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (nothing is started locally)")
    r.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: the CPUs available)")
    r.add_argument("--batch", type=int, default=None,
                   help="runs per Dask task (default: about 16 tasks per worker, at most 16 "
                   "runs per task)")
    r.add_argument("--in-process", action="store_true",
                   help="evaluate the runs in this process (no Dask cluster): the same rows and "
                   "estimates as on a cluster, one core")
    r.add_argument("--fresh", action="store_true",
                   help="replace the stored results (only an elsync campaign folder)")
    r.add_argument("--no-report", action="store_true", help="skip the report")
    _trust(r)
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    s = sub.add_parser("status", help="runs stored, failed and passed",
                       description="Print how many runs of CAMPAIGN are stored, their statuses "
                       "and the pass counts (reads the results folder only).")
    _common(s)
    e = sub.add_parser("rerun", help="reproduce one run bit for bit, with figures and NPZ",
                       description="Re-simulate RUN_ID of CAMPAIGN in this process from its "
                       "seed, check that the trajectory hash and metrics equal the stored row, "
                       "and write figures, trajectories.npz, metrics.json, inputs.json and "
                       "scenario.json to out/campaigns/<name>/runs/<RUN_ID>/ (like simulate).")
    _common(e)
    e.add_argument("run_id", type=int, metavar="RUN_ID")
    e.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    _trust(e)
    o = sub.add_parser("report", help="figures, a Markdown, an HTML and a JSON summary",
                       description="Write report.md and its PNGs, report.json (the headline "
                       "numbers) and report.html (self-contained: figures inlined, no external "
                       "asset) into out/campaigns/<name>/, from the stored runs alone.")
    _common(o)
    return p


def _trust(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trust", type=Path, action="append", default=[], metavar="DIR",
                   help="trust DIR as code: the base scenario may then name it as its system "
                   "(repeatable; also ELSYNC_TRUSTED_SYSTEMS; the workers inherit it)")


def _folder(camp: spec.Campaign, root: Path | None) -> Path:
    return default_folder(camp, root)


def _run(args: argparse.Namespace) -> int:
    from .execute import execute, library_id, local_cluster
    from .report import write_report
    from .store import Store

    if (args.batch is not None and args.batch < 1) or (args.workers is not None and
                                                          args.workers < 1):
        raise spec.CampaignError("arguments", "--batch/--workers", "must be >= 1")
    from .execute import default_workers

    most = 4 * default_workers()  # single-threaded workers: more than this only oversubscribes
    if args.workers is not None and args.workers > most:
        raise spec.CampaignError("arguments", "--workers", f"at most {most} on this machine "
                                 f"(4 per CPU), got {args.workers}")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
        if args.in_process:
            raise spec.CampaignError("arguments", "--in-process", "not with --scheduler")
    camp = spec.load(args.campaign, args.runs)
    if camp.rare is not None:
        return _run_rare(args, camp)
    folder = _folder(camp, args.root)
    store = Store(folder, camp, fresh=args.fresh, library=library_id(camp))
    from distributed import Client

    cluster, client, out = None, None, None
    try:
        from .execute import Outcome, stop_met

        if not set(range(camp.runs)) - store.done_ids():
            out = Outcome(0, 0, [], 0.0, False)  # nothing to run: no cluster
        elif camp.stop is not None and stop_met(camp, store):
            out = Outcome(0, 0, [], 0.0, False, stopped=True)  # the [stop] rule holds already
        elif args.in_process:
            from .execute import execute_local

            print(f"{camp.name}: {camp.runs} runs, {store.count} already stored -> "
                  f"{folder}/ (in this process)", file=sys.stderr)
            out = execute_local(camp, store, batch=args.batch, progress=not args.quiet)
        elif args.scheduler:
            try:
                client = Client(args.scheduler, timeout="30s")
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise SchedulerError(args.scheduler, f"cannot connect: {exc}") from None
        else:
            cluster = local_cluster(args.workers)
            client = Client(cluster)
        if out is None:
            assert client is not None
            with client:
                print(f"{camp.name}: {camp.runs} runs, {store.count} already stored -> "
                      f"{folder}/", file=sys.stderr)
                print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
                out = execute(camp, client, store, batch=args.batch, progress=not args.quiet)
        df = store.compact()
    except OSError as exc:
        raise StoreError(str(folder), f"{exc}") from exc
    finally:
        store.close()
        if cluster is not None:
            cluster.close()
    done = df[df["run_id"] < camp.runs]
    print(f"{camp.name}: {len(done)}/{camp.runs} runs stored ({out.stored} now, "
          f"{(done['status'] != 'ok').sum()} failed) in {out.wall_s:.1f} s", file=sys.stderr)
    if out.stopped and camp.stop is not None:
        from .report import wilson

        k, m = store.headline()
        lo, hi = wilson(k, m)
        print(f"stopped: P({camp.stop[1]}) = {k}/{m} = {k / m:.3f}, 95 % interval "
              f"[{lo:.3f}, {hi:.3f}] is at most {camp.stop[0]:g} wide ([stop] width)")
    if out.interrupted:
        print("interrupted: stored runs are kept; run the same command to resume",
              file=sys.stderr)
        return 130
    if not args.no_report and len(done):
        print(f"report: {write_report(camp, folder, done)}", file=sys.stderr)
    if out.lost:
        print(f"{len(out.lost)} runs could not be run (lost tasks): {out.lost[:10]}...; run the "
              "same command to retry them", file=sys.stderr)
        return 1
    return 0


def _connect(args: argparse.Namespace):
    """(cluster or None, client): --scheduler's, or a new local cluster's."""
    from distributed import Client

    from .execute import local_cluster

    if args.scheduler:
        try:
            return None, Client(args.scheduler, timeout="30s")
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise SchedulerError(args.scheduler, f"cannot connect: {exc}") from None
    cluster = local_cluster(args.workers)
    return cluster, Client(cluster)


def _run_rare(args: argparse.Namespace, camp: spec.Campaign) -> int:
    """``campaign run`` of a rare-event campaign: subset simulation, each step's points on the
    cluster (or in this process); a campaign whose runs are all stored is replayed, no cluster."""
    from .execute import Outcome, execute_rare, library_id
    from .rare import replay
    from .report import write_report
    from .store import Store

    rare = camp.rare
    assert rare is not None
    folder = _folder(camp, args.root)
    store = Store(folder, camp, fresh=args.fresh, library=library_id(camp))
    cluster, client, est = None, None, None
    out = Outcome(0, 0, [], 0.0, False)
    try:
        try:
            est = replay(camp, read_table(folder), str(folder)) if store.count else None
        except StoreError:
            est = None  # runs are missing: run them
        if est is None:
            print(f"{camp.name}: subset simulation of P(m.{rare.metric} > "
                  f"{rare.threshold:g}), {store.count} runs already stored -> "
                  f"{folder}/{' (in this process)' if args.in_process else ''}",
                  file=sys.stderr)
            if not args.in_process:
                cluster, client = _connect(args)
                print(f"Dask dashboard: {client.dashboard_link}", file=sys.stderr)
            out, est = execute_rare(camp, client, store, batch=args.batch,
                                    progress=not args.quiet)
        df = store.compact()
    except OSError as exc:
        raise StoreError(str(folder), f"{exc}") from exc
    finally:
        store.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    print(f"{camp.name}: {len(df)} runs stored ({out.stored} now, "
          f"{(df['status'] != 'ok').sum()} failed) in {out.wall_s:.1f} s", file=sys.stderr)
    if out.interrupted:
        print("interrupted: stored runs are kept; run the same command to resume",
              file=sys.stderr)
        return 130
    if est is None:
        print(f"{len(out.lost)} runs could not be run (lost tasks): {out.lost[:10]}; run the "
              "same command to retry them", file=sys.stderr)
        return 1
    print(rare_line(est))
    if not args.no_report:
        print(f"report: {write_report(camp, folder, df)}", file=sys.stderr)
    return 0


def rare_line(est) -> str:
    """One line: P, its CoV, runs, levels (or p0^max_levels when no level reached it)."""
    r = est.rare
    what = f"P(m.{r.metric} > {r.threshold:g})"
    if est.estimate is None:
        lv = ", ".join(f"{x:.4g}" for x in est.levels)
        return (f"{what}: not reached in {r.max_levels} levels ({est.runs} runs; metric levels "
                f"{lv}): below about {est.bound:.1e} if the chains explored the space")
    e = est.estimate
    lv = ", ".join(f"{x:.4g}" for x in est.levels)
    return (f"{what} = {e.p:.4g}, CoV {e.cov:.3f}, {est.runs} runs, {e.levels} levels "
            f"(metric levels {lv})")


# A scheduler the user runs: tcp:// or tls:// (TLS keys from the user's Dask configuration,
# distributed.comm.tls.*), a host name or address and a port. Non-loopback addresses are used
# only when given here; securing them is the user's (docs/campaigns.md).
_SCHEDULER = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]{0,252}))"
                        r":(\d{1,5})$")


def check_scheduler(address: str) -> str:
    """``address`` if it is a ``tcp://HOST:PORT`` or ``tls://HOST:PORT`` address, else
    :class:`SchedulerError`."""
    m = _SCHEDULER.match(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise SchedulerError(address, "expected tcp://HOST:PORT or tls://HOST:PORT (a running "
                             "Dask scheduler; tls:// takes its keys from the Dask configuration)")
    return address


def _status(args: argparse.Namespace) -> int:
    camp = spec.load(args.campaign, read_only=True)  # nothing compiled or loaded
    folder = _folder(camp, args.root)
    mark = read_marker(folder)
    if mark is None:
        print(f"{camp.name}: no results in {folder}/")
        return 0
    df = read_table(folder)
    foreign = foreign_rows(df, mark["digest"])
    if foreign:
        raise StoreError(str(folder), f"{foreign} of its {len(df)} rows were stored by another "
                         "version of the campaign than its marker's: not summarised; run the "
                         "campaign with --fresh")
    stale = " (stored with another version of the campaign)" if mark["digest"] != camp.digest() \
        else ""
    print(f"{camp.name}: {len(df)} runs stored of {mark.get('runs')} requested{stale}")
    for st, k in df["status"].value_counts().items():
        print(f"  status {st}: {k}")
    for c in [c for c in df.columns if c.startswith("pass")]:
        print(f"  {c}: {int(df[c].astype(bool).sum())}/{len(df)}")
    if camp.rare is not None and not stale:
        from .rare import replay

        try:
            print(f"  {rare_line(replay(camp, df, str(folder)))}")
        except StoreError as exc:
            print(f"  subset simulation not finished: {exc}")
    return 0


def _rerun(args: argparse.Namespace) -> int:
    from .. import output
    from .evaluate import run

    camp = spec.load(args.campaign)
    folder = _folder(camp, args.root)
    mark = read_marker(folder)
    if mark is None or mark["digest"] != camp.digest():
        raise StoreError(str(folder), "no stored results of this campaign version")
    df = read_table(folder)
    stored = df[df["run_id"] == args.run_id]
    if stored.empty:
        raise StoreError(str(folder), f"run {args.run_id} is not stored")
    old = stored.iloc[0].to_dict()
    if camp.rare is not None:  # its inputs are the stored draws U, not the run id's
        from .rare import dimension, realize_u, stored_u

        realized = realize_u(camp, stored_u(old, dimension(camp)), args.run_id)
    else:
        from .dispersion import realize

        realized = realize(camp, args.run_id)
    row, res = run(camp, args.run_id, realized)
    if int(old["seed"]) != row["seed"]:
        raise RerunMismatchError(args.run_id, "seed differs")
    if old["status"] != row["status"]:
        raise RerunMismatchError(args.run_id, f"status {row['status']} != {old['status']}")
    if row["status"] == "ok" and old["traj_xxh64"] != row["traj_xxh64"]:
        raise RerunMismatchError(args.run_id, "trajectory hash differs")
    out = folder / "runs" / str(args.run_id)
    raw, inputs, seed = realized
    if res is not None:
        output.write(res, out, figures=not args.no_figures)
    else:
        out.mkdir(parents=True, exist_ok=True)
    (out / "inputs.json").write_text(json.dumps({"run_id": args.run_id, "seed": seed,
                                                 "status": row["status"], "error": row["error"],
                                                 "inputs": inputs}, indent=2) + "\n")
    (out / "scenario.json").write_text(json.dumps(raw, indent=2) + "\n")
    what = f"trajectory xxh64 {row.get('traj_xxh64', '-')}" if res is not None else \
        f"status {row['status']}: {row['error']}"
    print(f"run {args.run_id} reproduced bit for bit ({what}) -> {out}/")
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    camp = spec.load(args.campaign, read_only=True)  # nothing compiled or loaded
    folder = _folder(camp, args.root)
    if read_marker(folder) is None:
        raise StoreError(str(folder), "no stored results; run the campaign first")
    df = read_table(folder)
    if df.empty:
        raise StoreError(str(folder), "no stored runs")
    path = write_report(camp, folder, df)
    if camp.rare is not None:
        from .rare import replay

        try:
            print(rare_line(replay(camp, df, str(folder))))
        except StoreError as exc:  # an interrupted campaign: the estimate needs more runs
            print(f"P(m.{camp.rare.metric} > {camp.rare.threshold:g}): not available: {exc}")
    print(f"report: {path} (and report.html, report.json)")
    return 0


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # SIGTERM (a job manager, `kill`) stops as cleanly as Ctrl-C


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parser().parse_args(argv)
    from ..system import trust

    for folder in getattr(args, "trust", []):
        trust(folder)
    if args.cmd == "run" and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    try:
        return {"run": _run, "status": _status, "rerun": _rerun, "report": _report}[args.cmd](
            args)
    except RerunMismatchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except RuntimeElsyncError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
