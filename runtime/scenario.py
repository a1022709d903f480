"""Scenario files (TOML, ``scenarios/*.toml``): parsing and complete validation.

Nothing is simulated or written until :func:`load` has checked every item; each problem raises a
typed :mod:`runtime.errors` exception naming the item (never a traceback: non-UTF-8 bytes, deep
nesting, huge sizes, wrong types all get a typed error). Keys are documented in docs/runtime.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from elsync.derive.mechanics.gain_form import violation as lambda_violation
from elsync.derive.resources import SCENARIOS

from . import fields as F
from . import integrators
from .agents import agent_params, positive_definite
from .errors import (
    GainFormError,
    InertiaError,
    LeadersOnlyError,
    LimitError,
    ParameterError,
    ScenarioError,
    ScenarioFileError,
    SizeLimitError,
    StructureError,
    UnknownScenarioError,
    UnprovedStructureError,
)
from .graph import tree
from .system import SystemInfo, load_system, resolve

MAX_FILE_BYTES = 4 << 20          # a scenario file (a 100 000-agent tree fits)
MAX_AGENTS = 100_000
MAX_SAMPLES = 10_000_000          # stored samples t_final / output.dt + 1
MAX_STORED = 500_000_000          # stored doubles: samples x (state + signals), ~4 GB
MAX_STEPS = 10 ** 9               # a fixed-step run's steps t_final / dt
MAX_CHUNK_STEPS = 10 ** 8         # integrator.max_steps: steps of one output chunk
TOP = {"name", "description", "system", "edges", "inject", "gains", "limits", "reference",
       "estimates", "integrator", "output", "metrics", "flight", "agents", "allow_unphysical"}
# The keys without a default, all reported at once when absent (docs/runtime.md "Scenario keys").
REQUIRED = ("system", "edges", "agents", "gains.k_p", "gains.k_v", "gains.Q", "gains.S",
            "limits.tau_max", "limits.delta", "limits.mu", "output.t_final")
SECTIONS = {
    "gains": {"k_p", "k_v", "Q", "S", "Lambda"},
    "limits": {"tau_max", "delta", "mu"},
    "reference": {"amplitude", "omega", "phase", "offset", "r_mode", "q0", "qd0"},
    "estimates": {"init", "fraction", "structure", "allow_unproved"},
    "integrator": {"method", "rtol", "atol", "h0", "dt", "hmin", "hmax", "max_steps"},
    "output": {"t_final", "dt", "chunk", "estimates_every", "buffer_mb"},
    "metrics": {"window"},
    "flight": {"rate_hz", "substeps"},
}
MAX_RATE_HZ = 1e7                 # flight.rate_hz: control periods of at least 0.1 us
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
    Q: float
    S: float
    Lambda: np.ndarray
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
    structure: str
    unproved: tuple[str, ...]        # required checks failing under structure (opted in)
    method: str
    rtol: float
    atol: float
    h0: float
    dt: float
    hmin: float
    hmax: float                      # 0: unbounded
    max_steps: int
    t_final: float
    dt_out: float
    chunk: float
    estimates_every: int = 1         # streamed runs: estimates stored every k-th sample
    buffer_mb: float = 256.0         # streamed runs: memory for one chunk of samples, MB
    window: float = 10.0             # s, metrics window at the end of the run
    rate_hz: float = 1000.0          # flight loop (issue 22): control rate, Hz
    substeps: int = 4                # flight loop: RK4 steps of the plants per control period
    description: str = ""
    raw: dict[str, Any] = field(default_factory=dict)
    unphysical: tuple[int, ...] = ()  # agents run with non-physical inertias (allow_unphysical)

    def check_in_memory(self) -> None:
        """SizeLimitError unless the run's samples fit in memory (``simulate`` keeps them all;
        a streamed run, ``runtime.stream``, keeps one buffer of ``output.buffer_mb``)."""
        sysi, n = self.system, self.system.n
        state = 2 * n + sum(2 * n + (sysi.n_leader if a.leader else sysi.n_follower)
                            for a in self.agents)
        stored = self.n_samples * (state + 2 * n + 4 * n * len(self.agents))
        if stored > MAX_STORED:
            raise SizeLimitError(self.name, "output.dt", f"{stored:.3g} stored values (samples "
                                 f"x state); at most {MAX_STORED:.3g} in memory (raise "
                                 "output.dt, shorten t_final, or stream the run to disk: "
                                 "elsync simulate --stream)")

    def agent(self, aid: int) -> Agent:
        """The agent with id ``aid``."""
        return next(a for a in self.agents if a.id == aid)

    @property
    def n_samples(self) -> int:
        """Stored samples K = t_final / output.dt + 1."""
        return int(round(self.t_final / self.dt_out)) + 1


def known() -> list[str]:
    """Names of the shipped scenarios (file stems in ``scenarios/``)."""
    return sorted(p.stem for p in SCENARIOS.glob("*.toml"))


def resolve_file(name_or_path: str) -> Path:
    """A scenario name (``paper_mu1``) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.is_file():
        return p
    if p.suffix == ".toml" or "/" in name_or_path or "\\" in name_or_path:
        why = "is a folder, not a TOML file" if p.is_dir() else "not found"
        raise ScenarioFileError(name_or_path, why, known())
    if F.NAME.fullmatch(name_or_path) is None:
        raise UnknownScenarioError(name_or_path, known())
    cand = SCENARIOS / f"{name_or_path}.toml"
    if not cand.is_file():
        raise UnknownScenarioError(name_or_path, known())
    return cand


