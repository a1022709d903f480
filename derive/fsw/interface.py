"""The one interface shape of the flight-software glue, read from a library's ``layout.json``
(the contract the runtime reads too): ports/messages, parameters with their proved ranges,
telemetry, events and commands. Every target renders these lists; none retypes them."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import ElsyncError


class InterfaceError(ElsyncError):
    """A library folder cannot give a flight-software interface; names the item."""

    def __init__(self, folder: Path, item: str, why: str) -> None:
        self.item = item
        super().__init__(f"{folder}: {item}: {why}")


@dataclass(frozen=True)
class Field:
    """One member of a message or port struct: name, element count, what it is."""

    name: str
    size: int
    doc: str


@dataclass(frozen=True)
class Param:
    """One parameter-table entry: a gain or limit member of the library, with its range."""

    name: str
    struct: str          # "gains" or "limits"
    offset: int          # index in the table (gains then limits, layout.json order)
    size: int
    doc: str
    lower: float
    strict: bool
    upper: str | None    # another parameter the value must stay below, entrywise


@dataclass(frozen=True)
class Item:
    """A telemetry channel, event or command: name, id, what it carries; ``kind``: a channel's
    type (I32, U32, F64), an event's severity (warning high, warning low, activity high), a
    command's argument (the empty string: none)."""

    name: str
    id: int
    doc: str
    kind: str = ""


@dataclass(frozen=True)
class Interface:
    """Everything a framework wrapper needs, from layout.json."""

    system: str
    n: int
    banner: str
    structures: tuple[str, ...]
    default_structure: str
    roles: tuple[str, ...]            # "leader", and "follower" unless leaders-only
    inputs: dict[str, tuple[Field, ...]]
    estimates: dict[str, tuple[Field, ...]]   # role -> the estimate struct's members
    outputs: tuple[Field, ...]
    params: tuple[Param, ...]
    scalar_lambda: bool
    telemetry: tuple[Item, ...]
    events: tuple[Item, ...]
    commands: tuple[Item, ...]

    @property
    def S(self) -> str:  # noqa: N802 - the C macro prefix
        return self.system.upper()

    @property
    def n_params(self) -> int:
        return sum(p.size for p in self.params)


TELEMETRY = (
    Item("status", 1, "library status of the last step (0: OK)", "I32"),
    Item("sync_error", 2, "|x - x_target|: a leader against its hedged reference copy, a "
         "follower against its leader", "F64"),
    Item("saturated_share", 3, "share of the ticks with some |tau_c| > tau_max", "F64"),
    Item("estimate_norm", 4, "Euclidean norm of every adapted estimate", "F64"),
    Item("dt_max", 5, "forward-Euler bound of the last step, s", "F64"),
    Item("refusals", 6, "steps refused since start", "U32"),
    Item("safe_mode", 7, "1 while the component holds zero torque after a refusal", "I32"),
)
EVENTS = (
    Item("STEP_REFUSED", 1, "the library refused a step (status, dt_max): zero torque, safe mode",
         "warning high"),
    Item("SATURATED", 2, "some |tau_c| went above tau_max (axis)", "warning low"),
    Item("PARAM_REJECTED", 3, "a parameter table was refused (entry index; never clamped)",
         "warning high"),
    Item("SAFE_MODE_EXITED", 4, "a command released safe mode (estimates kept or reset)",
         "activity high"),
    Item("STRUCTURE_SELECTED", 5, "the estimate structure changed (structure code)",
         "activity high"),
)
COMMANDS = (
    Item("RESET_ESTIMATES", 1, "zero every estimate (a leader's reference copy to the state)"),
    Item("SELECT_STRUCTURE", 2, "argument: a structure code of layout.json \"structures\"",
         "structure"),
    Item("EXIT_SAFE_MODE", 3, "resume stepping after a refusal"),
)


def _load(folder: Path) -> dict:
    try:
        lay = json.loads((folder / "layout.json").read_text())
    except (OSError, ValueError) as exc:
        raise InterfaceError(folder, "layout.json", str(exc)) from None
    if not isinstance(lay, dict) or lay.get("schema") != "elsync.layout/1":
        raise InterfaceError(folder, "layout.json", "not an elsync.layout/1 file")
    return lay


def interface(folder: Path) -> Interface:
    """The interface of the library in ``folder``."""
    lay = _load(folder)
    n = int(lay["n"])
    params, off = [], 0
    for struct in ("gains", "limits"):
        for e in lay[struct]:
            if "lower" not in e:
                raise InterfaceError(folder, f"{struct}.{e.get('name')}",
                                     "no range (regenerate the library)")
            params.append(Param(e["name"], struct, off, int(e["size"]), e["doc"],
                                float(e["lower"]), bool(e["lower_strict"]), e["upper"]))
            off += int(e["size"])
    lam = next(e for e in lay["gains"] if e["name"] == "Lambda")
    roles = ("leader",) if lay.get("follower") is None else ("leader", "follower")
    state = (Field("q", n, "generalized coordinates"), Field("qd", n, "generalized velocities"))
    reference = Field("r", n, "reference signal r (K_p q_d, or q_d'' + K_v q_d' + K_p q_d)")
    inputs: dict[str, tuple[Field, ...]] = {"leader": (*state, reference)}
    if "follower" in roles:
        inputs["follower"] = (*state, Field("q_i", n, "the leader's coordinates"),
                              Field("qd_i", n, "the leader's velocities"),
                              Field("tau_i", n, "the leader's applied torque"))
    outputs = (Field("tau", n, "applied torque tau_max sat(tau_c / tau_max)"),
               Field("tau_c", n, "mu-modified command"),
               Field("tau_ad", n, "unconstrained adaptive law"),
               Field("inject", n, "follower: K_tau dtau_ad for the leader's plant (eq. 8)"))
    est = {r: tuple(Field(m["name"], int(m["size"]), m.get("regressor", ""))
                    for m in lay[r]["members"]) for r in roles}
    return Interface(lay["system"], n, lay["banner"], tuple(lay["structures"]),
                     lay["default_structure"], roles, inputs, est, outputs, tuple(params),
                     lam.get("form") == "scalar", TELEMETRY, EVENTS, COMMANDS)
