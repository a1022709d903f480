"""The closed loop of both agents, written once in SymPy: the proofs and the C kernels use it.

Everything here is plain matrix code over SymPy objects; nothing is simplified. The Lyapunov
proofs (:mod:`derive.proofs.lyapunov`) and the code generator (converted to CasADi by
``derive.codegen.casadi_expr.Walker``) build from the same expression objects.

Shapes and units (n degrees of freedom, m_k rows of regressor k, columns are SymPy column
matrices; C arrays of a matrix are column-major, entry (r, c) at r + rows * c):

- q, qd (n): coordinates (rad or m) and velocities (rad/s or m/s); r (n, rad/s^2): reference
  input of (7), r = K_p q_d (paper) or q_d'' + K_v q_d' + K_p q_d; tau, tau_i (n, N m or N).
- Theta_k (n x m_k): estimate of block k; phi_k (m_k x c_k) its regressor; the signal v_k
  (c_k x 1) the vector phi_k multiplies in the law; w_k = phi_k v_k (m_k x 1).
- mask_k (n x m_k): 0/1 constants (a proof) or symbols (the mask as kernel data, see
  :mod:`derive.regressors.structure`). The estimate used in the law is Theta_k o mask_k
  (elementwise); the rate of masked-out entries is 0.
- K_tau (n x n): estimate of K_tau* (leader M^-1, follower M_i M_j^-1); never masked.
- Gains (:class:`Gains`): k_p (1/s^2), k_v (1/s) with K_p = k_p I, K_v = k_v I; S (S = S I,
  condition (20)); Lambda (n, Lambda = diag(Lambda); :mod:`derive.mechanics.gain_form` says
  whether the entries are n gains or one); Q (Q = Q I, only for the closed-form
  P of :func:`closed_form_P`). Limits (:class:`Limits`): tau_max (n), delta (n, 0 < delta <
  tau_max), mu >= 0 (dimensionless).
- P (2n x 2n): the Lyapunov matrix, P A_m + A_m^T P = -Q. Proofs pass a general symmetric
  matrix (:func:`general_P`), code the closed form (:func:`closed_form_P`).

The laws (equation numbers of the paper, signs as in ``shared/spec/equations.md``):

- leader (17): a = -k_p q - k_v qd + r; w_M = phi_M a, w_C = phi_C qd, w_G = phi_G;
  tau_ad = sum_k (Theta_k o mask_k) w_k; e = [q - q_m; qd - qd_m].
- follower (35) with the corrected gravity term: ebar = q_j - q_i, ebard = qd_j - qd_i;
  signals M: -(k_p ebar + k_v ebard), C: qd_j, L (M_j M_i^-1): tau_i, MC (M_j M_i^-1 C_i): -qd_i,
  G: 1, MG (M_j M_i^-1 G_i): -1; e = [q_j - q_i; qd_j - qd_i].
- actuator (18), (10): tau_c = (tau_ad + mu sat_{tau_max - delta}(tau_ad)) / (1 + mu),
  tau = sat_{tau_max}(tau_c), Delta_tau_ad = tau - tau_ad; sat_b(x) = Min(Max(x, -b), b)
  elementwise (CasADi fmin/fmax).
- adaptive laws (21)/(39): s = B_m^T P e (n); Theta_k' = -S (s w_k^T) o mask_k;
  K_tau' = Lambda s Delta_tau_ad^T.
- hedged reference model (7): q_m' = qd_m, qd_m' = -k_p q_m - k_v qd_m + r + K_tau Delta_tau_ad.
- plant with the injection (8): q' = qd, qd' = M^-1 (tau + u - C qd - G), u = sum over the
  children j of K_tau_j Delta_tau_j,ad (the follower's ``hedge``).

The proofs treat Delta_tau_ad as a free symbol (saturation is not smooth), so tau_ad, the actuator
and the rates are separate functions; :func:`kernel` composes them for code generation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import sympy as sp

from ..exact.algebra import symbol_vector
from ..mechanics import gain_form
from ..mechanics.agent import Agent
from ..regressors.regressor import Regressor
from .matching import gains as pd_gains

# (block key, regressor name) of the leader (17) and the follower (35) laws, in law order.
LEADER_BLOCKS: tuple[tuple[str, str], ...] = (("M", "M"), ("C", "C"), ("G", "G"))
FOLLOWER_BLOCKS: tuple[tuple[str, str], ...] = (
    ("M", "M"),
    ("C", "C"),
    ("L", "M2M1"),
    ("MC", "M2M1C1"),
    ("G", "G"),
    ("MG", "M2M1G1"),
)


@dataclass(frozen=True)
class Gains:
    """Controller gains as SymPy scalars (symbols by default, see :meth:`symbols`).

    The names are the scenario's, the C structs' and the kernels' (codegen.layout.GAINS): k_p
    (1/s^2), k_v (1/s), S (S = S I), Lambda (n x 1: Lambda = diag(Lambda); under the ``"scalar"``
    form of :mod:`derive.mechanics.gain_form` its n entries are one symbol), Q (Q = Q I, used only
    by :func:`closed_form_P`).
    """

    k_p: sp.Expr
    k_v: sp.Expr
    S: sp.Expr
    Lambda: sp.Matrix
    Q: sp.Expr

    @classmethod
    def symbols(cls, n: int, lambda_form: str = gain_form.DEFAULT) -> Gains:
        """k_p, k_v (those of :func:`derive.proofs.matching.gains`), S, Lambda, Q; positive. Lambda
        is lambda_1..n (``"diagonal"``) or lambda_1 n times (``"scalar"``,
        :func:`derive.mechanics.gain_form.lambda_symbols`).

        Raises:
            UnknownGainFormError: unknown ``lambda_form``.
        """
        kp, kv = pd_gains()
        return cls(
            kp,
            kv,
            sp.Symbol("S", positive=True),
            gain_form.lambda_symbols(lambda_form, n),
            sp.Symbol("Q", positive=True),
        )

    @property
    def Lambda_matrix(self) -> sp.Matrix:
        """diag(Lambda), n x n."""
        return sp.diag(*self.Lambda)


@dataclass(frozen=True)
class Limits:
    """Actuator limits: tau_max (n x 1), delta (n x 1), mu (scalar); symbols by default."""

    tau_max: sp.Matrix
    delta: sp.Matrix
    mu: sp.Expr

    @classmethod
    def symbols(cls, n: int) -> Limits:
        """tau_max_1..n, delta_1..n (positive), mu (non-negative)."""
        return cls(
            sp.Matrix(sp.symbols(f"tau_max_1:{n + 1}", positive=True)),
            sp.Matrix(sp.symbols(f"delta_1:{n + 1}", positive=True)),
            sp.Symbol("mu", nonnegative=True),
        )


# ---------------------------------------------------------------------------------------------
# Reference model and Lyapunov matrix


def reference_matrices(n: int, kp: sp.Expr, kv: sp.Expr) -> tuple[sp.Matrix, sp.Matrix]:
    """(A_m, B_m) of (7): A_m = [[0, I], [-k_p I, -k_v I]] (2n x 2n), B_m = [0; I] (2n x n)."""
    I, Z = sp.eye(n), sp.zeros(n, n)
    A = sp.Matrix(sp.BlockMatrix([[Z, I], [-kp * I, -kv * I]]))
    return A, sp.Matrix.vstack(Z, I)


def general_P(n: int) -> sp.Matrix:
    """2n x 2n symmetric matrix of real symbols P_r_c (r <= c); for the proofs."""
    P = sp.zeros(2 * n, 2 * n)
    for r in range(2 * n):
        for c in range(r, 2 * n):
            P[r, c] = P[c, r] = sp.Symbol(f"P_{r}_{c}", real=True)
    return P


@lru_cache(maxsize=1)
def _blocks_solution() -> tuple[tuple[sp.Symbol, ...], tuple[sp.Expr, ...]]:
    kp, kv, qq = sp.symbols("k_p k_v Q", positive=True)
    p11, p12, p22 = sp.symbols("p11 p12 p22")
    a = sp.Matrix([[0, 1], [-kp, -kv]])
    p = sp.Matrix([[p11, p12], [p12, p22]])
    eqs = p * a + a.T * p + qq * sp.eye(2)
    sol = sp.solve([eqs[0, 0], eqs[0, 1], eqs[1, 1]], [p11, p12, p22], dict=True)[0]
    return (kp, kv, qq), tuple(sp.factor(sol[v]) for v in (p11, p12, p22))


def closed_form_blocks(kp: sp.Expr, kv: sp.Expr, q_Q: sp.Expr) -> tuple[sp.Expr, ...]:
    """(p11, p12, p22) with P = [[p11 I, p12 I], [p12 I, p22 I]] the unique solution of
    P A_m + A_m^T P = -q_Q I (every block of A_m and Q is a scalar times I, so the 2n x 2n
    equation reduces to the 2 x 2 one, solved symbolically once):
    p12 = q_Q / (2 k_p), p22 = q_Q (1 + k_p) / (2 k_p k_v), p11 = k_v p12 + k_p p22."""
    syms, sol = _blocks_solution()
    sub = dict(zip(syms, (kp, kv, q_Q), strict=True))
    return tuple(v.xreplace(sub) for v in sol)


def closed_form_P(n: int, g: Gains) -> sp.Matrix:
    """2n x 2n closed-form P for Q = q_Q I (see :func:`closed_form_blocks`); for code."""
    p11, p12, p22 = closed_form_blocks(g.k_p, g.k_v, g.Q)
    I = sp.eye(n)
    return sp.Matrix(sp.BlockMatrix([[p11 * I, p12 * I], [p12 * I, p22 * I]]))


# ---------------------------------------------------------------------------------------------
# Actuator (10), (18)


def saturate(x: sp.MatrixBase, bound: sp.MatrixBase) -> sp.Matrix:
    """Elementwise bound sat(x / bound) = Min(Max(x, -bound), bound) (n x 1).

    Built unevaluated (``evaluate=False``, argument order kept: fmin(fmax(x, -b), b) in code):
    SymPy's Min/Max simplification compares the arguments symbolically, which costs seconds on
    a law's tau_ad and decides nothing (the sign of x is not known)."""
    return sp.Matrix(
        [
            sp.Min(sp.Max(x[k], -bound[k], evaluate=False), bound[k], evaluate=False)
            for k in range(x.rows)
        ]
    )


