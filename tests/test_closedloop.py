"""The closed loop written once: laws, actuator, structure masks, and SymPy == CasADi exactly."""

from __future__ import annotations

import random
from fractions import Fraction

import casadi as ca
import pytest
import sympy as sp

from elsync.derive.codegen.casadi_expr import Walker
from elsync.derive.proofs import closedloop as cl
from elsync.derive.proofs import lyapunov
from elsync.derive.regressors import structure as st

N = 3


def _rand(rng: random.Random, positive: bool = False) -> sp.Rational:
    return sp.Rational(rng.randint(1, 40), 9) if positive else sp.Rational(rng.randint(-40, 40), 13)


def _point(symbols: set[sp.Symbol], rng: random.Random) -> dict[sp.Symbol, sp.Rational]:
    return {s: _rand(rng, bool(s.is_positive or s.is_nonnegative)) for s in symbols}


def _laws(der, masks: str | None):
    """Leader and follower laws with 0/1 masks of a structure, or mask symbols (None)."""
    g = cl.Gains.symbols(N)
    fregs = der.follower_regressors()
    if masks is None:
        lm = {k: st.mask_symbols(k, N, der.regressors[r].m) for k, r in cl.LEADER_BLOCKS}
        fm = {k: st.mask_symbols(k, N, fregs[r].m) for k, r in cl.FOLLOWER_BLOCKS}
    else:
        lm = st.masks(masks, der.regressors, cl.LEADER_BLOCKS, N)
        fm = st.masks(masks, fregs, cl.FOLLOWER_BLOCKS, N)
    return g, cl.leader(der.own, der.regressors, lm, g), cl.follower(
        der.leader, der.follower, fregs, fm, g
    )


def test_closed_form_P_solves_the_lyapunov_equation() -> None:
    g = cl.Gains.symbols(2)
    P = cl.closed_form_P(2, g)
    A, _ = cl.reference_matrices(2, g.k_p, g.k_v)
    assert sp.simplify(P * A + A.T * P + g.Q * sp.eye(4)) == sp.zeros(4, 4)
    assert P == P.T
    p11, p12, p22 = cl.closed_form_blocks(g.k_p, g.k_v, g.Q)
    assert sp.simplify(p12 - g.Q / (2 * g.k_p)) == 0
    assert sp.simplify(p22 - g.Q * (1 + g.k_p) / (2 * g.k_p * g.k_v)) == 0


def test_actuator_solves_the_implicit_mu_modification() -> None:
    """tau_c of (18) solves tau_c = tau_ad + mu (sat_{tau_max - delta}(tau_c) - tau_c) (12) and
    stays within tau_max exactly when |tau_ad| <= tau_max + mu delta (issue 8, item 7)."""
    lim = cl.Limits(sp.Matrix([1]), sp.Matrix([sp.Rational(1, 10)]), sp.Integer(100))
    virtual = lim.tau_max - lim.delta
    for tau_ad in (sp.Rational(1, 2), sp.Rational(-3, 2), 11, sp.Rational(111, 10), -12):
        act = cl.actuator(sp.Matrix([tau_ad]), lim)
        tc = act.tau_c[0].doit()  # built unevaluated (Min/Max, evaluate=False)
        assert tc == tau_ad + lim.mu * (cl.saturate(sp.Matrix([tc]), virtual)[0].doit() - tc)
        assert act.dtau[0].doit() == act.tau[0].doit() - tau_ad
        assert act.tau[0].doit() == max(-1, min(1, tc))
        assert (abs(tc) <= 1) == (abs(tau_ad) <= 1 + 100 * sp.Rational(1, 10))
    assert cl.actuator(sp.Matrix([11]), lim).tau_c[0].doit() == 1  # the boundary: tau_max


