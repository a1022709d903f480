"""F' (nasa/fprime): one passive component per agent role, driven by a rate group: the FPP
model (ports with FPP structs, parameters, commands, telemetry, events), the C++ implementation
over the core, CMakeLists.txt (register_fprime_module, register_fprime_ut), a topology snippet,
and a unit-test tester per role that replays measurement vectors through the ``run`` port."""

from __future__ import annotations

import math

from ..core import context
from ..interface import Interface, Param
from ..render import render

NAME = "fprime"
DESCRIPTION = ("F' passive components per role: FPP model, C++ handlers, CMakeLists, topology, "
               "unit-test testers")
MODULE = "Elsync"
BASE_ID = 0x4E00
TICKS = 300  # periods per role in the testers' vectors


def camel(system: str) -> str:
    """``spacecraft_full`` -> ``SpacecraftFull`` (an FPP/C++ type name)."""
    return "".join(w[:1].upper() + w[1:] for w in system.split("_"))


def table(params: tuple[Param, ...]) -> list[dict]:
    """A table inside every proved range: an entry 1 above its lower bound, an entry bounded by
    another one halfway between its lower bound and that one (layout order puts the bound
    first)."""
    value: dict[str, float] = {}
    for p in params:
        v = p.lower + 1.0
        if p.upper is not None:
            v = (p.lower + value[p.upper]) / 2.0
        value[p.name] = v
    return [{"name": p.name, "size": p.size, "value": repr(value[p.name])} for p in params]


def vectors(iface: Interface, ticks: int = TICKS) -> dict[str, list[list[str]]]:
    """Per role, ``ticks`` rows of the input struct members (n entries each): smooth, distinct
    per member and axis; the reference large enough to saturate some periods (spacecraft with
    ``table``: about 30 % of the leader's, no step refused)."""
    out: dict[str, list[list[str]]] = {}
    for role in iface.roles:
        rows = []
        for k in range(ticks):
            row = []
            for j, f in enumerate(iface.inputs[role]):
                amp = 10.0 if f.name == "r" else 0.3
                for i in range(iface.n):
                    row.append("%.17g" % (amp * math.sin(0.02 * (k + 1) * (j + 1) + 0.7 * i)))
            rows.append(row)
        out[role] = rows
    return out


def files(iface: Interface) -> dict[str, str]:
    Sys = camel(iface.system)  # noqa: N806 - the type prefix
    bounded = [p for p in iface.params if p.upper is not None]
    reset = [c.name for c in iface.commands if not c.kind and c.name == "RESET_ESTIMATES"]
    ctx = {**context(iface), "Sys": Sys, "sys_lower": Sys[:1].lower() + Sys[1:],
           "module_path": f"{MODULE}/{Sys}", "dt": "1e-3", "base_id": BASE_ID,
           "SYS": Sys.upper(),
           "fields": sorted({f.name for fs in (*iface.inputs.values(), iface.outputs)
                             for f in fs}),
           "table": table(iface.params), "bad": bounded[0] if bounded else None,
           "reset": reset[0] if reset else "", "ticks": TICKS, "vectors": vectors(iface)}
    out = {f"{Sys}.fpp": render("fsw/fprime/component.fpp.jinja", ctx),
           f"{Sys}Access.hpp": render("fsw/fprime/access.hpp.jinja", ctx)}
    for role in iface.roles:
        comp = f"{Sys}{role.capitalize()}"
        rc = {**ctx, "role": role, "Comp": comp, "COMP": comp.upper()}
        out[f"{comp}.hpp"] = render("fsw/fprime/component.hpp.jinja", rc)
        out[f"{comp}.cpp"] = render("fsw/fprime/component.cpp.jinja", rc)
        out[f"{comp}Tester.hpp"] = render("fsw/fprime/tester.hpp.jinja", rc)
        out[f"{comp}Tester.cpp"] = render("fsw/fprime/tester.cpp.jinja", rc)
    out[f"{Sys}TestMain.cpp"] = render("fsw/fprime/testmain.cpp.jinja", ctx)
    out[f"{Sys}TestVectors.hpp"] = render("fsw/fprime/vectors.hpp.jinja", ctx)
    out["CMakeLists.txt"] = render("fsw/fprime/CMakeLists.txt.jinja", ctx)
    out["topology.fpp.snippet"] = render("fsw/fprime/topology.fpp.jinja", ctx)
    return out