@dataclass(frozen=True)
class Actuator:
    """tau_c (18), tau = tau_max sat(tau_c / tau_max) (10) and Delta_tau_ad = tau - tau_ad."""

    tau_c: sp.Matrix
    tau: sp.Matrix
    dtau: sp.Matrix


def actuator(tau_ad: sp.MatrixBase, lim: Limits) -> Actuator:
    """The mu-modified command (18) (unique solution of tau_c = tau_ad + mu Delta_tau_c) and the
    saturated actuator (10) for the unconstrained law tau_ad (n x 1)."""
    tau_ad = sp.Matrix(tau_ad)
    virtual = lim.tau_max - lim.delta
    tau_c = (tau_ad + lim.mu * saturate(tau_ad, virtual)) / (1 + lim.mu)
    tau = saturate(tau_c, lim.tau_max)
    return Actuator(tau_c, tau, tau - tau_ad)


# ---------------------------------------------------------------------------------------------
# Estimate blocks and the agents' laws


def estimate_symbols(key: str, rows: int, cols: int) -> sp.Matrix:
    """rows x cols matrix of real symbols ``Theta_<key>_<r>_<c>``."""
    return sp.Matrix(rows, cols, lambda r, c: sp.Symbol(f"Theta_{key}_{r}_{c}", real=True))


