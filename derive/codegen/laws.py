"""CasADi SX Functions of the control and adaptive laws, built only from a ``Derivation``.

The laws are not written here: both agents' closed loop is :mod:`derive.proofs.closedloop` (the
SymPy expressions the Lyapunov proofs consume), with the structure masks as symbols
(:func:`derive.regressors.structure.mask_symbols`), converted node by node by the memoized
:class:`~derive.codegen.casadi_expr.Walker`. ``Laws.sympy`` keeps the converted expression
objects (tests compare the kernels with them).

Every Function is named ``<system>_kernel_<entry>`` (the C wrapper owns ``<system>_<entry>``).

Conventions (all arrays dense, **column-major**, as CasADi and the C library use them):
q (n, rad or m), qd (n, rad/s or m/s), r (n, rad/s^2: r = K_p q_d or q_d'' + K_v q_d' + K_p q_d),
tau (n, N m or N). An estimate Theta_k is n x m_k (entry (row, col) at index row + n col); only
entries with mask 1 are used and adapted (the others are ignored and never change). K_tau is n x n.
Gains (named as in the scenario and the C structs, codegen.layout.GAINS): k_p (1/s^2), k_v (1/s),
Q (Lyapunov Q = Q I), S (S = S I, condition (20)), Lambda (n, Lambda = diag(Lambda); a system of
the "scalar" form of derive.mechanics.gain_form is proved for equal entries only, which its wrapper
enforces). Limits: tau_max (n), delta (n, 0 < delta < tau_max), mu >= 0, m_min (lower bound of
eig M over the parameter set, kg m^2 or kg; for the step bound only).

Leader (eqs 7, 17, 18, 21) and follower (eqs 35, 39 with the corrected gravity term) laws are those
of the project equation spec (``shared/spec/equations.md``); the flight steps use forward
Euler on the estimates and
the reference copy with the torque computed from the estimates at the start of the step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import sympy as sp

from ..derivation import Derivation
from ..mechanics import gain_form
from ..proofs import closedloop
from ..regressors import structure
from .casadi_expr import Walker
from .errors import CodegenError
from .stability import (
    STATE,
    bound_finish,
    bound_newton,
    bound_start,
    g_upper,
    p_blocks,
    quadratic_bound,
)

# Numeric kernels that invert mass matrices: entry -> the (parameters, coordinates) input names of
# each M(p, q) it inverts (ideal_follower: K_tau_j* = M_i M_j^-1 and the Theta* of M_j M_i^-1).
# Their domain is every such M positive definite (golden vectors are drawn on it) and their float
# accuracy is bounded relative to the condition number of M (derive.codegen.selftest).
INVERTING: dict[str, tuple[tuple[str, str], ...]] = {
    "ideal_leader": (("p", "q"),),
    "ideal_follower": (("p_j", "q"), ("p_i", "q_i")),
}

# Entries of the bound vector (then E(0), the g = 0 bound); its last three are the Newton state
# that bound_newton returns (stability.STATE).
BOUND = ("a2", "a1", "a0", "sig", "tol", *STATE)

# (block key, regressor name, signal) of the leader (17) and the follower (35) laws.
LEADER_BLOCKS = (("M", "M"), ("C", "C"), ("G", "G"))
FOLLOWER_BLOCKS = (("M", "M"), ("C", "C"), ("L", "M2M1"), ("MC", "M2M1C1"), ("G", "G"),
                   ("MG", "M2M1G1"))
# The cross-agent regressors only the follower law (35) needs.
CROSS = ("M2M1", "M2M1C1", "M2M1G1")


@dataclass(frozen=True)
class FollowerAbsent:
    """Why a library has no follower side (a leaders-only library).

    Attributes:
        regressors: the cross-agent regressors that are not available, in CROSS order.
        reason: one line: which of them provably have no finite linear-in-parameters form
            (and which are undecided), with the derivation's reason for the first absent one.
    """

    regressors: tuple[str, ...]
    reason: str

    def document(self) -> dict:
        """The layout.json / manifest form: {"regressors": [...], "reason": "..."}."""
        return {"regressors": list(self.regressors), "reason": self.reason}


def follower_absent(der: Derivation) -> FollowerAbsent | None:
    """Leaders-only decision: a FollowerAbsent when some cross-agent regressor is *decided*
    absent (no finite linear-in-parameters form, e.g. the 2-link arm's M2M1, finding 7), so
    the follower law (35) cannot exist; None otherwise (also when a cross regressor is merely
    undecided: code generation then stops with a CodegenError naming it, as before)."""
    regs = der.regressors
    absent = [k for k in CROSS if not regs[k].exists and regs[k].decided]
    if not absent:
        return None
    undecided = [k for k in CROSS if not regs[k].exists and not regs[k].decided]
    first = " ".join(str(regs[absent[0]].reason or "no finite form").split())
    first = first if len(first) <= 300 else first[:297] + "..."
    why = (f"the follower law (35) needs the cross-agent regressor(s) {', '.join(CROSS)}; "
           f"{', '.join(absent)} {'has' if len(absent) == 1 else 'have'} no finite "
           f"linear-in-parameters form")
    if undecided:
        why += f" ({', '.join(undecided)} undecided)"
    return FollowerAbsent(tuple(absent + undecided), f"{why}: {first}")


@dataclass(frozen=True)
class Block:
    """One estimate Theta_<key> (rows x cols = n x m) of regressor ``regressor``."""

    key: str
    regressor: str
    rows: int
    cols: int
    mask: tuple[tuple[int, ...], ...]

    @property
    def size(self) -> int:
        """rows * cols (0 when the regressor is empty)."""
        return self.rows * self.cols


@dataclass
class Laws:
    """All Functions of one system, in emission order, and their estimate blocks."""

    system: str
    n: int
    n_params: int
    leader_blocks: list[Block]
    follower_blocks: list[Block]
    functions: dict[str, ca.Function] = field(default_factory=dict)
    sympy: dict[str, dict[str, sp.Matrix]] = field(default_factory=dict)
    inputs_sympy: dict[str, dict[str, sp.Matrix]] = field(default_factory=dict)
    # The form of Lambda the proofs hold for (derive.mechanics.gain_form): the kernels compute
    # diag(lambda); a "scalar" library's gain check admits only equal lambda entries.
    lambda_form: str = gain_form.DEFAULT
    # Leaders-only library (no follower blocks, kernels or entry points): why; None otherwise.
    follower_absent: FollowerAbsent | None = None

    @property
    def has_follower(self) -> bool:
        """False for a leaders-only library."""
        return self.follower_absent is None


def _block(key: str, reg_name: str, der: Derivation, regs: dict) -> Block:
    reg = regs[reg_name]
    if not reg.exists or reg.phi is None:
        raise CodegenError(f"{der.spec.name}: regressor {reg_name} unavailable: {reg.reason}")
    n, m = der.spec.n, reg.m
    mask = tuple(tuple(int(reg.mask[r, c]) for c in range(m)) for r in range(n)) if m else ((),) * n
    return Block(key, reg_name, n, m, mask)


class _Builder:
    def __init__(self, der: Derivation) -> None:
        self.der = der
        n = der.spec.n
        self.n = n
        sym = ca.SX.sym
        self.v = {name: sym(name, n) for name in
                  ("q", "qd", "r", "qm", "qdm", "q_i", "qd_i", "tau_i", "tau_max", "delta",
                   "Lambda", "tau")}
        self.v.update({name: sym(name) for name in
                       ("k_p", "k_v", "Q", "S", "mu", "m_min", "m_k", "dt", "w2", "dtau2")})
        self.v["K_tau"] = sym("K_tau", n, n)
        self.v["p"] = sym("p", len(der.spec.parameters))
        self.lead = [_block(k, r, der, der.regressors) for k, r in LEADER_BLOCKS]
        self.absent = follower_absent(der)
        fregs = der.follower_regressors()
        self.foll = [] if self.absent else [_block(k, r, der, fregs) for k, r in FOLLOWER_BLOCKS]
        self.fregs = fregs
        blocks = self.foll or self.lead  # the follower's blocks include the leader's
        self.theta = {b.key: sym(f"Theta_{b.key}", b.rows, b.cols) for b in blocks}
        self.mask = {b.key: sym(f"mask_{b.key}", b.rows, b.cols) for b in blocks}
        self.gains = closedloop.Gains.symbols(n)
        self.limits = closedloop.Limits.symbols(n)

    def law(self, role: str) -> closedloop.Law:
        """The closedloop Law of ``role`` with the masks as symbols (kernel data)."""
        der, n = self.der, self.n
        if role == "leader":
            masks = {b.key: structure.mask_symbols(b.key, n, b.cols) for b in self.lead}
            return closedloop.leader(der.own, der.regressors, masks, self.gains)
        masks = {b.key: structure.mask_symbols(b.key, n, b.cols) for b in self.foll}
        return closedloop.follower(der.leader, der.follower, self.fregs, masks, self.gains)

    def input_symbols(self, law: closedloop.Law) -> dict[str, sp.Matrix]:
        """Kernel input name -> the SymPy matrix it stands for (law inputs, gains, limits)."""
        g, lim = self.gains, self.limits
        return {**{k: sp.Matrix(E) for k, E in law.inputs.items()},
                "k_p": sp.Matrix([g.k_p]), "k_v": sp.Matrix([g.k_v]), "Q": sp.Matrix([g.Q]),
                "S": sp.Matrix([g.S]), "Lambda": sp.Matrix(g.Lambda),
                "tau_max": sp.Matrix(lim.tau_max), "delta": sp.Matrix(lim.delta),
                "mu": sp.Matrix([lim.mu])}

    def law_walker(self, law: closedloop.Law) -> Walker:
        """SymPy symbols of ``law``'s inputs, gains and limits -> the kernel's SX inputs."""
        v, g, lim = self.v, self.gains, self.limits
        syms: dict[sp.Symbol, ca.SX] = {}

        def bind(E: sp.MatrixBase, X: ca.SX) -> None:
            for r in range(E.rows):
                for c in range(E.cols):
                    syms[E[r, c]] = X[r, c]

        for name, E in law.inputs.items():
            key = name
            if name.startswith("Theta_"):
                X = self.theta[name[6:]]
            elif name.startswith("mask_"):
                X = self.mask[name[5:]]
            else:
                X = v[key]
            bind(sp.Matrix(E), X)
        for E, X in ((g.k_p, v["k_p"]), (g.k_v, v["k_v"]), (g.S, v["S"]),
                     (g.Q, v["Q"]), (lim.mu, v["mu"])):
            syms[E] = X
        bind(g.Lambda, v["Lambda"])
        bind(lim.tau_max, v["tau_max"])
        bind(lim.delta, v["delta"])
        return Walker(syms)

    def walker(self, *pairs: tuple[tuple[sp.Symbol, ...], ca.SX]) -> Walker:
        """Walker over (SymPy symbols, SX vector) pairs."""
        syms: dict[sp.Symbol, ca.SX] = {}
        for names, vec in pairs:
            syms.update(zip(names, ca.vertsplit(vec), strict=True))
        return Walker(syms)

    def numeric(self) -> dict[str, tuple[list, list]]:
        """(inputs, outputs) of mass_matrix, ideal_leader and ideal_follower (layout contract):
        M(p, q) with its LDL^T pivots; Theta* of every leader block and K_tau* = M^-1(q);
        Theta* of the pair and K_tau_j* = M_i(q_i) M_j(q_j)^-1 with the pivots of M_i, M_j
        (not for a leaders-only library)."""
        der, v = self.der, self.v
        spec = der.spec
        pj, pi = ca.SX.sym("p_j", len(spec.parameters)), ca.SX.sym("p_i", len(spec.parameters))
        own = self.walker((spec.q, v["q"]), (spec.parameters, v["p"]))
        A, d = der.own.inverse()
        sx = own.matrices({"M": der.dynamics.M, "A": A, "d": sp.Matrix([d]),
                           **{f"Theta_{b.key}": der.regressors[b.regressor].Theta
                              for b in self.lead if b.size}})
        M = sx["M"]
        lead_out = [(f"Theta_{b.key}", sx[f"Theta_{b.key}"]) for b in self.lead if b.size]
        lead_out.append(("K_tau", sx["A"] / sx["d"]))
        out = {
            "mass_matrix": ([("p", v["p"]), ("q", v["q"])], [("M", M), ("piv", ldl_pivots(M))]),
            "ideal_leader": ([("p", v["p"]), ("q", v["q"])],
                             lead_out + [("piv", ldl_pivots(M))]),
        }
        if self.absent:
            return out
        pair = self.walker((der.follower.q, v["q"]), (der.leader.q, v["q_i"]),
                           (der.follower.parameters, pj), (der.leader.parameters, pi))
        Aj, dj = der.follower.inverse()
        px = pair.matrices({"Mi": der.leader.M, "Mj": der.follower.M, "Aj": Aj,
                            "dj": sp.Matrix([dj]),
                            **{f"Theta_{b.key}": self.fregs[b.regressor].Theta
                               for b in self.foll if b.size}})
        Mi, Mj = px["Mi"], px["Mj"]
        foll_out = [(f"Theta_{b.key}", px[f"Theta_{b.key}"]) for b in self.foll if b.size]
        foll_out.append(("K_tau", ca.mtimes(Mi, px["Aj"]) / px["dj"]))
        out["ideal_follower"] = ([("p_j", pj), ("p_i", pi), ("q", v["q"]), ("q_i", v["q_i"])],
                                 foll_out + [("piv_i", ldl_pivots(Mi)),
                                             ("piv_j", ldl_pivots(Mj))])
        return out

    def plant(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(q', qd', pivots): closedloop.plant_rates (8) without injection (the caller adds it to
        tau) with true parameters p, and the LDL^T pivots of M (the wrapper refuses a
        non-positive-definite M)."""
        der, v = self.der, self.v
        tau = sp.Matrix(sp.symbols(f"tau_1:{self.n + 1}", real=True))
        dq, dqd = closedloop.plant_rates(der.own, tau)
        self.plant_sympy = {"dq": dq, "dqd": dqd}
        self.plant_inputs = {"q": sp.Matrix(der.spec.q), "qd": sp.Matrix(der.spec.qd), "tau": tau,
                             "p": sp.Matrix(der.spec.parameters)}
        w = self.walker((der.spec.q, v["q"]), (der.spec.qd, v["qd"]),
                        (der.spec.parameters, v["p"]), (tuple(tau), v["tau"]))
        sx = w.matrices({"dq": dq, "dqd": dqd, "M": der.dynamics.M})
        return sx["dq"], sx["dqd"], ldl_pivots(sx["M"])


def ldl_pivots(M: ca.SX) -> ca.SX:
    """The n pivots d_k of M = L D L^T (no square roots): M is positive definite iff every
    d_k > 0 (a pivot <= 0 or NaN refutes it; later pivots may then be garbage, never needed)."""
    n = M.size1()
    L = [[ca.SX(0)] * n for _ in range(n)]
    d: list[ca.SX] = []
    for j in range(n):
        dj = M[j, j]
        for k in range(j):
            dj = dj - L[j][k] * L[j][k] * d[k]
        d.append(dj)
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc = acc - L[i][k] * L[j][k] * d[k]
            L[i][j] = acc / dj
    return ca.vertcat(*d)


def _fn(name: str, ins: list[tuple[str, ca.SX]], outs: list[tuple[str, ca.SX]]) -> ca.Function:
    """Function with dense outputs; zero-size inputs and outputs (empty regressors) dropped."""
    ins = [(k, x) for k, x in ins if x.numel()]
    outs = [(k, ca.densify(y)) for k, y in outs if y.numel()]
    return ca.Function(name, [x for _, x in ins], [y for _, y in outs],
                       [k for k, _ in ins], [k for k, _ in outs])


def bound_functions(prefix: str, n: int = 3) -> dict[str, ca.Function]:
    """The step-bound kernels ``<prefix>_kernel_bound_{start,newton,finish}`` (n: length of
    lambda). The bound vector is BOUND, then E(0) (the g = 0 bound, closed form)."""
    sym = ca.SX.sym
    v = {k: sym(k) for k in ("k_p", "k_v", "Q", "S", "m_min", "m_k", "w2", "dtau2",
                             "eps")}
    v["Lambda"] = sym("Lambda", n)
    p12, p22 = p_blocks(v["k_p"], v["k_v"], v["Q"])
    g = g_upper(v["S"], v["Lambda"], v["m_min"], v["m_k"], v["w2"], v["dtau2"])
    st = bound_start(v["k_v"], v["k_p"], p12, p22, g, v["eps"])
    bvec = ca.vertcat(*[st[k] for k in BOUND], quadratic_bound(v["k_v"], v["k_p"]))
    names = ("k_p", "k_v", "Q", "S", "Lambda", "m_min", "m_k", "w2", "dtau2", "eps")
    bsym = sym("bound", len(BOUND) + 1)
    bd = dict(zip(BOUND, ca.vertsplit(bsym), strict=False))
    return {
        "bound_start": _fn(f"{prefix}_kernel_bound_start", [(k, v[k]) for k in names],
                           [("bound", bvec)]),
        "bound_newton": _fn(f"{prefix}_kernel_bound_newton", [("bound", bsym)],
                            list(zip(("state", "done"), bound_newton(bd), strict=True))),
        "bound_finish": _fn(f"{prefix}_kernel_bound_finish", [("bound", bsym)],
                            [("dt_max", ca.fmin(bound_finish(bd), bsym[len(BOUND)]))]),
    }


def newton_step(newton: ca.Function, b: np.ndarray) -> np.ndarray:
    """The bound vector ``b`` (BOUND, then E(0); float array) after one ``bound_newton`` step,
    as the wrapper's loop writes it: the kernel's state and done flag into the STATE entries
    (the portable evaluation, :mod:`derive.codegen.reference`: the kernel calls no libm, so
    these are the C kernel's bits on any host)."""
    from .reference import evaluate_one

    out = dict(zip(newton.name_out(), evaluate_one(newton, [np.asarray(b, dtype=float)]),
                   strict=True))
    at = BOUND.index(STATE[0])
    nxt = np.array(b, dtype=float)
    nxt[at:at + len(STATE)] = np.r_[out["state"].ravel(), float(out["done"][0])]
    return nxt


def build(der: Derivation) -> Laws:
    """Every Function of ``der``'s system, named ``<system>_kernel_<entry>``.

    One kernel per role serves every leader (follower) entry point: ``<role>_control_rates``
    (torques, every rate, and W2 = sum_k |w_k|^2, |Delta_tau_ad|^2 for the step bound), with the
    structure masks as inputs (``mask_<key>``, same shape as ``Theta_<key>``). The step bound is
    three kernels (``bound_start``, ``bound_newton``, ``bound_finish``; the wrapper loops the
    Newton step), the forward-Euler update is the wrapper's; then ``plant`` and the numeric
    kernels of the layout contract.

    Leaders-only (:func:`follower_absent`: a cross-agent regressor provably has no finite
    form): no follower blocks, no ``follower_control_rates`` and no ``ideal_follower``; the
    leader side is unchanged.
    """
    B = _Builder(der)
    v, sysname = B.v, der.spec.name
    laws = Laws(sysname, B.n, len(der.spec.parameters), B.lead, B.foll,
                lambda_form=gain_form.check(der.spec.lambda_form), follower_absent=B.absent)
    th, mk = B.theta, B.mask

    def I(*names: str) -> list[tuple[str, ca.SX]]:  # noqa: E743
        return [(k, v[k]) for k in names]

    def T(blocks: list[Block]) -> list[tuple[str, ca.SX]]:
        return ([(f"Theta_{b.key}", th[b.key]) for b in blocks]
                + [(f"mask_{b.key}", mk[b.key]) for b in blocks])

    act = I("tau_max", "delta", "mu")
    gains = I("k_p", "k_v", "Q", "S", "Lambda")
    # Both agents' laws: the closed loop written once (derive.proofs.closedloop), converted.
    roles = [("leader", B.lead)] + ([("follower", B.foll)] if laws.has_follower else [])
    for role, blocks in roles:
        law = B.law(role)
        outs = closedloop.kernel(law, B.gains, B.limits)
        walker = B.law_walker(law)
        energy_sp = {"w2": sum((b.w.T * b.w for b in law.blocks if b.m), sp.zeros(1, 1)),
                     "dtau2": outs["dtau_ad"].T * outs["dtau_ad"]}
        laws.sympy[f"{role}_control_rates"] = {**outs, **energy_sp}
        laws.inputs_sympy[f"{role}_control_rates"] = B.input_symbols(law)
        names = list(outs)
        sx = walker.matrices({**outs, **energy_sp})
        res = [(k, sx[k]) for k in names if k in ("tau_ad", "tau_c", "tau", "dtau_ad", "inject")]
        res += [(k, sx[k]) for k in names if k.startswith("d") and k not in ("dtau_ad",)]
        res += [("w2", sx["w2"]), ("dtau2", sx["dtau2"])]
        ins = I("q", "qd") + (I("r", "qm", "qdm") if role == "leader" else
                              I("q_i", "qd_i", "tau_i"))
        laws.functions[f"{role}_control_rates"] = _fn(
            f"{sysname}_kernel_{role}_control_rates", ins + T(blocks) + I("K_tau") + gains + act,
            res)
    # Step bound: start, one Newton step (looped by the wrapper), finish.
    laws.functions.update(bound_functions(sysname, B.n))
    # Truth plant.
    dq, dqd, piv = B.plant()
    laws.sympy["plant"] = B.plant_sympy
    laws.inputs_sympy["plant"] = B.plant_inputs
    laws.functions["plant"] = _fn(f"{sysname}_kernel_plant", I("q", "qd", "tau", "p"),
                                  [("dq", dq), ("dqd", dqd), ("piv", piv)])
    for entry, (num_ins, num_outs) in B.numeric().items():
        laws.functions[entry] = _fn(f"{sysname}_kernel_{entry}", num_ins, num_outs)
    return laws