def test_masked_out_entries_are_neither_used_nor_changed(derived) -> None:
    der = derived("spacecraft")
    g, lead, _ = _laws(der, "masked")
    s = lead.s(cl.general_P(N))
    rates = lead.theta_rates(s, g.S)
    for b in lead.blocks:
        for r in range(N):
            for c in range(b.m):
                if der.regressors[b.regressor].mask[r, c] == 0:
                    assert rates[b.key][r, c] == 0
                    assert b.estimate[r, c] not in lead.tau_ad.free_symbols
                else:
                    assert b.estimate[r, c] in lead.tau_ad.free_symbols
    _, full, _ = _laws(der, "full")
    assert all(b.estimate[r, c] in full.tau_ad.free_symbols or b.w[c] == 0
               for b in full.blocks for r in range(N) for c in range(b.m))


@pytest.mark.parametrize("structure", st.STRUCTURES)
def test_mask_as_data_equals_the_structure(structure: str, derived) -> None:
    """The kernels with the mask as symbols, at the structure's 0/1 mask, equal the kernels built
    with that mask (exactly, at random rational points): one expression serves every structure."""
    der = derived("spacecraft")
    lim = cl.Limits.symbols(N)
    g, lead_sym, foll_sym = _laws(der, None)
    _, lead, foll = _laws(der, structure)
    rng = random.Random(3)
    for law_sym, law in ((lead_sym, lead), (foll_sym, foll)):
        ks, k = cl.kernel(law_sym, g, lim), cl.kernel(law, g, lim)
        assert list(ks) == list(k)
        masks = {}
        for bs, b in zip(law_sym.blocks, law.blocks, strict=True):
            masks.update(dict(zip(bs.mask, b.mask, strict=True)))
        symbols = set().union(*(v.free_symbols for v in ks.values())) - set(masks)
        point = _point(symbols, rng)
        for name in ks:
            assert ks[name].xreplace(masks).xreplace(point) == k[name].xreplace(point), name


def _exact(f: ca.Function, args: list[list[Fraction]]) -> list[list[Fraction]]:
    """Evaluate a CasADi SX Function exactly over the rationals, instruction by instruction."""
    binary = {
        ca.OP_ADD: lambda a, b: a + b,
        ca.OP_SUB: lambda a, b: a - b,
        ca.OP_MUL: lambda a, b: a * b,
        ca.OP_DIV: lambda a, b: a / b,
        ca.OP_FMIN: min,
        ca.OP_FMAX: max,
        ca.OP_CONSTPOW: lambda a, b: a ** int(b),
    }
    unary = {ca.OP_NEG: lambda a: -a, ca.OP_SQ: lambda a: a * a, ca.OP_TWICE: lambda a: 2 * a,
             ca.OP_INV: lambda a: 1 / a, ca.OP_FABS: abs}
    work: dict[int, Fraction] = {}
    out = [[Fraction(0)] * f.nnz_out(i) for i in range(f.n_out())]
    for k in range(f.n_instructions()):
        op, ins, res = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            work[res[0]] = args[ins[0]][ins[1]]
        elif op == ca.OP_OUTPUT:
            out[res[0]][res[1]] = work[ins[0]]
        elif op == ca.OP_CONST:
            work[res[0]] = Fraction(f.instruction_constant(k))
        elif op in binary:
            work[res[0]] = Fraction(binary[op](work[ins[0]], work[ins[1]]))
        elif op in unary:
            work[res[0]] = Fraction(unary[op](work[ins[0]]))
        else:
            raise AssertionError(f"unexpected CasADi operation {op}")
    return out


def test_casadi_graph_equals_the_proved_expressions_exactly(derived) -> None:
    """Walker's CasADi graph of every kernel output, evaluated exactly over the rationals, equals
    the SymPy expression the proofs use (mask as data at the masked structure's mask)."""
    der = derived("spacecraft")
    lim = cl.Limits.symbols(N)
    g, lead, foll = _laws(der, None)
    rng = random.Random(7)
    for law in (lead, foll):
        outs = cl.kernel(law, g, lim)
        symbols = sorted(set().union(*(v.free_symbols for v in outs.values())), key=str)
        sx = {s: ca.SX.sym(str(s)) for s in symbols}
        walker = Walker(sx)
        names = list(outs)
        f = ca.Function("k", [sx[s] for s in symbols],
                        [ca.densify(walker.matrix(outs[k])) for k in names])
        point = _point(set(symbols), rng)
        for b in law.blocks:  # the masked structure's mask
            reg = (der.regressors if law.role == "leader" else der.follower_regressors())[
                b.regressor]
            point.update({m: reg.mask[i] for i, m in enumerate(b.mask)})
        # Limits that make some components saturate and others not.
        point.update({t: sp.Rational(1, 50) for t in lim.tau_max})
        point.update({d: sp.Rational(1, 500) for d in lim.delta})
        args = [[Fraction(int(point[s].p), int(point[s].q))] for s in symbols]
        values = _exact(f, args)
        for k, v in zip(names, values, strict=True):
            expect = outs[k].xreplace(point)
            # column-major, as CasADi stores a dense matrix
            flat = [expect[r, c] for c in range(expect.cols) for r in range(expect.rows)]
            assert [sp.Rational(x.numerator, x.denominator) for x in v] == flat, k