def K_symbols(n: int, name: str = "K_tau") -> sp.Matrix:
    """n x n matrix of real symbols ``<name>_<r>_<c>`` (the K_tau estimate)."""
    return sp.Matrix(n, n, lambda r, c: sp.Symbol(f"{name}_{r}_{c}", real=True))


@dataclass(frozen=True)
class Block:
    """One estimate block k of a law.

    Attributes:
        key: "M", "C", "G" (leader and follower), "L", "MC", "MG" (follower).
        regressor: the regressor's name ("M", "C", "G", "M2M1", "M2M1C1", "M2M1G1").
        phi: m x c regressor (state only); Theta_star: n x m ideal estimate Theta*.
        signal: c x 1 vector phi multiplies in the law (with its sign).
        estimate: n x m estimate symbols; mask: n x m (0/1 numbers or symbols).
    """

    key: str
    regressor: str
    phi: sp.Matrix
    Theta_star: sp.Matrix
    signal: sp.Matrix
    estimate: sp.Matrix
    mask: sp.Matrix

    @property
    def m(self) -> int:
        """Regressor rows (columns of Theta)."""
        return self.phi.rows

    @property
    def w(self) -> sp.Matrix:
        """w_k = phi_k v_k (m x 1)."""
        return self.phi * self.signal

    @property
    def used(self) -> sp.Matrix:
        """Theta_k o mask_k (n x m): the estimate as the law uses it."""
        return self.estimate.multiply_elementwise(self.mask)

    def rate(self, s: sp.MatrixBase, gamma: sp.Expr) -> sp.Matrix:
        """Theta_k' = -S (s w_k^T) o mask_k (n x m), s = B_m^T P e (n x 1); (21)/(39)."""
        return (-gamma * sp.Matrix(s) * self.w.T).multiply_elementwise(self.mask)

    def adapted(self) -> list[tuple[sp.Symbol, int, int]]:
        """(symbol, r, c) of the entries whose mask is not the number 0."""
        return [
            (self.estimate[r, c], r, c)
            for r in range(self.estimate.rows)
            for c in range(self.estimate.cols)
            if self.mask[r, c] != 0
        ]


