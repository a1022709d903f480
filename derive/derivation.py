"""The derivation of one system: dynamics, regressors and every named symbolic check.

A pure function of the system spec: ``derive(spec) -> Derivation``. Agent symbols: the system's own
(leader proofs, M/C/G regressors), and two copies suffixed ``_i`` (leader) and ``_j`` (follower)
for the cross-agent regressors and Proposition 2 / Theorem 2.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import sympy as sp

from . import budget as time_budget
from . import checks as checks_registry
from .exact.algebra import Decision, decide_matrix_zero
from .mechanics.agent import Agent, agent, cross_terms
from .mechanics.lagrange import Dynamics, dynamics
from .mechanics.model import SystemSpec
from .proofs import cross_form, cross_proof, lyapunov
from .regressors import structure as st
from .regressors.regressor import Regressor, not_separable, product_pole_certificate, try_factorize

# The registry (derive.checks) is the one home of the check names and their properties.
REQUIRED = checks_registry.REQUIRED
STRUCTURE_CHECKS = checks_registry.STRUCTURE_CHECKS
# Above this size (count_ops of M times that of adj M) cross-agent forms are not expanded.
CROSS_EXPANSION_BUDGET = 2_000_000
# Theorem 2's closed loop is formed only when the cross-agent phi hold at most this many terms
# expanded, in all: the MRP spacecraft's (about 330 000, formed in the ring by
# derive.proofs.cross_form) made the follower's Lyapunov identity grow past 24 GB before its
# term-product budget stopped it. Over it Theorem 2 is decided from its weight part (as without the
# forms).
THEOREM_2_PHI_BUDGET = 20_000


@dataclass(frozen=True)
class Check:
    """A named check: holds True/False/None (undecided), residual expression, parts, timing."""

    name: str
    decision: Decision
    parts: dict[str, Decision] = field(default_factory=dict)
    seconds: float = 0.0
    note: str = ""

    @property
    def holds(self) -> bool | None:
        """True: proved; False: refuted (exact witness or non-zero normal form); None: undecided."""
        return self.decision.holds


@dataclass(frozen=True)
class Derivation:
    """Everything derived for one system.

    Attributes:
        dynamics: M, C, G in the system's own symbols.
        leader, follower: the agent copies (suffix _i, _j) used by cross-agent terms.
        regressors: "M", "C", "G" (own symbols) and "M2M1", "M2M1C1", "M2M1G1" (i, j symbols).
        checks: name -> Check, in a fixed order; the structure-dependent ones
            (:data:`STRUCTURE_CHECKS`) for the default structure
            ``derive.regressors.structure.DEFAULT``.
        structures: structure name -> {name -> Check} of the :data:`STRUCTURE_CHECKS` under that
            estimate structure (``structures[DEFAULT][n] is checks[n]``).
    """

    spec: SystemSpec
    dynamics: Dynamics
    own: Agent
    leader: Agent
    follower: Agent
    regressors: dict[str, Regressor]
    checks: dict[str, Check]
    seconds: float
    structures: dict[str, dict[str, Check]] = field(default_factory=dict)

    def follower_regressors(self) -> dict[str, Regressor]:
        """M, C, G regressors in the follower's (_j) symbols plus the cross-agent ones."""
        return follower_regressors(self.regressors, self.follower)

    def check(self, name: str, structure: str | None = None) -> Check:
        """The check ``name`` under ``structure`` (default: the default structure).

        Raises:
            UnknownStructureError: unknown structure name. KeyError: unknown check.
        """
        if structure is None or name not in STRUCTURE_CHECKS:
            if structure is not None:
                st.check(structure)
            return self.checks[name]
        return self.structures[st.check(structure)][name]

    def failed(
        self, names: tuple[str, ...] | None = None, structure: str | None = None
    ) -> list[str]:
        """Names of the given checks (default: the required ones) that do not hold under
        ``structure`` (default: the default structure, i.e. ``checks``)."""
        return [n for n in (names or REQUIRED) if self.check(n, structure).holds is not True]