def test_the_proof_consumes_the_closed_loop(derived, monkeypatch) -> None:
    """Changing the adaptive law in closedloop (doubling every rate) breaks Theorem 1: the
    prover has no copy of its own."""
    der = derived("spacecraft")
    regs = {k: der.regressors[k] for k in ("M", "C", "G")}
    assert lyapunov.theorem_1(der.own, regs).decision.holds is True
    rate = cl.Block.rate
    monkeypatch.setattr(cl.Block, "rate", lambda self, s, gamma: 2 * rate(self, s, gamma))
    out = lyapunov.theorem_1(der.own, regs)
    assert out.decision.holds is False and out.parts["adaptation"].holds is False


def test_bad_structure_and_mask_are_typed_errors(derived) -> None:
    der = derived("spacecraft")
    with pytest.raises(st.UnknownStructureError) as err:
        st.masks("diagonal", der.regressors, cl.LEADER_BLOCKS, N)
    assert "full" in str(err.value) and "masked" in str(err.value) and err.value.known
    masks = st.masks("full", der.regressors, cl.LEADER_BLOCKS, N)
    masks["C"] = sp.ones(N, 2)
    with pytest.raises(ValueError, match="mask of block C"):
        cl.leader(der.own, der.regressors, masks, cl.Gains.symbols(N))


@pytest.mark.parametrize("system", ["spacecraft"])
def test_shipped_kernels_equal_the_proved_expressions_exactly(system: str, derived) -> None:
    """The Functions the C is generated from (common subexpressions eliminated, issue 8) give,
    evaluated exactly over the rationals, the closedloop expressions the proofs use, with the
    mask symbols drawn 0/1 at random. (Systems whose laws hold sin/cos, e.g. the pendulum's
    gravity regressor, have no exact rational evaluation; test_codegen_b2b compares them with
    the lambdified expressions.)"""
    from elsync.derive.codegen.laws import build

    der = derived(system)
    laws = build(der)
    rng = random.Random(11)
    for role in ("leader", "follower"):
        entry = f"{role}_control_rates"
        f, outs, ins = laws.functions[entry], laws.sympy[entry], laws.inputs_sympy[entry]
        for _ in range(2):
            point: dict[sp.Symbol, sp.Rational] = {}
            args = []
            for i in range(f.n_in()):
                E = ins[f.name_in(i)]
                flat = [E[r, c] for c in range(E.cols) for r in range(E.rows)]
                for s in flat:
                    if s not in point:
                        if str(s).startswith("mask_"):
                            point[s] = sp.Integer(rng.randint(0, 1))
                        elif str(s).startswith(("tau_max", "delta")):
                            point[s] = sp.Rational(1, 50 if "tau_max" in str(s) else 500)
                        else:
                            point[s] = _rand(rng, bool(s.is_positive or s.is_nonnegative))
                args.append([Fraction(int(point[s].p), int(point[s].q)) for s in flat])
            values = dict(zip([f.name_out(j) for j in range(f.n_out())], _exact(f, args),
                              strict=True))
            assert set(values) <= set(outs)
            for k, v in values.items():
                expect = outs[k].xreplace(point).doit()
                flat = [expect[r, c] for c in range(expect.cols) for r in range(expect.rows)]
                assert [sp.Rational(x.numerator, x.denominator) for x in v] == flat, (entry, k)
