"""F' (nasa/fprime): one passive component per agent role, driven by a rate group: the FPP
model (ports with FPP structs, parameters, commands, telemetry, events), the C++ implementation
over the core, CMakeLists.txt (register_fprime_module) and a topology snippet."""

from __future__ import annotations

from ..core import context
from ..interface import Interface
from ..render import render

NAME = "fprime"
DESCRIPTION = "F' passive components per role: FPP model, C++ handlers, CMakeLists, topology"
MODULE = "Elsync"
BASE_ID = 0x4E00


def camel(system: str) -> str:
    """``spacecraft_full`` -> ``SpacecraftFull`` (an FPP/C++ type name)."""
    return "".join(w[:1].upper() + w[1:] for w in system.split("_"))


def files(iface: Interface) -> dict[str, str]:
    Sys = camel(iface.system)  # noqa: N806 - the type prefix
    ctx = {**context(iface), "Sys": Sys, "sys_lower": Sys[:1].lower() + Sys[1:],
           "module_path": f"{MODULE}/{Sys}", "dt": "1e-3", "base_id": BASE_ID,
           "SYS": Sys.upper(),
           "fields": sorted({f.name for fs in (*iface.inputs.values(), iface.outputs)
                             for f in fs})}
    out = {f"{Sys}.fpp": render("fsw/fprime/component.fpp.jinja", ctx),
           f"{Sys}Access.hpp": render("fsw/fprime/access.hpp.jinja", ctx)}
    for role in iface.roles:
        comp = f"{Sys}{role.capitalize()}"
        rc = {**ctx, "role": role, "Comp": comp, "COMP": comp.upper()}
        out[f"{comp}.hpp"] = render("fsw/fprime/component.hpp.jinja", rc)
        out[f"{comp}.cpp"] = render("fsw/fprime/component.cpp.jinja", rc)
    out["CMakeLists.txt"] = render("fsw/fprime/CMakeLists.txt.jinja", ctx)
    out["topology.fpp.snippet"] = render("fsw/fprime/topology.fpp.jinja", ctx)
    return out