def follower_regressors(regs: dict[str, Regressor], follower: Agent) -> dict[str, Regressor]:
    """The system's M, C, G regressors renamed to the follower's (_j) symbols, plus the
    cross-agent ones (already in leader and follower symbols)."""
    ren = follower.renaming
    out = {}
    for name in ("M", "C", "G"):
        r = regs[name]
        assert r.Theta is not None and r.phi is not None  # own regressors that exist
        out[name] = Regressor(
            r.name,
            r.exists,
            tuple(t.xreplace(ren) for t in r.theta),
            sp.ImmutableMatrix(r.Theta.xreplace(ren)),
            sp.ImmutableMatrix(r.phi.xreplace(ren)),
            r.mask,
            r.reason,
        )
    out.update({k: regs[k] for k in ("M2M1", "M2M1C1", "M2M1G1")})
    return out


class _Rows:
    """Entries of (M_j A) X computed one at a time (row r of M_j A once): a certificate usually
    needs the first entry only, not the whole (large) product."""

    def __init__(self, Mj: sp.MatrixBase, A: sp.MatrixBase) -> None:
        self.Mj, self.A = sp.Matrix(Mj), sp.Matrix(A)
        self._rows: dict[int, sp.Matrix] = {}

    def entry(self, r: int, X: sp.MatrixBase, c: int) -> sp.Expr:
        """((M_j A) X)[r, c]."""
        if r not in self._rows:
            self._rows[r] = self.Mj[r, :] * self.A
        return (self._rows[r] * sp.Matrix(X)[:, c])[0, 0]


def _cross_regressors(
    leader: Agent, follower: Agent
) -> tuple[dict[str, Regressor], dict[str, Callable[[], Decision]]]:
    """M2M1, M2M1C1, M2M1G1 and the checks ``regressor_<name>`` of each: existence decided
    first at exact points (:func:`derive.regressors.regressor.not_separable`); when det M_i is a
    parameter monomial times a state factor, formed in the ring (:mod:`derive.proofs.cross_form`,
    under its work budget); otherwise expanded in SymPy (:func:`derive.mechanics.agent.cross_terms`)
    only within ``CROSS_EXPANSION_BUDGET``."""
    params = leader.parameters + follower.parameters
    A, d = leader.inverse()

    def checks(regs: dict[str, Regressor], cross: dict | None) -> dict:
        def one(k: str) -> Callable[[], Decision]:
            E = cross[k] if cross is not None and regs[k].phi is not None else None
            return lambda: regressor_check(regs[k], E)
        return {k: one(k) for k in regs}
    obstruction = not_separable(d, leader.parameters)
    if obstruction is not None:
        out = {"M2M1": Regressor("M2M1", False, reason=f"M2M1: no finite form: {obstruction}")}
        rows = _Rows(follower.M, A)
        for k, X in (("M2M1C1", leader.C), ("M2M1G1", leader.G)):
            why = None
            zero = True
            X = sp.Matrix(X)
            for idx in range(follower.M.rows * X.cols):
                r, c = divmod(idx, X.cols)
                if X[:, c].is_zero_matrix:
                    continue
                factors = [sp.Matrix(follower.M[r, :]), sp.Matrix(A), X[:, c]]
                why, seen = product_pole_certificate(factors, d, leader.parameters)
                if not seen and rows.entry(r, X, c) == 0:
                    continue  # zero at the points: the entry itself decides
                zero = False
                if why:
                    why = f"entry {(r, c)}: {why}"
                    break
            if zero:
                out[k] = try_factorize(k, sp.zeros(follower.M.rows, X.cols), params)
            elif why:
                out[k] = Regressor(k, False, reason=f"{k}: no finite form: {why}")
            else:
                out[k] = Regressor(
                    k,
                    False,
                    reason=f"{k}: undecided: no pole certificate at 2 exact points per parameter "
                    "(M2M1 has no finite form, so the follower law cannot be built anyway)",
                    decided=False,
                )
        return out, checks(out, None)
    ring = cross_form.forms(leader, follower)
    if ring is not None:
        return ring.regressors, cross_proof.proofs(ring, leader, follower)
    size = max(sp.count_ops(follower.M), 1) * max(sp.count_ops(A), 1)
    if size > CROSS_EXPANSION_BUDGET:
        why = (
            f"det M_i = {d} separates (at exact points); Theta* phi not expanded "
            f"(size {size} over the budget {CROSS_EXPANSION_BUDGET})"
        )
        out = {k: Regressor(k, True, reason=why) for k in ("M2M1", "M2M1C1", "M2M1G1")}
        return out, checks(out, None)
    cross = cross_terms(leader, follower)
    out = {k: try_factorize(k, E, params) for k, E in cross.items()}
    return out, checks(out, cross)


