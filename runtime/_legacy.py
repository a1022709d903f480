"""INTERIM, deleted when code generation writes ``layout.json`` (issue 8 item 5): reads the
repository's own committed ``generated/<registered system>/`` (header struct layout and the
derivation's M and Theta*). Never used for a folder a scenario names (runtime.system.resolve).
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import BuildError
from .system import Member, SystemInfo

LEADER_REGRESSORS = {"Theta_M": "M", "Theta_C": "C", "Theta_G": "G"}
FOLLOWER_REGRESSORS = {"Theta_M": "M", "Theta_C": "C", "Theta_L": "M2M1", "Theta_MC": "M2M1C1",
                       "Theta_G": "G", "Theta_MG": "M2M1G1"}


def _structs(header: str, system: str) -> dict[str, tuple[tuple[str, int], ...]]:
    macros = {m.group(1): int(m.group(2))
              for m in re.finditer(r"#define\s+(\w+)\s+(\d+)", header)}
    out = {}
    for m in re.finditer(r"typedef struct \{(.*?)\}\s*(\w+);", header, re.S):
        members = []
        for mm in re.finditer(rf"{system}_real\s+(\w+)\[([^\]]+)\];", m.group(1)):
            length = 1
            for factor in mm.group(2).split("*"):
                f = factor.strip()
                if f.isdigit():
                    length *= int(f)
                elif f in macros:
                    length *= macros[f]
                else:
                    raise BuildError(system, f"cannot size {mm.group(1)}[{mm.group(2)}]")
            if length:
                members.append((mm.group(1), length))
        out[m.group(2)] = tuple(members)
    return out


class _Numeric:
    """M(p, q) and the ideal estimates from derivation.json (trusted, committed files)."""

    def __init__(self, der: dict, lead: dict[str, slice], foll: dict[str, slice], nl: int,
                 nf: int, params: tuple[str, ...]) -> None:
        import sympy as sp

        p = [sp.sympify(s) for s in der["parameters"]]
        q = [sp.sympify(s) for s in der["q"]]
        self._M = sp.lambdify([p, q], sp.sympify(der["M"]), "numpy")
        self.regs = {}
        for name, reg in der["regressors"].items():
            if reg["exists"] and reg["Theta"] is not None:
                th = sp.sympify(reg["Theta"])
                syms = sorted(th.free_symbols, key=str)
                self.regs[name] = (th.shape, [str(s) for s in syms],
                                   sp.lambdify(syms, th, "numpy"))
        self.lead, self.foll, self.nl, self.nf, self.params = lead, foll, nl, nf, params

    def mass_matrix(self, p, q) -> np.ndarray:
        return np.array(self._M(list(p), list(q)), dtype=float)

    def _block(self, leader: bool, values: dict, K: np.ndarray) -> np.ndarray:
        sl = self.lead if leader else self.foll
        block = np.zeros(self.nl if leader else self.nf)
        for member, reg in (LEADER_REGRESSORS if leader else FOLLOWER_REGRESSORS).items():
            if member in sl and reg in self.regs:
                shape, names, f = self.regs[reg]
                th = np.array(f(*[values[s] for s in names]), dtype=float).reshape(shape)
                block[sl[member]] = th.flatten(order="F")
        block[sl["K_tau"]] = K.flatten(order="F")
        return block

    def ideal_leader(self, p, q) -> np.ndarray:
        values = {k: float(v) for k, v in zip(self.params, p, strict=True)}
        return self._block(True, values, np.linalg.inv(self.mass_matrix(p, q)))

    def ideal_follower(self, pj, pi, qj, qi) -> np.ndarray:
        values = {k: float(v) for k, v in zip(self.params, pj, strict=True)}
        values.update({f"{k}_j": v for k, v in list(values.items())})
        values.update({f"{k}_i": float(v) for k, v in zip(self.params, pi, strict=True)})
        K = self.mass_matrix(pi, qi) @ np.linalg.inv(self.mass_matrix(pj, qj))
        return self._block(False, values, K)


def _members(st: tuple[tuple[str, int], ...]) -> tuple[tuple[Member, ...], int]:
    out, pos = [], 0
    for name, k in st:
        out.append(Member(name, pos, k))
        pos += k
    return tuple(out), pos


@lru_cache(maxsize=8)
def load_system(system: str, folder: str) -> SystemInfo:
    """SystemInfo of the committed ``generated/<system>`` (masked structure only)."""
    gen = Path(folder)
    der = json.loads((gen / "derivation.json").read_text())
    header = (gen / f"{system}.h").read_text()
    st = _structs(header, system)
    leader, nl = _members(st[f"{system}_leader_t"])
    follower, nf = _members(st[f"{system}_follower_t"])
    import sympy as sp

    params = tuple(str(sp.sympify(s)) for s in der["parameters"])
    n = len(der["q"])
    q = tuple(str(sp.sympify(s)) for s in der["q"])
    qd = tuple(str(sp.sympify(s)) for s in der["qd"])
    lab = {"spacecraft": (("φ", "θ", "ψ"), ("ω_x", "ω_y", "ω_z"))}.get(system, (q, qd))
    un = (("rad",) * n, ("rad/s",) * n) if system == "spacecraft" else (("",) * n, ("",) * n)
    info = SystemInfo(system, n, params, q, qd, lab[0], lab[1], un[0], un[1], ("masked",),
                      "masked", leader, follower, nl, nf, gen)
    num = _Numeric(der, info.offsets(True), info.offsets(False), nl, nf, params)
    return SystemInfo(**{**info.__dict__, "backend": num})
