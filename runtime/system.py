"""What the runtime needs to know about a generated system, read from ``generated/<system>/``.

* ``derivation.json``: n, parameter names, M (for the inertia checks) and the regressor
  factorizations Theta* (for initial estimates as a fraction of the truth).
* ``<system>.h``: member order and lengths of ``<system>_leader_t`` / ``<system>_follower_t``,
  i.e. the layout of an agent's estimate block in the runtime's state vector.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .build import generated_dir
from .errors import BuildError

LEADER_REGRESSORS = {"Theta_M": "M", "Theta_C": "C", "Theta_G": "G"}
FOLLOWER_REGRESSORS = {"Theta_M": "M", "Theta_C": "C", "Theta_L": "M2M1", "Theta_MC": "M2M1C1",
                       "Theta_G": "G", "Theta_MG": "M2M1G1"}


@dataclass(frozen=True)
class SystemInfo:
    """Static description of one generated system.

    Attributes:
        name: system name (C prefix).
        n: degrees of freedom.
        params: parameter names, in the plant's ``p`` order.
        leader_layout / follower_layout: (member, length) in struct order.
        diag_inertia: True when M = diag(params) (then scenarios may give ``inertia``).
    """

    name: str
    n: int
    params: tuple[str, ...]
    leader_layout: tuple[tuple[str, int], ...]
    follower_layout: tuple[tuple[str, int], ...]
    diag_inertia: bool
    folder: Path

    @property
    def n_leader(self) -> int:
        """Doubles in a leader's estimate block."""
        return sum(k for _, k in self.leader_layout)

    @property
    def n_follower(self) -> int:
        """Doubles in a follower's estimate block."""
        return sum(k for _, k in self.follower_layout)

    def offsets(self, leader: bool) -> dict[str, slice]:
        """Member name -> slice inside the estimate block."""
        out, pos = {}, 0
        for name, k in self.leader_layout if leader else self.follower_layout:
            out[name] = slice(pos, pos + k)
            pos += k
        return out

    def mass_matrix(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """M(q) (n x n) at parameters p (len(params))."""
        return _lambdas(str(self.folder))[0](p, q)

    def true_estimates(self, leader: bool, p: np.ndarray, q: np.ndarray,
                       p_pred: np.ndarray | None = None) -> np.ndarray:
        """The ideal estimate block (Theta*, K_tau*; zero reference copy), column-major."""
        return _true_block(self, leader, p, q, p_pred)


def _structs(header: str, system: str) -> dict[str, tuple[tuple[str, int], ...]]:
    macros = {m.group(1): m.group(2) for m in re.finditer(r"#define\s+(\w+)\s+(\d+)", header)}
    out = {}
    for m in re.finditer(r"typedef struct \{(.*?)\}\s*(\w+);", header, re.S):
        members = []
        for mm in re.finditer(rf"{system}_real\s+(\w+)\[([^\]]+)\];", m.group(1)):
            expr = re.sub(r"[A-Z_][A-Z0-9_]*", lambda x: macros.get(x.group(0), "x"), mm.group(2))
            if not re.fullmatch(r"[\d\s*+]+", expr):
                raise BuildError(system, f"cannot size {mm.group(1)}[{mm.group(2)}]")
            length = eval(expr)  # noqa: S307 - digits, '*', '+' only (checked above)
            if length:
                members.append((mm.group(1), length))
        out[m.group(2)] = tuple(members)
    return out


@lru_cache(maxsize=8)
def load_system(system: str, folder: str | None = None) -> SystemInfo:
    """Read ``generated/<system>`` (or ``folder``); raises BuildError when it is missing."""
    gen = Path(folder) if folder else generated_dir(system)
    try:
        der = json.loads((gen / "derivation.json").read_text())
        header = (gen / f"{system}.h").read_text()
    except OSError as exc:
        raise BuildError(system, f"{exc} (run `make derive SYSTEM={system}`)") from exc
    import sympy as sp

    params = tuple(str(sp.sympify(s)) for s in der["parameters"])
    M = sp.sympify(der["M"])
    n = M.shape[0]
    psyms = [sp.sympify(s) for s in der["parameters"]]
    diag = all(M[i, j] == (psyms[i] if i == j else 0) for i in range(n) for j in range(n)) \
        and len(psyms) == n
    st = _structs(header, system)
    return SystemInfo(system, n, params, st[f"{system}_leader_t"], st[f"{system}_follower_t"],
                      diag, gen)


@lru_cache(maxsize=8)
def _lambdas(folder: str):
    import sympy as sp

    der = json.loads((Path(folder) / "derivation.json").read_text())
    p = [sp.sympify(s) for s in der["parameters"]]
    q = [sp.sympify(s) for s in der["q"]]
    qd = [sp.sympify(s) for s in der["qd"]]
    fM = sp.lambdify([p, q], sp.sympify(der["M"]), "numpy")
    regs = {}
    for name, reg in der["regressors"].items():
        if reg["exists"] and reg["Theta"] is not None:
            th = sp.sympify(reg["Theta"])
            syms = sorted(th.free_symbols, key=str)
            regs[name] = (th.shape, [str(s) for s in syms], sp.lambdify(syms, th, "numpy"))
    del qd
    return (lambda pp, qq: np.array(fM(list(pp), list(qq)), dtype=float)), regs


def _true_block(info: SystemInfo, leader: bool, p, q, p_pred) -> np.ndarray:
    fM, regs = _lambdas(str(info.folder))
    n = info.n
    values = {name: float(v) for name, v in zip(info.params, p, strict=True)}
    if not leader:
        values.update({f"{k}_j": v for k, v in values.items()})
        values.update({f"{k}_i": float(v) for k, v in zip(info.params, p_pred, strict=True)})
    block = np.zeros(info.n_leader if leader else info.n_follower)
    sl = info.offsets(leader)
    table = LEADER_REGRESSORS if leader else FOLLOWER_REGRESSORS
    for member, reg in table.items():
        if member in sl and reg in regs:
            shape, names, f = regs[reg]
            th = np.array(f(*[values[s] for s in names]), dtype=float).reshape(shape)
            block[sl[member]] = th.flatten(order="F")
    Mj = fM(p, q)
    K = np.linalg.inv(Mj) if leader else fM(p_pred, q) @ np.linalg.inv(Mj)
    block[sl["K_tau"]] = K.flatten(order="F")
    del n
    return block
