"""Bare-metal executive: a rate-timer-driven fixed-rate loop around the core (overruns, command
and telemetry structs, the parameter table's CRC checked before every use, safe mode)."""

from __future__ import annotations

from ..core import context
from ..interface import Interface
from ..render import render

NAME = "baremetal"
DESCRIPTION = "bare-metal executive: rate-timer ISR, overrun counter, CRC-checked table, safe mode"


def files(iface: Interface) -> dict[str, str]:
    ctx = context(iface)
    return {f"{iface.system}_exec.h": render("fsw/exec.h.jinja", ctx),
            f"{iface.system}_exec.c": render("fsw/exec.c.jinja", ctx)}