def regressor_check(reg: Regressor, E: sp.MatrixBase | None) -> Decision:
    if not reg.decided:
        return Decision(None, None, why=reg.reason or "existence undecided")
    if not reg.exists:
        return Decision(False, None, why=reg.reason or "no finite linear-in-parameters form")
    if reg.phi is None or E is None:
        return Decision(None, None, why=reg.reason or "form exists but was not expanded")
    return decide_matrix_zero(sp.Matrix(reg.Theta) * sp.Matrix(reg.phi) - sp.Matrix(E))


CROSS = ("M2M1", "M2M1C1", "M2M1G1")


def _budgeted(budget: time_budget.Budget, what: str, fn: Callable[[], object]) -> object:
    """``fn()`` within the time budget, else the undecided :class:`Decision` naming it."""
    if budget.spent():
        return Decision(None, None, why=budget.not_attempted(what),
                        budget=budget.record(0.0))
    seconds = budget.seconds_for_next()
    try:
        with time_budget.limit(seconds):
            return fn()
    except time_budget.OverBudget:
        return Decision(None, None, why=budget.reason(what, seconds),
                        budget=budget.record(seconds))


def derive(
    spec: SystemSpec,
    progress: Callable[[str], None] | None = None,
    budget: time_budget.Budget | None = None,
) -> Derivation:
    """Derive dynamics, regressors and all checks of ``spec`` (pure; may take seconds).

    Each check runs within ``budget`` (default: :class:`derive.budget.Budget` from the
    environment); one over it is undecided, its reason naming the budget.

    Raises:
        NotLinearInParametersError, SystemDefinitionError, NotPositiveDefiniteError.
    """
    t0 = time.perf_counter()
    say = progress or (lambda _msg: None)
    budget = budget or time_budget.Budget()
    say("dynamics")
    dyn = dynamics(spec)
    own, leader, follower = agent(dyn, ""), agent(dyn, "i"), agent(dyn, "j")
    checks: dict[str, Check] = {}

    def run(name: str, fn: Callable[[], Decision | lyapunov.TheoremResult], note: str = "") -> None:
        say(name)
        t = time.perf_counter()
        out = _budgeted(budget, name, fn)
        if isinstance(out, lyapunov.TheoremResult):
            checks[name] = Check(name, out.decision, out.parts, time.perf_counter() - t, note)
        else:
            assert isinstance(out, Decision)
            checks[name] = Check(name, out, {}, time.perf_counter() - t, note)

    def load() -> tuple[dict[str, Regressor], dict]:
        say("regressors")
        regs = {
            k: try_factorize(k, E, spec.parameters)
            for k, E in (("M", dyn.M), ("C", dyn.C), ("G", dyn.G))
        }
        formed = _budgeted(budget, "the cross-agent regressors",
                           lambda: _cross_regressors(leader, follower))
        if isinstance(formed, Decision):  # over the budget: undecided, as the report knows them
            over = {k: Regressor(k, False, reason=f"{k}: undecided: {formed.why}", decided=False)
                    for k in CROSS}
            regs.update(over)
            return regs, {k: functools.partial(regressor_check, over[k], None) for k in CROSS}
        assert isinstance(formed, tuple)
        regs.update(formed[0])
        return regs, formed[1]

    ctx = checks_registry.Context(dyn, own, leader, follower, load)
    for c in checks_registry.REGISTRY:
        if c.compute is not None:
            if c.needs_regressors:
                _ = ctx.regs
            run(c.name, functools.partial(c.compute, ctx), c.note)
    regs = ctx.regs
    own_regs = {k: regs[k] for k in ("M", "C", "G")}
    fregs = follower_regressors(regs, follower)
    per: dict[str, dict[str, Check]] = {}
    phi_ops = phi_size(regs)
    for structure in st.STRUCTURES:
        say(f"theorems ({structure})")
        per[structure] = _theorems(structure, dyn, own, leader, follower, own_regs, fregs,
                                   spec.lambda_form, phi_ops, budget)
    checks.update(per[st.DEFAULT])
    return Derivation(spec, dyn, own, leader, follower, regs, checks, time.perf_counter() - t0, per)


