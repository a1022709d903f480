"""Scenario files (TOML, ``scenarios/*.toml``): parsing and complete validation.

Nothing is simulated or written until :func:`load` has checked every item; each problem raises a
typed :mod:`runtime.errors` exception naming the item. Keys are documented in docs/runtime.md.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import (
    InertiaError,
    LimitError,
    ParameterError,
    ScenarioError,
    UnknownScenarioError,
    VectorLengthError,
)
from .graph import tree
from .system import SystemInfo, load_system

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
TOP = {"name", "description", "system", "edges", "inject", "gains", "limits", "reference",
       "estimates", "integrator", "output", "agents"}
SECTIONS = {
    "gains": {"k_p", "k_v", "Q", "S", "Lambda"},
    "limits": {"tau_max", "delta", "mu"},
    "reference": {"amplitude", "omega", "phase", "offset", "r_mode", "q0", "qd0"},
    "estimates": {"init", "fraction"},
    "integrator": {"method", "rtol", "atol", "h0", "dt", "hmin", "hmax", "max_steps"},
    "output": {"t_final", "dt", "chunk"},
}
AGENT_KEYS = {"id", "inertia", "params", "q0", "qd0"}


@dataclass
class Agent:
    """One agent: id, role, predecessor, true parameters (n_params,), x(0) = (q0, qd0) (n each)."""

    id: int
    pred: int
    params: np.ndarray
    q0: np.ndarray
    qd0: np.ndarray

    @property
    def leader(self) -> bool:
        """True when the predecessor is the reference node 0."""
        return self.pred == 0


@dataclass
class Scenario:
    """A validated scenario. Vectors are numpy arrays of length n (the system's dof)."""

    name: str
    system: SystemInfo
    agents: list[Agent]              # sorted by id
    order: list[int]                 # agent ids, predecessors first
    inject: bool
    k_p: float
    k_v: float
    q_lyap: float
    gamma: float
    lam: np.ndarray
    tau_max: np.ndarray
    delta: np.ndarray
    mu: float
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    offset: np.ndarray
    r_mode: str
    ref_q0: np.ndarray
    ref_qd0: np.ndarray
    est_init: str
    fraction: float
    method: str
    rtol: float
    atol: float
    h0: float
    dt: float
    hmin: float
    hmax: float
    max_steps: int
    t_final: float
    dt_out: float
    chunk: float
    description: str = ""
    raw: dict[str, Any] = field(default_factory=dict)

    def agent(self, aid: int) -> Agent:
        """The agent with id ``aid``."""
        return next(a for a in self.agents if a.id == aid)


def known() -> list[str]:
    """Names of the shipped scenarios (file stems in ``scenarios/``)."""
    return sorted(p.stem for p in SCENARIOS.glob("*.toml"))


def resolve(name_or_path: str) -> Path:
    """A scenario name (``paper_mu1``) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.is_file():
        return p
    cand = SCENARIOS / f"{name_or_path}.toml"
    if not cand.is_file():
        raise UnknownScenarioError(name_or_path, known())
    return cand


def load(name_or_path: str, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario; ``overrides`` are merged per section (tests, benchmarks)."""
    path = resolve(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path.stem, "file", f"not valid TOML: {exc}") from exc
    for k, v in (overrides or {}).items():
        if isinstance(v, dict) and isinstance(raw.get(k), dict):
            raw[k] = {**raw[k], **v}
        else:
            raw[k] = v
    return from_dict(raw, raw.get("name", path.stem))


def _num(sc: str, item: str, v: Any, default: float | None = None) -> float:
    if v is None:
        if default is None:
            raise ParameterError(sc, item, "required")
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(sc, item, f"expected a number, got {v!r}")
    return float(v)


def _vec(sc: str, item: str, v: Any, n: int, default: float | None = None) -> np.ndarray:
    if isinstance(v, list):
        if len(v) != n:
            raise VectorLengthError(sc, item, f"expected {n} entries, got {len(v)}")
        return np.array([_num(sc, f"{item}[{i}]", x) for i, x in enumerate(v)])
    return np.full(n, _num(sc, item, v, default))


def _finite_pos(sc: str, item: str, x: float) -> float:
    if not (math.isfinite(x) and x > 0):
        raise ParameterError(sc, item, f"must be finite and > 0, got {x}")
    return x


def _check_keys(sc: str, where: str, d: Any, allowed: set[str]) -> dict:
    if not isinstance(d, dict):
        raise ScenarioError(sc, where, "expected a table")
    extra = sorted(set(d) - allowed)
    if extra:
        raise ScenarioError(sc, f"{where}.{extra[0]}" if where else extra[0],
                            f"unknown key (allowed: {', '.join(sorted(allowed))})")
    return d


def _params(sc: str, sysi: SystemInfo, a: dict, item: str) -> np.ndarray:
    n = sysi.n
    if ("inertia" in a) == ("params" in a):
        raise ParameterError(sc, item, "give exactly one of 'inertia' or 'params'")
    if "params" in a:
        return _vec(sc, f"{item}.params", a["params"], len(sysi.params))
    if not sysi.diag_inertia:
        raise ParameterError(sc, f"{item}.inertia",
                             f"system {sysi.name!r} has M != diag(params); use 'params'")
    J = a["inertia"]
    if isinstance(J, list) and J and all(isinstance(r, list) for r in J):
        if len(J) != n or any(len(r) != n for r in J):
            raise VectorLengthError(sc, f"{item}.inertia", f"expected a {n} x {n} matrix")
        M = np.array([[_num(sc, f"{item}.inertia", x) for x in r] for r in J])
    else:
        M = np.diag(_vec(sc, f"{item}.inertia", J, n))
    if not np.all(np.isfinite(M)):
        raise InertiaError(sc, f"{item}.inertia", "not finite")
    if not np.array_equal(M, M.T):
        raise InertiaError(sc, f"{item}.inertia", "not symmetric")
    if np.linalg.eigvalsh(M).min() <= 0:
        raise InertiaError(sc, f"{item}.inertia", "not positive definite")
    if np.count_nonzero(M - np.diag(np.diag(M))):
        raise InertiaError(sc, f"{item}.inertia",
                           f"system {sysi.name!r} models a diagonal inertia (principal axes)")
    return np.diag(M).copy()


def from_dict(raw: dict[str, Any], name: str) -> Scenario:
    """Validate a parsed scenario table (see :func:`load`)."""
    sc = str(name)
    _check_keys(sc, "", raw, TOP)
    for sec, keys in SECTIONS.items():
        raw.setdefault(sec, {})
        _check_keys(sc, sec, raw[sec], keys)
    sysname = raw.get("system")
    if not isinstance(sysname, str):
        raise ScenarioError(sc, "system", "required (a generated system name)")
    sysi = load_system(sysname)
    n = sysi.n
    g, lim, ref = raw["gains"], raw["limits"], raw["reference"]
    est, integ, out = raw["estimates"], raw["integrator"], raw["output"]
    agents_raw = raw.get("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        raise ScenarioError(sc, "agents", "at least one [[agents]] entry is required")
    ids: list[int] = []
    for k, a in enumerate(agents_raw):
        _check_keys(sc, f"agents[{k}]", a, AGENT_KEYS)
        aid = a.get("id")
        if isinstance(aid, bool) or not isinstance(aid, int) or aid <= 0:
            raise ScenarioError(sc, f"agents[{k}].id", "a positive integer is required")
        if aid in ids:
            raise ScenarioError(sc, f"agents[{k}].id", f"duplicate agent id {aid}")
        ids.append(aid)
    edges = raw.get("edges")
    if not isinstance(edges, list):
        raise ScenarioError(sc, "edges", "required: a list of [from, to] pairs")
    pred, order = tree(sc, edges, ids)
    k_p = _finite_pos(sc, "gains.k_p", _num(sc, "gains.k_p", g.get("k_p")))
    k_v = _finite_pos(sc, "gains.k_v", _num(sc, "gains.k_v", g.get("k_v")))
    q_l = _finite_pos(sc, "gains.Q", _num(sc, "gains.Q", g.get("Q")))
    gamma = _finite_pos(sc, "gains.S", _num(sc, "gains.S", g.get("S")))
    lam = _vec(sc, "gains.Lambda", g.get("Lambda"), n, 1.0)
    for i, x in enumerate(lam):
        _finite_pos(sc, f"gains.Lambda[{i}]", x)
    tau_max = _vec(sc, "limits.tau_max", lim.get("tau_max"), n)
    delta = _vec(sc, "limits.delta", lim.get("delta"), n)
    mu = _num(sc, "limits.mu", lim.get("mu"))
    for i in range(n):
        if not (math.isfinite(tau_max[i]) and tau_max[i] > 0):
            raise LimitError(sc, "limits.tau_max", f"must be > 0, got {tau_max[i]}")
        if not (delta[i] > 0):
            raise LimitError(sc, "limits.delta", f"must be > 0, got {delta[i]}")
        if not (delta[i] < tau_max[i]):
            raise LimitError(sc, "limits.delta", f"must be < tau_max ({tau_max[i]}), "
                             f"got {delta[i]}")
    if not (math.isfinite(mu) and mu >= 0):
        raise LimitError(sc, "limits.mu", f"must be finite and >= 0, got {mu}")
    r_mode = ref.get("r_mode", "paper")
    if r_mode not in ("paper", "consistent"):
        raise ScenarioError(sc, "reference.r_mode", "'paper' (r = K_p q_d) or 'consistent'")
    init = est.get("init", "zero")
    if init not in ("zero", "truth_fraction"):
        raise ScenarioError(sc, "estimates.init", "'zero' or 'truth_fraction'")
    method = integ.get("method", "dopri5")
    if method not in ("dopri5", "rk4"):
        raise ScenarioError(sc, "integrator.method", "'dopri5' or 'rk4'")
    agents = []
    for a in agents_raw:
        item = f"agent {a['id']}"
        p = _params(sc, sysi, a, item)
        q0 = _vec(sc, f"{item}.q0", a.get("q0"), n, 0.0)
        qd0 = _vec(sc, f"{item}.qd0", a.get("qd0"), n, 0.0)
        if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(qd0))):
            raise ParameterError(sc, f"{item}.q0", "initial conditions must be finite")
        ev = np.linalg.eigvalsh(sysi.mass_matrix(p, q0))
        if not np.all(np.isfinite(ev)) or ev.min() <= 0:
            raise InertiaError(sc, item, f"M(q0) is not positive definite (eigenvalues {ev})")
        agents.append(Agent(a["id"], pred[a["id"]], p, q0, qd0))
    agents.sort(key=lambda x: x.id)
    t_final = _finite_pos(sc, "output.t_final", _num(sc, "output.t_final", out.get("t_final")))
    dt_out = _finite_pos(sc, "output.dt", _num(sc, "output.dt", out.get("dt"), 0.01))
    return Scenario(
        name=sc, system=sysi, agents=agents, order=order, inject=bool(raw.get("inject", True)),
        k_p=k_p, k_v=k_v, q_lyap=q_l, gamma=gamma, lam=lam, tau_max=tau_max, delta=delta, mu=mu,
        amplitude=_vec(sc, "reference.amplitude", ref.get("amplitude"), n, 0.0),
        omega=_vec(sc, "reference.omega", ref.get("omega"), n, 0.0),
        phase=_vec(sc, "reference.phase", ref.get("phase"), n, 0.0),
        offset=_vec(sc, "reference.offset", ref.get("offset"), n, 0.0), r_mode=r_mode,
        ref_q0=_vec(sc, "reference.q0", ref.get("q0"), n, 0.0),
        ref_qd0=_vec(sc, "reference.qd0", ref.get("qd0"), n, 0.0),
        est_init=init, fraction=_num(sc, "estimates.fraction", est.get("fraction"), 0.0),
        method=method,
        rtol=_finite_pos(sc, "integrator.rtol", _num(sc, "rtol", integ.get("rtol"), 1e-6)),
        atol=_finite_pos(sc, "integrator.atol", _num(sc, "atol", integ.get("atol"), 1e-9)),
        h0=_finite_pos(sc, "integrator.h0", _num(sc, "h0", integ.get("h0"), 1e-5)),
        dt=_finite_pos(sc, "integrator.dt", _num(sc, "dt", integ.get("dt"), 1e-4)),
        hmin=_num(sc, "integrator.hmin", integ.get("hmin"), 1e-12),
        hmax=_num(sc, "integrator.hmax", integ.get("hmax"), 0.0),
        max_steps=int(_num(sc, "integrator.max_steps", integ.get("max_steps"), 10_000_000)),
        t_final=t_final, dt_out=dt_out,
        chunk=_finite_pos(sc, "output.chunk", _num(sc, "output.chunk", out.get("chunk"), 1.0)),
        description=str(raw.get("description", "")), raw=raw)
