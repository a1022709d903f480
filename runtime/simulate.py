"""Run a scenario through the C runtime, in chunks (cheap progress bar and logging).

Shapes below: K samples, N agents (sorted by id), n dof, D state size.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import integrators, native
from .scenario import SECTIONS, Agent, Scenario

log = logging.getLogger("runtime")


@dataclass
class Layout:
    """Where each agent lives in the state vector y (D,) and in the signal vector (S,)."""

    n: int
    ids: list[int]
    pred: list[int]
    leader: list[bool]
    off: list[int]       # start of agent k's block in y
    est_len: list[int]
    state_size: int

    def agent_slice(self, k: int) -> slice:
        """Slice of agent k (index into ids) in y: q, qd, estimates."""
        return slice(self.off[k], self.off[k] + 2 * self.n + self.est_len[k])


def tree_order(sc: Scenario) -> list[int]:
    """Agent ids in tree order: each leader's subtree (the leader, then its successors in
    ``sc.order``) together, the subtrees in the order of their leaders in ``sc.order``."""
    by_id = {a.id: a for a in sc.agents}
    root: dict[int, int] = {}
    for aid in sc.order:
        a = by_id[aid]
        root[aid] = aid if a.leader else root[a.pred]
    pos = {aid: i for i, aid in enumerate(sc.order)}
    return sorted(sc.order, key=lambda aid: (pos[root[aid]], pos[aid]))


def layout(sc: Scenario) -> Layout:
    """State layout of a scenario (the one home of the offsets: the C runtime receives them and
    checks them; the oracle and the stored results read them). Node 0, then the agents' blocks
    in tree order (:func:`tree_order`: the C runtime steps one subtree at a time, and its part
    of the state is then contiguous); lists are indexed like ``sc.agents`` (by id)."""
    n = sc.system.n
    lens = [sc.system.n_leader if a.leader else sc.system.n_follower for a in sc.agents]
    k_of = {a.id: k for k, a in enumerate(sc.agents)}
    off, pos = [0] * len(sc.agents), 2 * n
    for aid in tree_order(sc):
        k = k_of[aid]
        off[k] = pos
        pos += 2 * n + lens[k]
    return Layout(n, [a.id for a in sc.agents], [a.pred for a in sc.agents],
                  [a.leader for a in sc.agents], off, lens, pos)


def initial_state(sc: Scenario) -> np.ndarray:
    """y(0) (D,): reference, then per agent q0, qd0, estimates (zero or a fraction of truth);
    each leader's hedged reference copy starts at the reference's initial state."""
    lay = layout(sc)
    n, y = lay.n, np.zeros(lay.state_size)
    y[:n], y[n:2 * n] = sc.ref_q0, sc.ref_qd0
    for k, a in enumerate(sc.agents):
        o = lay.off[k]
        y[o:o + n], y[o + n:o + 2 * n] = a.q0, a.qd0
        blk = y[o + 2 * n:o + 2 * n + lay.est_len[k]]
        if sc.est_init == "truth_fraction":
            pp = None if a.leader else sc.agent(a.pred).params
            blk[:] = sc.fraction * sc.system.true_estimates(a.leader, a.params, a.q0, pp)
        if a.leader:
            sl = sc.system.offsets(True)
            blk[sl["qm"]], blk[sl["qdm"]] = sc.ref_q0, sc.ref_qd0
    return y


# The members of the library's gains and limits structs this runtime can fill (layout.json
# "gains", "limits" give the members and their order): the scenario's [gains]/[limits] key of the
# same name (a Scenario field), or m_min (per agent). A name means the same quantity in TOML, here,
# in the kernels and in C (tests/test_closed_sets.py::test_one_name_per_quantity).
ROW_MEMBERS = frozenset(SECTIONS["gains"] | SECTIONS["limits"] | {"m_min"})


def _row_value(sc: Scenario, a: Agent, name: str) -> object:
    """The value of gain row member ``name`` for agent ``a``: the scenario field of that name
    (one name per quantity, TOML key = layout.json name = C member), except ``m_min``, per agent:
    the smallest eigenvalue of its M at q0 (for the step bound)."""
    if name == "m_min":
        return float(np.linalg.eigvalsh(sc.system.mass_matrix(a.params, a.q0)).min())
    return getattr(sc, name)


def gain_rows(sc: Scenario) -> np.ndarray:
    """(N+1, n_gains): per agent (row 0 unused) the library's gains then limits members in
    layout.json order (``SystemInfo.gain_row``), each of its declared size."""
    row = sc.system.gain_row
    rows = np.zeros((len(sc.agents) + 1, sum(size for _, size in row)))
    for k, a in enumerate(sc.agents, start=1):
        rows[k] = np.concatenate([np.broadcast_to(np.asarray(_row_value(sc, a, name), float),
                                                  (size,)) for name, size in row])
    return rows


def config(sc: Scenario) -> dict:
    """Every els_config field of ``sc`` (csrc/config.def), by name."""
    idx = {a.id: k + 1 for k, a in enumerate(sc.agents)}
    pred = np.zeros(len(sc.agents) + 1, dtype=np.int32)
    params = np.zeros((len(sc.agents) + 1, len(sc.system.params)))
    for k, a in enumerate(sc.agents, start=1):
        pred[k] = 0 if a.leader else idx[a.pred]
        params[k] = a.params
    gains = gain_rows(sc)
    fixed = not integrators.adaptive(sc.method)
    off = np.zeros(len(sc.agents) + 1, dtype=np.int32)
    off[1:] = layout(sc).off
    return {"n_agents": len(sc.agents), "pred": pred,
            "order": np.array([idx[a] for a in sc.order], dtype=np.int32), "off": off,
            "n_params": params.shape[1], "params": params, "n_gains": gains.shape[1],
            "gains": gains, "ref": ref_vector(sc), "inject": int(sc.inject),
            "integrator": integrators.code(sc.method), "rtol": sc.rtol, "atol": sc.atol,
            "h0": sc.dt if fixed else sc.h0, "hmin": sc.hmin,
            "hmax": sc.dt if fixed else sc.hmax, "max_steps": sc.max_steps,
            "structure": sc.system.structures.index(sc.structure)}


def ref_vector(sc: Scenario) -> np.ndarray:
    """(1 + 4n,): r mode, amplitude, omega, phase, offset."""
    return np.concatenate([[1.0 if sc.r_mode == "consistent" else 0.0], sc.amplitude, sc.omega,
                           sc.phase, sc.offset])


@dataclass
class Result:
    """Sampled trajectories. t (K,); y (K, D); sig (K, 2n + 4nN): q_d, r, then per agent
    tau_ad, tau_c, tau, u (plant input incl. injection); peaks (N, 5) over every accepted step:
    max|tau_ad|, max|tau_c|, max|tau|, max|u|, time with any |tau_c| > tau_max (s). ``extra``:
    values derived from the samples, computed once (runtime.metrics.scan keeps its pass there);
    the arrays are not to be modified after the run."""

    scenario: Scenario
    layout: Layout
    t: np.ndarray
    y: np.ndarray
    sig: np.ndarray
    peaks: np.ndarray
    stats: dict[str, int]
    wall_s: float
    integrator: str
    extra: dict = field(default_factory=dict)

    def agent_q(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of agent index k, each (K, n)."""
        o, n = self.layout.off[k], self.layout.n
        return self.y[:, o:o + n], self.y[:, o + n:o + 2 * n]

    def estimates(self, k: int) -> np.ndarray:
        """(K, L) estimate block of agent index k (leaders include the reference copy)."""
        o, n = self.layout.off[k], self.layout.n
        return self.y[:, o + 2 * n:o + 2 * n + self.layout.est_len[k]]

    def hedged(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(q_m, qd_m) of leader index k, each (K, n)."""
        sl = self.scenario.system.offsets(True)
        est = self.estimates(k)
        return est[:, sl["qm"]], est[:, sl["qdm"]]

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """Unhedged reference (q_0, qd_0), each (K, n)."""
        n = self.layout.n
        return self.y[:, :n], self.y[:, n:2 * n]

    def signal(self, name: str, k: int) -> np.ndarray:
        """(K, n) signal ``name`` in {tau_ad, tau_c, tau, u} of agent index k."""
        n = self.layout.n
        j = ("tau_ad", "tau_c", "tau", "u").index(name)
        o = 2 * n + 4 * n * k + j * n
        return self.sig[:, o:o + n]


def describe_integrator(sc: Scenario) -> str:
    """Human-readable integrator name with its settings (printed next to every figure)."""
    name = {"rk4": "RK4", "dopri5": "Dormand-Prince 5(4)"}.get(sc.method, sc.method)
    if not integrators.adaptive(sc.method):
        return f"{name} fixed step dt = {sc.dt:g} s"
    return f"{name} adaptive, rtol = {sc.rtol:g}, atol = {sc.atol:g}"


def simulate(sc: Scenario, quiet: bool = True, progress: bool | None = None,
             checked: bool = False) -> Result:
    """Integrate ``sc`` from 0 to t_final in the C runtime; deterministic. ``checked``: take the
    checked public API at every evaluation (off: the unchecked fast path, same bits). Keeps
    every sample in memory (SizeLimitError beyond that bound: ``runtime.stream`` writes a run
    to disk in chunks instead)."""
    sc.check_in_memory()
    lib = native.load(sc.system.name, sc.system.folder)
    lay = layout(sc)
    net = native.Network(lib, config(sc))
    if checked:
        net.set_checked(True)
    K = int(round(sc.t_final / sc.dt_out)) + 1
    t_s = np.arange(K) * sc.dt_out
    y = initial_state(sc)
    Y = np.empty((K, net.state_size))
    S = np.empty((K, net.signal_size))
    t0 = time.perf_counter()
    Y[0] = y
    S[0] = net.eval(0.0, y)[1]
    per = max(1, int(round(sc.chunk / sc.dt_out)))
    bar = None
    if progress is None:
        progress = not quiet and sys.stderr.isatty()
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=K - 1, unit="sample", desc=sc.name, leave=False)
    t, k = 0.0, 1
    debug = log.isEnabledFor(logging.DEBUG)
    try:
        while k < K:
            j = min(K, k + per)
            t = net.run(y, t, t_s[k:j], Y[k:j], S[k:j])
            if bar is not None:
                bar.update(j - k)
            if debug:  # the arguments cost a C call each: only when someone listens
                log.debug("t = %.3f s, h = %.3g s, %s", t, net.step_size(), net.stats())
            k = j
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    res = Result(sc, lay, t_s, Y, S, net.peaks(), net.stats(), wall, describe_integrator(sc))
    net.close()
    return res