@dataclass(frozen=True)
class Law:
    """One agent's adaptive law: leader (17)/(21) or follower (35)/(39).

    Attributes:
        role: "leader" or "follower".
        n: degrees of freedom.
        blocks: the estimate blocks in law order (LEADER_BLOCKS / FOLLOWER_BLOCKS).
        e: 2n x 1 tracking error (leader x - x_m, follower x_j - x_i).
        K: n x n K_tau estimate symbols.
        inputs: name -> symbol matrix of the law's inputs: leader "q", "qd", "r", "qm", "qdm";
            follower "q", "qd" (the follower's), "q_i", "qd_i", "tau_i"; both "Theta_<key>",
            "mask_<key>" (only when the mask holds symbols) and "K_tau". Vectors n x 1.
    """

    role: str
    n: int
    blocks: tuple[Block, ...]
    e: sp.Matrix
    K: sp.Matrix
    inputs: dict[str, sp.Matrix] = field(default_factory=dict)

    @property
    def tau_ad(self) -> sp.Matrix:
        """tau_ad = sum_k (Theta_k o mask_k) w_k (n x 1), (17) / (35)."""
        out = sp.zeros(self.n, 1)
        for b in self.blocks:
            if b.m:
                out += b.used * b.w
        return out

    def s(self, P: sp.MatrixBase) -> sp.Matrix:
        """B_m^T P e (n x 1): the last n rows of P e."""
        return (sp.Matrix(P) * self.e)[self.n :, :]

    def theta_rates(self, s: sp.MatrixBase, gamma: sp.Expr) -> dict[str, sp.Matrix]:
        """Block key -> Theta_k' (n x m_k), (21) / (39)."""
        return {b.key: b.rate(s, gamma) for b in self.blocks}

    def K_rate(self, s: sp.MatrixBase, g: Gains, dtau: sp.MatrixBase) -> sp.Matrix:
        """K_tau' = Lambda s Delta_tau_ad^T (n x n)."""
        return g.Lambda_matrix * sp.Matrix(s) * sp.Matrix(dtau).T

    def hedge(self, dtau: sp.MatrixBase) -> sp.Matrix:
        """K_tau Delta_tau_ad (n x 1): the leader's reference-model hedge (7) or the follower's
        injection into its leader's plant (8)."""
        return self.K * sp.Matrix(dtau)


