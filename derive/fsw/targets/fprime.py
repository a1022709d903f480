"""F' (nasa/fprime): one passive component per agent role, driven by a rate group: the FPP
model (ports with FPP structs, parameters, commands, telemetry, events), the C++ implementation
over the core, CMakeLists.txt (register_fprime_module, register_fprime_ut), a topology snippet,
and a unit-test tester per role that replays the golden-vector suite (``<sys>_fsw_vectors.h``,
:mod:`..vectors`) through the ``run`` port."""

from __future__ import annotations

from ..core import context
from ..interface import Interface, Param
from ..render import render
from ..vectors import PERIODS, table_values

NAME = "fprime"
DESCRIPTION = ("F' passive components per role: FPP model, C++ handlers, CMakeLists, topology, "
               "unit-test testers")
MODULE = "Elsync"
BASE_ID = 0x4E00


def camel(system: str) -> str:
    """``spacecraft_full`` -> ``SpacecraftFull`` (an FPP/C++ type name)."""
    return "".join(w[:1].upper() + w[1:] for w in system.split("_"))


def table(params: tuple[Param, ...]) -> list[dict]:
    """The golden suite's table (:func:`..vectors.table_values`), per entry."""
    value = table_values(params)
    return [{"name": p.name, "size": p.size, "value": repr(value[p.name])} for p in params]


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
           "reset": reset[0] if reset else "", "ticks": PERIODS}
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
    out["CMakeLists.txt"] = render("fsw/fprime/CMakeLists.txt.jinja", ctx)
    out["topology.fpp.snippet"] = render("fsw/fprime/topology.fpp.jinja", ctx)
    return out
