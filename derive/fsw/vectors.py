"""The golden-vector suite of a library's flight-software glue: ``<sys>_fsw_vectors.h``, the same
file in every target's folder. Per role, :data:`PERIODS` deterministic periods of the role's
inputs (measurements, reference or the predecessor's state and torque) and the outputs the
library's own ``<sys>_leader_step`` / ``<sys>_follower_step`` gives for them on this host
(torques tau and the status, every build the tree ships), all exact decimal literals.
The bare-metal executive harness, the ECI harness and the F' testers replay it and compare
every period bit for bit. Periods after a refused one start with EXIT_SAFE_MODE (the core holds
zero torque after a refusal; the library does not), so a replay stays on the library's path."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .. import precision
from ..codegen import toolchain
from .interface import Interface, InterfaceError, Param
from .render import render

PERIODS = 300
DTS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5)  # s, candidate control periods: the first that only the
#                                        spikes refuse (the fewest refusals otherwise)
SPIKE = 50         # every SPIKE-th period (from SPIKE - 1) has velocities far outside the loop's
SPIKE_QD = 3.0e3   # forward-Euler bound: the library refuses it (E_DT_UNSTABLE)


@dataclass(frozen=True)
class Period:
    """One expected period: the library's status and the applied torque tau (n entries)."""

    status: int
    saturated: bool
    tau: tuple[float, ...]


@dataclass(frozen=True)
class Suite:
    """A library's suite: the table, the inputs per role, the expected periods per build."""

    table: tuple[float, ...]
    dt: dict[str, float]   # role -> its control period (s)
    inputs: dict[str, list[list[float]]]
    expected: dict[str, dict[str, list[Period]]]   # build -> role -> periods

    def composition(self, build: str, role: str) -> dict[str, int]:
        """Periods accepted (status 0), saturated (accepted, some |tau_c| > tau_max), refused."""
        ps = self.expected[build][role]
        return {"accepted": sum(p.status == 0 for p in ps),
                "saturated": sum(p.status == 0 and p.saturated for p in ps),
                "refused": sum(p.status != 0 for p in ps)}


def table_values(params: tuple[Param, ...]) -> dict[str, float]:
    """A table inside every proved range: an entry 1 above its lower bound, an entry bounded by
    another one halfway between its lower bound and that one (layout order puts the bound
    first)."""
    value: dict[str, float] = {}
    for p in params:
        v = p.lower + 1.0
        if p.upper is not None:
            v = (p.lower + value[p.upper]) / 2.0
        value[p.name] = v
    return value


def inputs(iface: Interface, periods: int = PERIODS) -> dict[str, list[list[float]]]:
    """Per role, ``periods`` rows of the input struct members (n entries each, in order): smooth,
    distinct per member and axis; the reference large enough to saturate some periods; every
    :data:`SPIKE`-th period a velocity spike the library refuses."""
    out: dict[str, list[list[float]]] = {}
    for role in iface.roles:
        rows = []
        for k in range(periods):
            row = []
            for j, f in enumerate(iface.inputs[role]):
                amp = 10.0 if f.name == "r" else 3.0 if f.name in ("q_i", "qd_i") else 0.3
                if f.name == "qd" and k % SPIKE == SPIKE - 1:
                    amp = SPIKE_QD
                for i in range(iface.n):
                    row.append(amp * math.sin(0.02 * (k + 1) * (j + 1) + 0.7 * i))
            rows.append(row)
        out[role] = rows
    return out


def _lit(v: float, digits: int = 17) -> str:
    """An exact decimal literal: 17 significant digits give back the double, 9 the float (C and
    C++ alike; hex floats are C++17 only)."""
    t = f"{v:.{digits}g}"
    return t if any(c in t for c in ".en") else t + ".0"