def phi_size(regs: dict[str, Regressor]) -> int:
    """Terms of the cross-agent regressors' phi expanded, in all."""
    return sum(regs[k].expanded_terms() for k in ("M2M1", "M2M1C1", "M2M1G1"))


NOTES = checks_registry.NOTES


def _theorems(
    structure: str,
    dyn: Dynamics,
    own: Agent,
    leader: Agent,
    follower: Agent,
    own_regs: dict[str, Regressor],
    fregs: dict[str, Regressor],
    lambda_form: str,
    phi_ops: int,
    budget: time_budget.Budget | None = None,
) -> dict[str, Check]:
    """The :data:`STRUCTURE_CHECKS` under one estimate structure (each pair from one
    computation: the theorem without the injection is the injection-free part), with Lambda of
    the system's form (``SystemSpec.lambda_form``, :mod:`derive.mechanics.gain_form`)."""
    out: dict[str, Check] = {}
    budget = budget or time_budget.Budget(0, 0)

    def pair(names: tuple[str, str], fn: Callable) -> None:
        t = time.perf_counter()
        results = _budgeted(budget, f"{' and '.join(names)} ({structure})", fn)
        dt = (time.perf_counter() - t) / 2
        if isinstance(results, Decision):
            for name in names:
                out[name] = Check(name, results, {}, dt, NOTES.get(name, ""))
            return
        for name, r in zip(names, results, strict=True):  # type: ignore[call-overload]
            out[name] = Check(name, r.decision, r.parts, dt, NOTES.get(name, ""))

    t1 = ("theorem_1", "theorem_1_with_injection")
    if all(r.exists for r in own_regs.values()):
        pair(t1, lambda: lyapunov.theorem_1_pair(own, own_regs, structure, lambda_form))
    else:
        missing = Decision(None, None, why="regressors of M, C or G do not exist")
        for name in t1:
            out[name] = Check(name, missing, note=NOTES.get(name, ""))
    t2 = ("theorem_2", "theorem_2_with_sibling_injection")
    absent = [k for k, r in fregs.items() if not (r.exists and r.phi is not None)]
    size = phi_ops
    if not absent and size <= THEOREM_2_PHI_BUDGET:
        pair(t2, lambda: lyapunov.theorem_2_pair(leader, follower, fregs, structure,
                                                 lambda_form))
        return out
    if absent:
        why = f"not formed: regressors {', '.join(absent)} unavailable"
    else:
        why = (f"not formed: the cross-agent phi hold {size} terms expanded, over "
               f"THEOREM_2_PHI_BUDGET = {THEOREM_2_PHI_BUDGET} (the follower's closed loop is "
               "not expanded)")
    if fregs["M"].exists and not dyn.M_constant:
        t = time.perf_counter()
        r = _budgeted(budget, f"theorem_2 ({structure})",
                      lambda: lyapunov.theorem_2_weights(follower, fregs["M"], structure))
        if isinstance(r, Decision):
            out["theorem_2"] = Check("theorem_2", r, {}, time.perf_counter() - t)
        else:
            assert isinstance(r, lyapunov.TheoremResult)
            out["theorem_2"] = Check("theorem_2", r.decision, r.parts, time.perf_counter() - t)
    else:
        out["theorem_2"] = Check("theorem_2", Decision(None, None, why=why))
    out["theorem_2_with_sibling_injection"] = Check(
        "theorem_2_with_sibling_injection",
        Decision(None, None, why=why),
        note=NOTES["theorem_2_with_sibling_injection"],
    )
    return out