def parse(path: Path, sc: str) -> dict[str, Any]:
    """Bytes -> TOML table; typed errors for unreadable, oversized, non-UTF-8, deep, bad TOML."""
    try:
        with path.open("rb") as f:
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError(sc, "file", f"cannot read {str(path)!r}: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise SizeLimitError(sc, "file", f"larger than {MAX_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(sc, "file", f"not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(sc, "file", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise SizeLimitError(sc, "file", "nested too deeply") from None


def load(name_or_path: str, overrides: dict[str, Any] | None = None,
         generated: Path | None = None) -> Scenario:
    """Read and validate a scenario; ``overrides`` are merged per section (tests, benchmarks);
    ``generated``: the system folder (else resolved from the scenario's ``system``)."""
    path = resolve_file(name_or_path)
    raw = parse(path, path.stem)
    for k, v in (overrides or {}).items():
        if isinstance(v, dict) and isinstance(raw.get(k), dict):
            raw[k] = {**raw[k], **v}
        else:
            raw[k] = v
    return from_dict(raw, raw.get("name", path.stem), generated=generated,
                     base=path.resolve().parent)


def _unphysical(sc: str, sysi: SystemInfo, agents: list[Agent]) -> list[tuple[int, str]]:
    """(agent id, why) of every agent of a rigid-body attitude system (M = diag(J) over three
    principal moments) whose moments break the triangle inequality J_i <= J_j + J_k."""
    if sysi.n != 3 or not sysi.diag_inertia:
        return []
    out = []
    for a in agents:
        J = [float(x) for x in a.params[:3]]
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            if J[i] > (J[j] + J[k]) * (1 + 1e-12):
                out.append((a.id, f"principal moments {J}: J_{i + 1} = {J[i]:g} > J_{j + 1} + "
                            f"J_{k + 1} = {J[j] + J[k]:g}"))
                break
    return out


def _agents(sc: str, raw: dict) -> tuple[list[dict], list[int]]:
    agents_raw = raw.get("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        raise ScenarioError(sc, "agents", "at least one [[agents]] entry is required")
    if len(agents_raw) > MAX_AGENTS:
        raise SizeLimitError(sc, "agents", f"{len(agents_raw)} agents; at most {MAX_AGENTS}")
    ids: list[int] = []
    seen: set[int] = set()
    for k, a in enumerate(agents_raw):
        F.table(sc, f"agents[{k}]", a, AGENT_KEYS)
        aid = a.get("id")
        if isinstance(aid, bool) or not isinstance(aid, int) or not 0 < aid < 2 ** 62:
            raise ScenarioError(sc, f"agents[{k}].id", "a positive integer is required")
        if aid in seen:
            raise ScenarioError(sc, f"agents[{k}].id", f"duplicate agent id {aid}")
        seen.add(aid)
        ids.append(aid)
    return agents_raw, ids


def _leaders_only(sc: str, sysi: SystemInfo, edges: list) -> None:
    """A leaders-only library admits only edges from node 0 (a validated tree): else
    LeadersOnlyError naming the first follower edge and the missing regressors."""
    for k, (a, b) in enumerate(edges):
        if a != 0:
            raise LeadersOnlyError(sc, f"edges[{k}] = [{a}, {b}]", list(sysi.follower_missing),
                                   sysi.follower_reason)


def flight_settings(sc: str, fl: dict[str, Any], t_final: float,
                    dt_out: float) -> tuple[float, int]:
    """[flight]: the control rate (whole periods in t_final and in output.dt) and the plants'
    RK4 steps per period. Checked at load when the scenario has a [flight] table, and by the
    flight loop before it runs (a continuous-time run does not need whole periods)."""
    rate = F.positive(sc, "flight.rate_hz", fl.get("rate_hz"), 1000.0)
    if rate > MAX_RATE_HZ:
        raise ParameterError(sc, "flight.rate_hz", f"at most {MAX_RATE_HZ:.0e} Hz, got {rate}")
    for item, span in (("output.t_final", t_final), ("output.dt", dt_out)):
        k = round(span * rate)
        if k < 1 or abs(k - span * rate) > 1e-9 * max(1.0, span * rate):
            raise ParameterError(sc, "flight.rate_hz", f"{item} = {span} s is not a whole "
                                 f"number of control periods 1/{rate} s")
    if t_final * rate > MAX_STEPS:
        raise SizeLimitError(sc, "flight.rate_hz", f"t_final x rate_hz above {MAX_STEPS:.0e}")
    return rate, F.integer(sc, "flight.substeps", fl.get("substeps"), 4, 1, 1000)


def missing_keys(raw: dict[str, Any]) -> list[str]:
    """The :data:`REQUIRED` keys ``raw`` lacks (``[[agents]]`` counts when it has an entry)."""
    out = []
    for key in REQUIRED:
        sec, _, sub = key.partition(".")
        have = raw.get(sec)
        if sub:
            have = have.get(sub) if isinstance(have, dict) else None
        if have is None or (key == "agents" and not have):
            out.append(key)
    return out


def from_dict(raw: dict[str, Any], name: str, generated: Path | None = None,
              base: Path | None = None) -> Scenario:
    """Validate a parsed scenario table (see :func:`load`). ``name``: a plain name
    ``[A-Za-z0-9_-]+``; ``generated``: the system folder (else from ``system``)."""
    sc = F.plain_name("scenario", "name", name)
    F.table(sc, "", raw, TOP)
    raw = dict(raw)
    for sec, keys in SECTIONS.items():
        raw[sec] = F.table(sc, sec, raw.get(sec, {}), keys)
    absent = [k for k in missing_keys(raw) if not (k == "system" and generated is not None)]
    if absent:
        raise ScenarioError(sc, ", ".join(absent), "required and missing (every required key: "
                            f"{', '.join(REQUIRED)}; `elsync scenario new SYSTEM` writes a "
                            "scenario with all of them)")
    sysi = load_system(resolve(raw.get("system"), generated, base))
    n = sysi.n
    g, lim, ref = raw["gains"], raw["limits"], raw["reference"]
    est, integ, out = raw["estimates"], raw["integrator"], raw["output"]
    agents_raw, ids = _agents(sc, raw)
    edges = raw.get("edges")
    if not isinstance(edges, list):
        raise ScenarioError(sc, "edges", "required: a list of [from, to] pairs")
    if len(edges) > MAX_AGENTS:
        raise SizeLimitError(sc, "edges", f"{len(edges)} edges; at most {MAX_AGENTS}")
    pred, order = tree(sc, edges, ids)
    if sysi.leaders_only:
        _leaders_only(sc, sysi, edges)
    lam = F.vec(sc, "gains.Lambda", g.get("Lambda"), n, 1.0)
    for i, x in enumerate(lam):
        F.positive(sc, f"gains.Lambda[{i}]", x)
    why = lambda_violation(sysi.lambda_form, lam.tolist())
    if why:
        raise GainFormError(sc, "gains.Lambda", why)
    tau_max = F.vec(sc, "limits.tau_max", lim.get("tau_max"), n, cls=LimitError)
    delta = F.vec(sc, "limits.delta", lim.get("delta"), n, cls=LimitError)
    mu = F.num(sc, "limits.mu", lim.get("mu"), cls=LimitError)
    for i in range(n):
        if not tau_max[i] > 0:
            raise LimitError(sc, "limits.tau_max", f"must be > 0, got {tau_max[i]}")
        if not delta[i] > 0:
            raise LimitError(sc, "limits.delta", f"must be > 0, got {delta[i]}")
        if not delta[i] < tau_max[i]:
            raise LimitError(sc, "limits.delta", f"must be < tau_max ({tau_max[i]}), "
                             f"got {delta[i]}")
    if not mu >= 0:
        raise LimitError(sc, "limits.mu", f"must be finite and >= 0, got {mu}")
    structure = est.get("structure", sysi.default_structure)
    if not isinstance(structure, str) or structure not in sysi.structures:
        raise StructureError(sc, F.short(structure), list(sysi.structures))
    allow_unproved = F.boolean(sc, "estimates.allow_unproved", est.get("allow_unproved"), False)
    unproved = sysi.unproved_checks(structure)
    if unproved and not allow_unproved:
        raise UnprovedStructureError(sc, structure, list(unproved))
    agents = []
    for a in agents_raw:
        item = f"agent {a['id']}"
        p = agent_params(sc, sysi, a, item)
        q0 = F.vec(sc, f"{item}.q0", a.get("q0"), n, 0.0)
        qd0 = F.vec(sc, f"{item}.qd0", a.get("qd0"), n, 0.0)
        if not positive_definite(sysi.mass_matrix(p, q0)):
            raise InertiaError(sc, item, "M(p, q0) is not positive definite at these "
                               "parameters")
        agents.append(Agent(a["id"], pred[a["id"]], p, q0, qd0))
    agents.sort(key=lambda x: x.id)
    unphysical = _unphysical(sc, sysi, agents)
    allowed = F.boolean(sc, "allow_unphysical", raw.get("allow_unphysical"), False)
    if unphysical and not allowed:
        aid, why = unphysical[0]
        raise InertiaError(sc, f"agent {aid}", f"{why}; no rigid body has these principal "
                           "moments (set allow_unphysical = true to run them anyway; recorded)")
    t_final = F.positive(sc, "output.t_final", out.get("t_final"))
    dt_out = F.positive(sc, "output.dt", out.get("dt"), 0.01)
    if dt_out > t_final:
        raise ParameterError(sc, "output.dt", f"must be <= t_final ({t_final}), got {dt_out}")
    k_samples = t_final / dt_out + 1
    if k_samples > MAX_SAMPLES:
        raise SizeLimitError(sc, "output.dt", f"t_final / dt = {t_final / dt_out:.3g} samples; "
                             f"at most {MAX_SAMPLES} (raise output.dt)")
    hmin = F.positive(sc, "integrator.hmin", integ.get("hmin"), 1e-12)
    if hmin < t_final * 2.0 ** -52:  # t + h == t: such a step cannot advance the run
        raise ParameterError(sc, "integrator.hmin", f"{hmin!r} is below the resolution of t "
                             f"at t_final = {t_final} ({t_final * 2.0 ** -52:.3g})")
    hmax = F.positive(sc, "integrator.hmax", integ.get("hmax"), t_final)
    if not hmin < hmax:
        raise ParameterError(sc, "integrator.hmin", f"must be < hmax ({hmax}), got {hmin}")
    h0 = F.positive(sc, "integrator.h0", integ.get("h0"), min(1e-5, hmax))
    dt = F.positive(sc, "integrator.dt", integ.get("dt"), 1e-4)
    method = F.choice(sc, "integrator.method", integ.get("method"), integrators.names()[0],
                      integrators.names())
    if not integrators.adaptive(method) and t_final / dt > MAX_STEPS:
        raise SizeLimitError(sc, "integrator.dt", f"t_final / dt above {MAX_STEPS:.0e} steps")
    window = F.positive(sc, "metrics.window", raw["metrics"].get("window"), min(10.0, t_final))
    if window > t_final:
        raise ParameterError(sc, "metrics.window", f"must be <= t_final ({t_final})")
    rate_hz, substeps = (flight_settings(sc, raw["flight"], t_final, dt_out) if raw["flight"]
                         else (1000.0, 4))
    return Scenario(
        name=sc, system=sysi, agents=agents, order=order, rate_hz=rate_hz, substeps=substeps,
        inject=F.boolean(sc, "inject", raw.get("inject"), True),
        k_p=F.positive(sc, "gains.k_p", g.get("k_p")),
        k_v=F.positive(sc, "gains.k_v", g.get("k_v")),
        Q=F.positive(sc, "gains.Q", g.get("Q")),
        S=F.positive(sc, "gains.S", g.get("S")),
        Lambda=lam, tau_max=tau_max, delta=delta, mu=mu,
        amplitude=F.vec(sc, "reference.amplitude", ref.get("amplitude"), n, 0.0),
        omega=F.vec(sc, "reference.omega", ref.get("omega"), n, 0.0),
        phase=F.vec(sc, "reference.phase", ref.get("phase"), n, 0.0),
        offset=F.vec(sc, "reference.offset", ref.get("offset"), n, 0.0),
        r_mode=F.choice(sc, "reference.r_mode", ref.get("r_mode"), "paper",
                        ("paper", "consistent")),
        ref_q0=F.vec(sc, "reference.q0", ref.get("q0"), n, 0.0),
        ref_qd0=F.vec(sc, "reference.qd0", ref.get("qd0"), n, 0.0),
        est_init=F.choice(sc, "estimates.init", est.get("init"), "zero",
                          ("zero", "truth_fraction")),
        fraction=F.num(sc, "estimates.fraction", est.get("fraction"), 0.0),
        structure=structure, unproved=unproved, method=method,
        rtol=F.positive(sc, "integrator.rtol", integ.get("rtol"), 1e-6),
        atol=F.positive(sc, "integrator.atol", integ.get("atol"), 1e-9),
        h0=h0, dt=dt, hmin=hmin, hmax=hmax if "hmax" in integ else 0.0,
        max_steps=F.integer(sc, "integrator.max_steps", integ.get("max_steps"), 10_000_000, 1,
                            MAX_CHUNK_STEPS),
        t_final=t_final, dt_out=dt_out,
        chunk=F.positive(sc, "output.chunk", out.get("chunk"), 1.0), window=window,
        estimates_every=F.integer(sc, "output.estimates_every", out.get("estimates_every"), 1,
                                  1, MAX_SAMPLES),
        buffer_mb=F.positive(sc, "output.buffer_mb", out.get("buffer_mb"), 256.0),
        description=F.string(sc, "description", raw.get("description"), ""), raw=raw,
        unphysical=tuple(aid for aid, _ in unphysical))