def _program(iface: Interface, table: tuple[float, ...], ins: dict[str, list[list[float]]]) -> str:
    s, S = iface.system, iface.S  # noqa: N806 - the macro prefix
    lines = [f'#include <stdio.h>\n#include <stdlib.h>\n#include <string.h>\n#include "{s}.h"',
             f"typedef {s}_real real_t;",
             f"static const double TABLE[{len(table)}] = {{{', '.join(map(_lit, table))}}};"]
    for role, rows in ins.items():
        lines.append(f"static const double IN_{role.upper()}[{len(rows)}][{len(rows[0])}] = {{")
        lines += ["  {" + ", ".join(map(_lit, r)) + "}," for r in rows]
        lines.append("};")
    d = iface.default_structure.upper()
    lines += [
        "static int saturated(const real_t *tau_c, const real_t *tau_max) {",
        f"  int i;\n  for (i = 0; i < {S}_NQ; ++i) {{",
        "    real_t a = tau_c[i] < 0 ? -tau_c[i] : tau_c[i];",
        "    if (a > tau_max[i]) return 1;\n  }\n  return 0;\n}",
        "static void emit(const char *role, int st, const real_t *tau_c, const real_t *tau_max,",
        "                 const real_t *tau) {",
        "  int i;\n  printf(\"%s %d %d\", role, st, saturated(tau_c, tau_max));",
        f"  for (i = 0; i < {S}_NQ; ++i) printf(\" %a\", (double)tau[i]);",
        "  printf(\"\\n\");\n}",
        "int main(int argc, char **argv) {",
        f"  real_t tab[{len(table)}];\n  {s}_gains_t g;\n  {s}_limits_t lim;",
        f"  {s}_output_t o;\n  {s}_state_t x;\n  real_t dt;\n  int k, i, st;",
        "  if (argc != 2) return 1;\n  dt = (real_t)strtod(argv[1], 0);",
        f"  for (i = 0; i < {len(table)}; ++i) tab[i] = (real_t)TABLE[i];",
        "  memcpy(&g, tab, sizeof g);",
        "  memcpy(&lim, tab + sizeof g / sizeof(real_t), sizeof lim);",
        f"  {{\n    {s}_leader_mask_t m;\n    {s}_leader_t est;\n    real_t r[{S}_NQ];",
        f"    if ({s}_leader_mask_init({S}_STRUCTURE_{d}, &m) != {S}_OK) return 1;",
        "    memset(&est, 0, sizeof est);",
        f"    for (k = 0; k < {PERIODS}; ++k) {{",
        f"      for (i = 0; i < {S}_NQ; ++i) {{",
        "        x.q[i] = (real_t)IN_LEADER[k][i];",
        f"        x.qd[i] = (real_t)IN_LEADER[k][{S}_NQ + i];",
        f"        r[i] = (real_t)IN_LEADER[k][2 * {S}_NQ + i];\n      }}",
        f"      st = (int){s}_leader_step(&x, r, &g, &lim, &m, dt, &est, &o);",
        "      emit(\"leader\", st, o.tau_c, lim.tau_max, o.tau);\n    }\n  }"]
    if "follower" in iface.roles:
        lines += [
            f"  {{\n    {s}_follower_mask_t m;\n    {s}_follower_t est;\n    {s}_state_t xi;",
            f"    real_t ti[{S}_NQ];",
            f"    if ({s}_follower_mask_init({S}_STRUCTURE_{d}, &m) != {S}_OK) return 1;",
            "    memset(&est, 0, sizeof est);",
            f"    for (k = 0; k < {PERIODS}; ++k) {{",
            f"      for (i = 0; i < {S}_NQ; ++i) {{",
            "        x.q[i] = (real_t)IN_FOLLOWER[k][i];",
            f"        x.qd[i] = (real_t)IN_FOLLOWER[k][{S}_NQ + i];",
            f"        xi.q[i] = (real_t)IN_FOLLOWER[k][2 * {S}_NQ + i];",
            f"        xi.qd[i] = (real_t)IN_FOLLOWER[k][3 * {S}_NQ + i];",
            f"        ti[i] = (real_t)IN_FOLLOWER[k][4 * {S}_NQ + i];\n      }}",
            f"      st = (int){s}_follower_step(&x, &xi, ti, &g, &lim, &m, dt, &est, &o);",
            "      emit(\"follower\", st, o.tau_c, lim.tau_max, o.tau);\n    }\n  }"]
    lines.append("  return 0;\n}")
    return "\n".join(lines) + "\n"