def block(key: str, reg: Regressor, signal: sp.Matrix, mask: sp.MatrixBase, n: int) -> Block:
    """Block ``key`` of regressor ``reg`` (n x m estimate symbols Theta_<key>_<r>_<c>).

    Raises:
        ValueError: the regressor has no form, or the mask is not n x m.
    """
    if not reg.exists or reg.phi is None or reg.Theta is None:
        raise ValueError(f"regressor {reg.name} unavailable: {reg.reason}")
    mask = sp.Matrix(mask)
    if mask.shape != (n, reg.m):
        raise ValueError(f"mask of block {key} is {mask.shape}, expected {(n, reg.m)}")
    return Block(
        key,
        reg.name,
        sp.Matrix(reg.phi),
        sp.Matrix(reg.Theta),
        signal,
        estimate_symbols(key, n, reg.m),
        mask,
    )


def _inputs(blocks: tuple[Block, ...], K: sp.Matrix, **vectors: sp.Matrix) -> dict:
    out = dict(vectors)
    for b in blocks:
        out[f"Theta_{b.key}"] = b.estimate
        if any(not v.is_number for v in b.mask):
            out[f"mask_{b.key}"] = b.mask
    out["K_tau"] = K
    return out


def leader(a: Agent, regs: dict[str, Regressor], masks: dict[str, sp.MatrixBase], g: Gains) -> Law:
    """The leader's law (17) in agent ``a``'s symbols.

    Args:
        a: the leader's dynamics (its q, qd are the law's q, qd).
        regs: regressors "M", "C", "G" in ``a``'s symbols.
        masks: block key -> n x m mask (:func:`derive.regressors.structure.masks`).
        g: the gains (k_p, k_v enter the signal a).
    Inputs r, q_m, qd_m are the symbol vectors r_k, q_m_k, qdot_m_k (k = 1..n).
    """
    n = a.n
    q, qd = sp.Matrix(a.q), sp.Matrix(a.qd)
    r, qm, qdm = symbol_vector("r", n), symbol_vector("q_m", n), symbol_vector("qdot_m", n)
    acc = -g.k_p * q - g.k_v * qd + r
    signals = {"M": acc, "C": qd, "G": sp.Matrix([1])}
    blocks = tuple(block(k, regs[name], signals[k], masks[k], n) for k, name in LEADER_BLOCKS)
    K = K_symbols(n)
    e = sp.Matrix.vstack(q - qm, qd - qdm)
    return Law("leader", n, blocks, e, K, _inputs(blocks, K, q=q, qd=qd, r=r, qm=qm, qdm=qdm))


def follower(
    lead: Agent,
    foll: Agent,
    regs: dict[str, Regressor],
    masks: dict[str, sp.MatrixBase],
    g: Gains,
) -> Law:
    """The follower's law (35) (corrected gravity term) in the follower's (j) and its leader's
    (i) symbols.

    Args:
        lead, foll: the leader i and the follower j.
        regs: "M", "C", "G" in j's symbols, "M2M1", "M2M1C1", "M2M1G1" in i's and j's
            (:meth:`derive.derivation.Derivation.follower_regressors`).
        masks: block key -> n x m mask.
    Input tau_i is the symbol vector tau_i_k (the leader's actuator output, k = 1..n).
    """
    n = lead.n
    qi, qdi = sp.Matrix(lead.q), sp.Matrix(lead.qd)
    qj, qdj = sp.Matrix(foll.q), sp.Matrix(foll.qd)
    tau_i = symbol_vector("tau_i", n)
    one = sp.Matrix([1])
    ebar, ebard = qj - qi, qdj - qdi
    signals = {
        "M": -(g.k_p * ebar + g.k_v * ebard),
        "C": qdj,
        "L": tau_i,
        "MC": -qdi,
        "G": one,
        "MG": -one,
    }
    blocks = tuple(block(k, regs[name], signals[k], masks[k], n) for k, name in FOLLOWER_BLOCKS)
    K = K_symbols(n)
    e = sp.Matrix.vstack(ebar, ebard)
    inputs = _inputs(blocks, K, q=qj, qd=qdj, q_i=qi, qd_i=qdi, tau_i=tau_i)
    return Law("follower", n, blocks, e, K, inputs)


