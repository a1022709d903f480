"""The closed loop on the target (issue 22): processor-in-the-loop at the scenario's control rate.

    python embedded/tools/pil_loop.py sil SCENARIO [--precision float|double] [--rate HZ] ...
    python embedded/tools/pil_loop.py pil SCENARIO [--board NAME] [--precision ...] [--icount]

``pil`` cross-builds ``runtime/csrc/flight_ctl.c`` with the generated library and
``embedded/flight/flight_target.c`` for the board (``embedded/boards/<board>.toml``), starts it
on QEMU and exchanges one measurement/response frame per control period with it through two
FIFOs (ARM semihosting file I/O), in lockstep; the host half (reference, plants, node 0) is
``elsync.runtime.flight``, the same as SIL's. It also runs SIL and compares: the digest of every
frame and plant state must be equal bit for bit. Writes ``out/target/flight/<run>.json`` and
prints a summary; exit 1 when the digests differ, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import boards as B  # noqa: E402

from elsync.derive.codegen import toolchain  # noqa: E402
from elsync.derive.precision import kernels_file  # noqa: E402
from elsync.runtime import flight, metrics  # noqa: E402
from elsync.runtime.build import executive_files, flight_defines, require_build  # noqa: E402
from elsync.runtime.errors import FlightError, RuntimeElsyncError  # noqa: E402
from elsync.runtime.scenario import Scenario, load  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
EMB = ROOT / "embedded"
CSRC = ROOT / "runtime" / "csrc"
TIMEOUT = 60.0  # s without an answer from the board: it is taken as dead


def target_elf(sc: Scenario, board: B.Board, precision: str, build: Path,
               probe: bool = False, executive: bool = False) -> Path:
    """Cross-build the flight controller of ``sc``'s system for ``board`` in ``precision``
    (``probe``: with the board's cost probe around each step; ``executive``: every agent
    through the generated bare-metal executive, paced by the board's rate timer)."""
    if precision not in board.precisions:
        raise FlightError("precision", f"board {board.name} builds {list(board.precisions)}, "
                          f"not {precision!r}")
    system, gen = sc.system.name, sc.system.folder
    require_build(system, gen, precision, f"the target build for {board.name}")
    kern = gen / kernels_file(system, precision)
    extra_src: list[Path] = []
    build.mkdir(parents=True, exist_ok=True)
    if executive:
        if board.timer is None:
            raise FlightError("board", f"{board.name} has no rate timer for the executive")
        for name, data in executive_files(gen).items():
            (build / name).write_bytes(data)
        extra_src = [build / f"{system}_fsw.c", build / f"{system}_exec.c", board.timer]
    flags = [*board.cflags, *toolchain.OPT, *toolchain.STRICT, "-ffunction-sections",
             "-fdata-sections", *flight_defines(system, precision, executive),
             *(["-DFLIGHT_PROBE"] if probe else []),
             *(["-DFLIGHT_TIMER", f"-DFLIGHT_TIMER_HZ={int(board.timer_hz)}u"]
               if executive else [])]
    inc = ["-I", str(build), "-I", str(gen), "-I", str(CSRC), "-I", str(EMB)]
    objs = []
    for src in (gen / f"{system}.c", kern, CSRC / "flight_ctl.c",
                EMB / "flight" / "flight_target.c", board.semihost,
                *([board.probe, EMB / "flight" / "probe_stats.c"] if probe else []),
                *extra_src):
        obj = build / f"{src.stem}.o"
        extra = ["-Wno-unused-parameter"] if "_kernels" in src.name else []
        _run([board.cc, *flags, *extra, *inc, "-c", str(src), "-o", str(obj)])
        objs.append(str(obj))
    lib = objs[:2]  # the generated library: wrapper and kernels
    size = subprocess.run([board.tool_prefix + "size", *lib], capture_output=True, text=True)
    if size.returncode == 0:
        rows = [ln.split() for ln in size.stdout.splitlines()[1:]]
        (build / "library_size.json").write_text(json.dumps(
            {k: sum(int(r[i]) for r in rows) for i, k in enumerate(("text", "data", "bss"))}))
    elf = build / f"flight_{system}_{board.name}_{precision}.elf"
    _run([board.cc, *board.cflags, *board.ldflags, "-T", str(board.linker_script),
          "-Wl,--gc-sections", str(board.startup), *objs, "-lm", "-o", str(elf)])
    return elf


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise FlightError("build", " ".join(cmd) + "\n" + proc.stderr.strip()[-3000:])


class OnBoard:
    """A :class:`elsync.runtime.flight.Controller` on QEMU: frames through two FIFOs that the
    board opens by semihosting (``flight_down.fifo`` it reads, ``flight_up.fifo`` it writes)."""

    def __init__(self, board: B.Board, elf: Path, precision: str,
                 icount: int | None = None, sleep_off: bool = False) -> None:
        self.dtype = np.float32 if precision == "float" else np.float64
        self.name = f"pil-{board.name}-{precision}" + ("" if icount is None else
                                                        f"-icount{icount}")
        self._dir = Path(tempfile.mkdtemp(prefix="elsync-pil-"))
        down, up = self._dir / "flight_down.fifo", self._dir / "flight_up.fifo"
        os.mkfifo(down, 0o600)
        os.mkfifo(up, 0o600)
        # O_RDWR: neither open blocks; the board sees end of file on "down" when we close it.
        self._down = os.open(down, os.O_RDWR)
        self._up = os.open(up, os.O_RDWR)
        cmd = [*board.qemu, "-display", "none", "-monitor", "none", "-serial", "none",
               "-semihosting-config", "enable=on,target=native",
               *([] if icount is None else
                 ["-icount", f"shift={icount}" + (",sleep=off" if sleep_off else "")]),
               "-kernel", str(elf)]
        self._log = open(self._dir / "qemu.log", "w+b")  # noqa: SIM115 - closed in close()
        self._proc = subprocess.Popen(cmd, cwd=self._dir, stdout=self._log,
                                      stderr=subprocess.STDOUT)
        self.exit_status: int | None = None
        self.log = ""

    def _read(self, count: int) -> np.ndarray:
        want = count * np.dtype(self.dtype).itemsize
        buf = bytearray()
        while len(buf) < want:
            ready, _, _ = select.select([self._up], [], [], TIMEOUT)
            if not ready:
                raise FlightError("board", f"no answer for {TIMEOUT:.0f} s ({self._tail()})")
            chunk = os.read(self._up, want - len(buf))
            if not chunk:
                raise FlightError("board", f"the board closed its end ({self._tail()})")
            buf += chunk
        return np.frombuffer(bytes(buf), self.dtype).copy()

    def _write(self, a: np.ndarray) -> None:
        data = np.ascontiguousarray(a, self.dtype).tobytes()
        while data:
            if self._proc.poll() is not None:
                raise FlightError("board", f"QEMU exited with {self._proc.returncode} "
                                  f"({self._tail()})")
            n = os.write(self._down, data)
            data = data[n:]

    def _tail(self) -> str:
        self._log.flush()
        self._log.seek(0)
        text = self._log.read().decode(errors="replace").strip()
        return text[-400:] or "QEMU printed nothing"

    def _tail_all(self) -> str:
        self._log.flush()
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def hello(self) -> np.ndarray:
        return self._read(flight.HELLO)

    def configure(self, cfg: np.ndarray) -> None:
        self._write(np.array([cfg[0], len(cfg)], self.dtype))
        self._write(cfg)

    def period(self, meas: np.ndarray, n_out: int) -> np.ndarray:
        self._write(meas)
        return self._read(n_out)

    def close(self) -> None:
        if self._down >= 0:
            os.close(self._down)
            self._down = -1
            try:
                self.exit_status = self._proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self.exit_status = self._proc.wait()
            os.close(self._up)
            self.log = self._tail_all()
            self._log.close()
            shutil.rmtree(self._dir, ignore_errors=True)


def probe_costs(log: str) -> dict:
    """Guest instructions per step, per agent position, from the probe lines of a board's log:
    ticks minus the probe's own cost, over the ticks per instruction of the calibration loop
    (two instructions per iteration)."""
    calib = next((ln.split() for ln in log.splitlines() if ln.startswith("probe calib")), None)
    if calib is None:
        raise FlightError("probe", "the board printed no calibration line")
    c1, c2, over = int(calib[3]), int(calib[5]), int(calib[7])
    per_instr = (c2 - c1) / 20000.0
    if not per_instr > 0:
        raise FlightError("probe", f"calibration gave {c1}, {c2} ticks: is -icount on?")
    out = {"ticks_per_instruction": per_instr, "agents": {}}
    for ln in log.splitlines():
        w = ln.split()
        if w[:2] == ["probe", "agent"]:
            calls = int(w[5])

            def instr(ticks: float) -> int:
                return int(round((ticks - over) / per_instr))
            out["agents"][int(w[2])] = {
                "role": w[3], "calls": calls, "first": instr(int(w[7])),
                "min": instr(int(w[9])), "max": instr(int(w[11])),
                "mean": instr(int(w[13]) / calls) if calls else 0}
    return out


def timer_report(log: str) -> dict:
    """Timer ticks and overruns of an executive run, from the board's log."""
    line = next((ln.split() for ln in log.splitlines() if ln.startswith("timer ticks")), None)
    if line is None:
        raise FlightError("timer", "the board printed no timer line")
    return {"ticks": int(line[2]), "overruns": int(line[4])}


def _summary(run: flight.FlightRun) -> dict:
    m = metrics.metrics(run.result)
    return {"controller": run.controller, "precision": run.precision, "rate_hz": run.rate_hz,
            "substeps": run.substeps, "guard": run.guard, "periods": run.periods,
            "digest": run.digest, "wall_s": round(run.wall_s, 3),
            "refusals": {str(a): {str(s): c for s, c in d.items()}
                         for a, d in run.refusals.items()},
            "dt_max_min": run.dt_max if np.isfinite(run.dt_max) else None,
            "agents": {a: {k: v[k] for k in ("max_abs_tau_c", "rms_error_window",
                                              "saturated_fraction", "final_error")}
                       for a, v in m["agents"].items()}}


def _scenario(args: argparse.Namespace) -> Scenario:
    over: dict = {}
    if args.t_final is not None:
        over["output"] = {"t_final": args.t_final}
    if args.rate is not None:
        over["flight"] = {"rate_hz": args.rate}
    return load(args.scenario, over or None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="pil_loop", description=__doc__.split("\n\n")[0])
    ap.add_argument("mode", choices=("sil", "pil"))
    ap.add_argument("scenario", help="a scenario name (scenarios/) or a .toml file")
    ap.add_argument("--board", default=B.DEFAULT, help=f"one of {', '.join(B.names())}")
    ap.add_argument("--precision", choices=B.PRECISIONS, default=None,
                    help="float or double (default: the board's first hardware precision)")
    ap.add_argument("--rate", type=float, default=None, help="control rate, Hz ([flight] rate_hz)")
    ap.add_argument("--t-final", type=float, default=None, help="shorten the run, s")
    ap.add_argument("--unguarded", action="store_true",
                    help="update without the step's dt_max refusal (see runtime/flight.py)")
    ap.add_argument("--icount", action="store_true", help="QEMU -icount shift=0")
    ap.add_argument("--executive", action="store_true",
                    help="every agent through the generated bare-metal executive (docs/flight.md)"
                    ", paced on the board by its rate timer: overruns are counted")
    ap.add_argument("--probe", action="store_true",
                    help="count guest instructions per step (the board's probe, -icount)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "target" / "flight")
    args = ap.parse_args(argv)
    try:
        board = B.load(args.board)
        prec = args.precision or board.hardware_precisions[0]
        sc = _scenario(args)
        guard = not args.unguarded
        t0 = time.perf_counter()
        sil = flight.simulate_flight(sc, flight.InProcess(sc.system, prec, args.executive),
                                     guard=guard)
        report: dict = {"scenario": sc.name, "system": sc.system.name, "sil": _summary(sil),
                        "sil_wall_s": round(time.perf_counter() - t0, 3)}
        ok = True
        if args.mode == "pil":
            missing = [t for t in board.tools if shutil.which(t) is None]
            if missing:
                print(f"pil: skipped, {', '.join(missing)} not installed (packages: "
                      f"{' '.join(board.packages)})", file=sys.stderr)
                return 1 if os.environ.get("CI", "").lower() in ("1", "true") else 0
            with tempfile.TemporaryDirectory(prefix="elsync-pil-build-") as tmp:
                elf = target_elf(sc, board, prec, Path(tmp), probe=args.probe,
                                 executive=args.executive)
                sized = Path(tmp) / "library_size.json"
                if sized.is_file():
                    report["library_bytes"] = json.loads(sized.read_text())
                t0 = time.perf_counter()
                shift = (board.timing_shift if args.executive else board.icount_shift
                         if args.probe else 0 if args.icount else None)
                ctl = OnBoard(board, elf, prec, shift, sleep_off=args.executive)
                try:
                    pil = flight.simulate_flight(sc, ctl, guard=guard)
                finally:
                    ctl.close()
            report.update({"board": board.name, "pil": _summary(pil),
                           "pil_wall_s": round(time.perf_counter() - t0, 3),
                           "board_exit_status": ctl.exit_status,
                           "digest_equal": pil.digest == sil.digest})
            ok = pil.digest == sil.digest and ctl.exit_status == 0
            if args.probe:
                report["instructions_per_step"] = probe_costs(ctl.log)
                import mca

                kc = mca.kernel_cycles(board, sc.system.folder, sc.system.name, prec)
                if kc:
                    report["kernel_cycles"] = kc
                    agents = report["instructions_per_step"]["agents"].values()
                    worst = {f"{r}_step": max(c["max"] for c in agents if c["role"] == r)
                             for r in ("leader", "follower")
                             if any(c["role"] == r for c in agents)}
                    report["step_cycles_estimate"] = {
                        "model": f"llvm-mca {board.mca_cpu}",
                        **mca.step_cycles(kc, sc.system.name, worst)}
            if args.executive:
                report["timer"] = timer_report(ctl.log)
    except (RuntimeElsyncError, B.BoardError) as exc:
        print(f"pil_loop: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    tag = f"{sc.name}-{args.mode}-{report.get('board', 'host')}-{prec}"
    if args.mode == "pil":
        import embedded_gates

        agents = report.get("instructions_per_step", {}).get("agents", {})
        ins = {role: max(c["max"] for c in agents.values() if c["role"] == role)
               for role in ("leader", "follower")
               if any(c["role"] == role for c in agents.values())}
        embedded_gates.merge_closed_loop(args.out.parent, sc.system.name, board.name, prec, {
            "scenario": sc.name, "rate_hz": report["pil"]["rate_hz"],
            "periods": report["pil"]["periods"], "digest_equal": report["digest_equal"],
            "pil_wall_s": report["pil_wall_s"], "executive": args.executive,
            **({"library_bytes": report["library_bytes"]} if "library_bytes" in report else {}),
            **({"instructions": ins} if ins else {}),
            **({"overruns": report["timer"]["overruns"]} if "timer" in report else {})})
    (args.out / f"{tag}.json").write_text(json.dumps(report, indent=2) + "\n")
    s = report["sil"]
    print(f"{sc.name}: {s['periods']} periods at {s['rate_hz']:g} Hz, {prec}, "
          f"{'guarded' if guard else 'unguarded'}; SIL digest {s['digest'][:16]} "
          f"({report['sil_wall_s']} s)")
    if args.mode == "pil":
        p = report["pil"]
        print(f"PIL on {board.name}: digest {p['digest'][:16]} ({report['pil_wall_s']} s), "
              f"{'EQUAL' if report['digest_equal'] else 'DIFFERENT'}; board exit "
              f"{report['board_exit_status']}")
        if "library_bytes" in report:
            lb = report["library_bytes"]
            print(f"library on {board.name} ({prec}): .text {lb['text']} B, .data {lb['data']} "
                  f"B, .bss {lb['bss']} B")
    if "timer" in report:
        tm = report["timer"]
        print(f"executive on {board.name}: {tm['ticks']} timer ticks, {tm['overruns']} overruns "
              f"(2^{board.timing_shift} ns per guest instruction)")
    if "instructions_per_step" in report:
        costs = report["instructions_per_step"]
        print(f"guest instructions per step on {board.name} ({prec}; clock {board.clock_hz:.3g} "
              f"Hz, share of a {s['rate_hz']:g} Hz period at 1 instruction per cycle):")
        for pos, c in sorted(costs["agents"].items()):
            share = c["max"] * s["rate_hz"] / board.clock_hz
            print(f"  position {pos} {c['role']:>8}: first {c['first']}, min {c['min']}, "
                  f"mean {c['mean']}, max {c['max']} ({share:.2%})")
        for name, kc in report.get("kernel_cycles", {}).items():
            if name.endswith("control_rates"):
                cpi = kc["cycles"] / kc["instructions"]
                print(f"  {name}: {kc['instructions']:.0f} instructions, {kc['cycles']:.0f} "
                      f"estimated cycles (llvm-mca {board.mca_cpu}, {cpi:.2f} per instruction)")
        est = report.get("step_cycles_estimate", {})
        for step in ("leader_step", "follower_step"):
            if step in est:
                print(f"  {step}: about {est[step]} cycles (estimate: the largest counted "
                      f"instructions x the fused kernel's cycles per instruction, {est['model']})")
    print(f"report: {args.out / (tag + '.json')}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
