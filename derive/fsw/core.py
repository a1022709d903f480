"""The framework-neutral core every flight-software target wraps: ``<sys>_fsw.h/.c``."""

from __future__ import annotations

from ..codegen.ranges import range_checks
from ..publish.provenance import banner
from .interface import Field, Interface
from .render import render


def _checks(iface: Interface) -> list[dict]:
    """Per parameter: its index and the C conditions of being out of range (table entries)."""
    index = {p.name: p for p in iface.params}
    out = []
    for p in iface.params:
        array = p.size > 1

        def access(name: str, indexed: bool, array: bool = array) -> str:
            base = f"{iface.S}_FSW_P_{name.upper()}"
            if indexed:
                return f"p->value[{base} + i]"
            return f"&p->value[{base}]" if array and index[name].size > 1 else f"p->value[{base}]"

        c = range_checks([(p, array)], access, iface.S)
        out.append({"index": f"{iface.S}_FSW_P_{p.name.upper()}", "array": array,
                    "conds": c["arrays"] if array else c["scalars"]})
    return out


def adapted(fields: tuple[Field, ...]) -> list[Field]:
    """The adapted members of an estimate struct (the Theta blocks and K_tau; not a leader's
    hedged reference copy qm, qdm)."""
    return [f for f in fields if f.name.startswith("Theta_") or f.name == "K_tau"]


def context(iface: Interface) -> dict:
    """What every fsw template may use."""
    return {"system": iface.system, "S": iface.S, "n": iface.n,
            "banner": banner("derive.fsw", ("/*", "*/")),
            "hash_banner": banner("derive.fsw", ("#", "")).rstrip(),
            "n_params": iface.n_params, "params": iface.params, "roles": iface.roles,
            "inputs": iface.inputs, "outputs": iface.outputs, "telemetry": iface.telemetry,
            "events": iface.events, "commands": iface.commands, "structures": iface.structures,
            "default_structure": iface.default_structure, "scalar_lambda": iface.scalar_lambda,
            "checks": _checks(iface),
            "adapted": {r: adapted(iface.estimates[r]) for r in iface.roles}}


def core_files(iface: Interface) -> dict[str, str]:
    ctx = context(iface)
    return {f"{iface.system}_fsw.h": render("fsw/core.h.jinja", ctx),
            f"{iface.system}_fsw.c": render("fsw/core.c.jinja", ctx)}