def _run(folder: Path, iface: Interface, build: str, program: str,
         dts: tuple[float, ...]) -> dict[float, dict[str, list[Period]]]:
    """Compile ``program`` against the library in ``folder`` (``build``) and run it here, once
    per control period of ``dts``."""
    kern = folder / precision.kernels_file(iface.system, build)
    with tempfile.TemporaryDirectory(prefix="elsync-fsw-vectors-") as tmp:
        src, exe = Path(tmp) / "suite.c", Path(tmp) / "suite"
        src.write_text(program)
        cmd = [toolchain.cc(), *toolchain.STRICT, *toolchain.OPT,
               *precision.defines(iface.system, build), "-I", str(folder), str(src),
               str(folder / f"{iface.system}.c"), str(kern), "-lm", "-o", str(exe)]
        try:
            subprocess.run(cmd, check=True, capture_output=True, text=True)
            got = {dt: subprocess.run([str(exe), _lit(dt)], check=True, capture_output=True,
                                      text=True, timeout=120).stdout for dt in dts}
        except (OSError, subprocess.SubprocessError) as exc:
            why = getattr(exc, "stderr", None) or str(exc)
            raise InterfaceError(folder, f"golden vectors ({build})",
                                 f"the library's step did not build or run: {why[-800:]}") from None
    res = {}
    for dt, text in got.items():
        out: dict[str, list[Period]] = {r: [] for r in iface.roles}
        for line in text.splitlines():
            role, st, sat, *tau = line.split()
            out[role].append(Period(int(st), sat == "1", tuple(float.fromhex(t) for t in tau)))
        res[dt] = out
    return res


def _refused(periods: list[Period]) -> int:
    return sum(p.status != 0 for p in periods)


def _period(runs: dict[float, dict[str, list[Period]]], role: str, spikes: int) -> float:
    """The first candidate period at which only the spikes refuse (else the fewest refusals)."""
    for d in DTS:
        if _refused(runs[d][role]) <= spikes:
            return d
    return min(DTS, key=lambda d: (_refused(runs[d][role]), -d))


_CACHE: dict[str, Suite] = {}


def suite(folder: Path, iface: Interface) -> Suite:
    """The suite of the library in ``folder``: its step on this host, once per library bytes."""
    lay = json.loads((folder / "layout.json").read_text())
    builds = precision.of_layout(lay)
    value = table_values(iface.params)
    table = tuple(value[p.name] for p in iface.params for _ in range(p.size))
    ins = inputs(iface)
    program = _program(iface, table, ins)
    h = hashlib.sha256(program.encode())
    for name in (f"{iface.system}.c", f"{iface.system}.h", "layout.json",
                 *(precision.kernels_file(iface.system, b) for b in builds)):
        h.update(name.encode() + b"\0" + (folder / name).read_bytes())
    h.update(" ".join([toolchain.cc(), *toolchain.STRICT, *toolchain.OPT]).encode())
    key = h.hexdigest()
    if key not in _CACHE:
        first = _run(folder, iface, builds[0], program, DTS)
        spikes = len(range(SPIKE - 1, PERIODS, SPIKE))
        dt = {r: _period(first, r, spikes) for r in iface.roles}
        exp = {builds[0]: {r: first[dt[r]][r] for r in iface.roles}}
        for b in builds[1:]:
            other = _run(folder, iface, b, program, tuple(sorted(set(dt.values()))))
            exp[b] = {r: other[dt[r]][r] for r in iface.roles}
        _CACHE[key] = Suite(table, dt, ins, exp)
    return _CACHE[key]


def files(folder: Path, iface: Interface, ctx: dict) -> dict[str, str]:
    """``<sys>_fsw_vectors.h``, rendered from ``templates/fsw/vectors.h.jinja``."""
    s = suite(folder, iface)
    real = {"double": ("double", "", 17), "float": ("float", "f", 9)}
    builds = [{"name": b, "ctype": real[b][0], "float": b == "float",
               "roles": {r: {"status": [p.status for p in ps],
                             "tau": [[_lit(t, real[b][2]) + real[b][1] for t in p.tau]
                                     for p in ps],
                             "composition": s.composition(b, r)}
                         for r, ps in s.expected[b].items()}}
              for b in s.expected]
    vctx = {**ctx, "periods": PERIODS, "dt": {r: _lit(d) for r, d in s.dt.items()}, "spike": SPIKE,
            "table_values": [_lit(v) for v in s.table],
            "vin": {r: [[_lit(v) for v in row] for row in rows] for r, rows in s.inputs.items()},
            "builds": builds, "missing": [b for b in precision.BUILDS if b not in s.expected]}
    return {f"{iface.system}_fsw_vectors.h": render("fsw/vectors.h.jinja", vctx)}
