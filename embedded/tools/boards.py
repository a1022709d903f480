"""Boards: one TOML file per board in ``embedded/boards/`` (CPU and FPU flags, the QEMU machine,
linker script and start-up, the precisions it computes in hardware, its packages, whether CI
must run it). The target build, processor-in-the-loop, the budgets and the report read it.

Adding a board is one file: copy ``mps2_an386.toml``, set its flags and QEMU command, and, when
its memory map or start-up differ, add those two files next to it (the board names them).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

EMB = Path(__file__).resolve().parents[1]
BOARDS = EMB / "boards"
DEFAULT = "mps2_an386"
KEYS = {"description": str, "arch": str, "cc": str, "tool_prefix": str, "cflags": list,
        "ldflags": list, "linker_script": str, "startup": str, "semihost": str, "probe": str,
        "icount_shift": int, "qemu": list,
        "hardware_precisions": list, "precisions": list, "clock_hz": float, "packages": list,
        "ci": str}
OPTIONAL = {"opt_in_reason": str, "timer": str, "timer_hz": float, "timing_shift": int,
            "mca_cpu": str}
PRECISIONS = ("float", "double")


class BoardError(Exception):
    """A board file is missing or malformed; names the board and the key."""

    def __init__(self, board: str, item: str, why: str) -> None:
        self.item = item
        super().__init__(f"board {board!r}: {item}: {why}")


@dataclass(frozen=True)
class Board:
    """One board, as its file declares it (paths resolved inside embedded/)."""

    name: str
    description: str
    arch: str
    cc: str
    tool_prefix: str
    cflags: tuple[str, ...]
    ldflags: tuple[str, ...]
    linker_script: Path
    startup: Path
    semihost: Path
    probe: Path
    icount_shift: int
    qemu: tuple[str, ...]
    hardware_precisions: tuple[str, ...]
    precisions: tuple[str, ...]
    clock_hz: float
    packages: tuple[str, ...]
    ci: str
    opt_in_reason: str = ""
    timer: Path | None = None     # rate-timer source of the bare-metal executive (PIL)
    timer_hz: float = 0.0         # its clock
    timing_shift: int = 0         # -icount shift of an executive run (2^shift ns/instruction)
    mca_cpu: str = ""             # llvm-mca CPU model for cycle estimates ("": none)

    @property
    def tools(self) -> tuple[str, ...]:
        """Executables the board needs (compiler, QEMU)."""
        return (self.cc, self.qemu[0])


def names() -> list[str]:
    """Every board file's name, sorted."""
    return sorted(p.stem for p in BOARDS.glob("*.toml"))


def load(name: str) -> Board:
    """The board ``name`` (``embedded/boards/<name>.toml``), validated."""
    if name not in names():
        raise BoardError(name, "name", f"no such board; known: {', '.join(names())}")
    path = BOARDS / f"{name}.toml"
    try:
        raw = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise BoardError(name, path.name, str(exc)) from None
    for key in raw:
        if key not in KEYS and key not in OPTIONAL:
            raise BoardError(name, key, f"unknown key; expected {sorted(KEYS) + sorted(OPTIONAL)}")
    vals: dict = {}
    for key, typ in {**KEYS, **OPTIONAL}.items():
        if key not in raw:
            if key in KEYS:
                raise BoardError(name, key, "required")
            continue
        v = raw[key]
        if typ is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, typ) or (typ is list and not all(isinstance(x, str) for x in v)):
            raise BoardError(name, key, f"expected {typ.__name__}" +
                             (" of strings" if typ is list else "") + f", got {v!r}")
        vals[key] = tuple(v) if typ is list else v
    for key in ("precisions", "hardware_precisions"):
        bad = [p for p in vals[key] if p not in PRECISIONS]
        if bad or not vals[key]:
            raise BoardError(name, key, f"expected a non-empty subset of {PRECISIONS}, got "
                             f"{list(vals[key])}")
    if not set(vals["hardware_precisions"]) <= set(vals["precisions"]):
        raise BoardError(name, "hardware_precisions", "must be among precisions")
    if vals["ci"] not in ("required", "opt-in"):
        raise BoardError(name, "ci", f"'required' or 'opt-in', got {vals['ci']!r}")
    if vals["ci"] == "opt-in" and not vals.get("opt_in_reason"):
        raise BoardError(name, "opt_in_reason", "an opt-in board says why it is not in CI")
    if not 0 <= vals["icount_shift"] <= 10:
        raise BoardError(name, "icount_shift", f"expected 0..10, got {vals['icount_shift']}")
    for key in ("linker_script", "startup", "semihost", "probe"):
        f = EMB / vals[key]
        if not f.is_file() or EMB not in f.resolve().parents:
            raise BoardError(name, key, f"{vals[key]!r} is not a file of embedded/")
        vals[key] = f
    if "timer" in vals:
        f = EMB / vals["timer"]
        if not f.is_file() or EMB not in f.resolve().parents:
            raise BoardError(name, "timer", f"{vals['timer']!r} is not a file of embedded/")
        vals["timer"] = f
        if not vals.get("timer_hz", 0) > 0 or not 0 <= vals.get("timing_shift", -1) <= 10:
            raise BoardError(name, "timer_hz", "a timer needs timer_hz > 0 and timing_shift "
                             "in 0..10")
    if not vals["clock_hz"] > 0:
        raise BoardError(name, "clock_hz", "must be > 0")
    return Board(name=name, **vals)