# ---------------------------------------------------------------------------------------------
# Reference model (7) and plant (8)


def reference_rates(
    qm: sp.MatrixBase, qdm: sp.MatrixBase, r: sp.MatrixBase, hedge: sp.MatrixBase, g: Gains
) -> tuple[sp.Matrix, sp.Matrix]:
    """(q_m', qd_m') of the hedged reference model (7): qd_m, -k_p q_m - k_v qd_m + r + hedge,
    hedge = K_tau Delta_tau_ad of the leader (:meth:`Law.hedge`)."""
    qm, qdm = sp.Matrix(qm), sp.Matrix(qdm)
    return qdm, -g.k_p * qm - g.k_v * qdm + sp.Matrix(r) + sp.Matrix(hedge)


def plant_acceleration(
    Minv: sp.MatrixBase,
    a: Agent,
    tau: sp.MatrixBase,
    injection: sp.MatrixBase | None = None,
) -> sp.Matrix:
    """qd' = M^-1 (tau + u - C qd - G) (n x 1) of agent ``a`` (8); u = the children's
    K_tau_j Delta_tau_j,ad (None: 0). ``Minv`` is M^-1 as the caller holds it: explicit
    (:meth:`derive.mechanics.agent.Agent.inverse`, code) or placeholder functions W(q) (proofs)."""
    rhs = sp.Matrix(tau) - a.C * sp.Matrix(a.qd) - a.G
    if injection is not None:
        rhs += sp.Matrix(injection)
    return sp.Matrix(Minv) * rhs


def plant_rates(
    a: Agent, tau: sp.MatrixBase, injection: sp.MatrixBase | None = None
) -> tuple[sp.Matrix, sp.Matrix]:
    """(q', qd') = (qd, M^-1 (tau + u - C qd - G)) with the explicit inverse M^-1 = A / d."""
    A, d = a.inverse()
    return sp.Matrix(a.qd), plant_acceleration(sp.Matrix(A) / d, a, tau, injection)


# ---------------------------------------------------------------------------------------------
# Code generation: everything of one control step


def kernel(law: Law, g: Gains, lim: Limits, P: sp.MatrixBase | None = None) -> dict[str, sp.Matrix]:
    """The law's outputs for code: name -> SymPy matrix, in terms of ``law.inputs``, ``g``, ``lim``.

    Outputs: "tau_ad", "tau_c", "tau", "dtau_ad" (n x 1), "dTheta_<key>" (n x m_k, every block,
    also empty ones), "dK_tau" (n x n); leader also "dqm", "dqdm" (the hedged reference model),
    follower "inject" (K_tau Delta_tau_ad into its leader's plant). ``P`` defaults to the
    closed form (:func:`closed_form_P`)."""
    P = closed_form_P(law.n, g) if P is None else P
    tau_ad = law.tau_ad
    act = actuator(tau_ad, lim)
    s = law.s(P)
    out = {"tau_ad": tau_ad, "tau_c": act.tau_c, "tau": act.tau, "dtau_ad": act.dtau}
    out.update({f"dTheta_{k}": v for k, v in law.theta_rates(s, g.S).items()})
    out["dK_tau"] = law.K_rate(s, g, act.dtau)
    if law.role == "leader":
        i = law.inputs
        out["dqm"], out["dqdm"] = reference_rates(i["qm"], i["qdm"], i["r"], law.hedge(act.dtau), g)
    else:
        out["inject"] = law.hedge(act.dtau)
    return out
