"""cFS application through NASA's External Code Interface: ``eci_interface.h`` (the ECI spec's
macros, message, table, event and fault-flag lists) and the glue that maps them to the core."""

from __future__ import annotations

from ...version import __version__
from ..core import context
from ..interface import Interface
from ..render import render

NAME = "cfs-eci"
DESCRIPTION = "cFS app via nasa/ECI: eci_interface.h, messages, validated table, events, flags"


def files(iface: Interface) -> dict[str, str]:
    ctx = {**context(iface), "version": __version__}
    return {"eci_interface.h": render("fsw/eci_interface.h.jinja", ctx),
            f"{iface.system}_eci.h": render("fsw/eci_glue.h.jinja", ctx),
            f"{iface.system}_eci.c": render("fsw/eci_glue.c.jinja", ctx)}
