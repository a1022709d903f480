"""The float error bound of derive/codegen/float_bound.py (issue 23: the float tolerance derived
from each kernel's conditioning): it holds for random expressions evaluated in IEEE single
precision (NumPy float32, an evaluator independent of the one that computes the bound), it is
not vacuous (the errors come close to it), and it grows where the computation is ill
conditioned."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from elsync.derive.codegen import float_bound as FB

U1 = {"neg": lambda x: -x, "sq": lambda x: x * x, "sqrt": lambda x: ca.sqrt(ca.fabs(x)),
      "sin": ca.sin, "cos": ca.cos, "inv": lambda x: 1 / (1 + x * x), "twice": lambda x: 2 * x,
      "exp": lambda x: ca.exp(ca.sin(x))}
U2 = {"add": lambda x, y: x + y, "sub": lambda x, y: x - y, "mul": lambda x, y: x * y,
      "div": lambda x, y: x / (2 + ca.cos(y)), "fmin": ca.fmin, "fmax": ca.fmax,
      "select": lambda x, y: ca.if_else(x < y, x * y, x - y), "const": lambda x, y: 0.1 * x + y}


def _expr(rng: np.random.Generator, leaves: list, depth: int) -> ca.SX:
    if depth == 0 or rng.random() < 0.15:
        return leaves[rng.integers(len(leaves))]
    if rng.random() < 0.4:
        return U1[rng.choice(list(U1))](_expr(rng, leaves, depth - 1))
    return U2[rng.choice(list(U2))](_expr(rng, leaves, depth - 1), _expr(rng, leaves, depth - 1))


_F32 = {ca.OP_ADD: np.add, ca.OP_SUB: np.subtract, ca.OP_MUL: np.multiply,
        ca.OP_DIV: np.divide, ca.OP_NEG: np.negative, ca.OP_SQ: lambda x: x * x,
        ca.OP_TWICE: lambda x: x + x, ca.OP_INV: lambda x: np.float32(1) / x,
        ca.OP_SQRT: np.sqrt, ca.OP_FABS: np.abs, ca.OP_SIN: np.sin, ca.OP_COS: np.cos,
        ca.OP_EXP: np.exp, ca.OP_ASSIGN: lambda x: x,
        ca.OP_FMIN: lambda x, y: np.where(x <= y, x, y),
        ca.OP_FMAX: lambda x, y: np.where(x >= y, x, y),
        ca.OP_LT: lambda x, y: (x < y).astype(np.float32),
        ca.OP_LE: lambda x, y: (x <= y).astype(np.float32),
        ca.OP_IF_ELSE_ZERO: lambda c, y: np.where(c != 0, y, np.float32(0)),
        ca.OP_NOT: lambda x: (x == 0).astype(np.float32)}


def _float32(f: ca.Function, x: np.ndarray) -> np.ndarray:
    """``f`` run instruction by instruction in float32 (the float build's arithmetic)."""
    work: dict[int, np.ndarray] = {}
    out = np.zeros((x.shape[0], f.numel_out(0)), dtype=np.float32)
    with np.errstate(all="ignore"):
        for k in range(f.n_instructions()):
            op, a, r = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
            if op == ca.OP_INPUT:
                work[r[0]] = x[:, a[1]].astype(np.float32)
            elif op == ca.OP_OUTPUT:
                out[:, r[1]] = work[a[0]]
            elif op == ca.OP_CONST:
                work[r[0]] = np.full(x.shape[0], f.instruction_constant(k), dtype=np.float32)
            else:
                n_args = 1 if op in (ca.OP_NEG, ca.OP_SQ, ca.OP_TWICE, ca.OP_INV, ca.OP_SQRT,
                                     ca.OP_FABS, ca.OP_SIN, ca.OP_COS, ca.OP_EXP,
                                     ca.OP_ASSIGN, ca.OP_NOT) else 2
                work[r[0]] = _F32[op](*(work[i] for i in a[:n_args])).astype(np.float32)
    return out


@pytest.mark.parametrize("seed", range(12))
def test_the_bound_holds_for_random_expressions(seed):
    rng = np.random.default_rng(seed)
    x = ca.SX.sym("x", 3)
    leaves = [x[0], x[1], x[2]]
    f = ca.Function("f", [x], [ca.vertcat(*[_expr(rng, leaves, 6) for _ in range(4)])])
    pts = rng.uniform(-2, 2, (400, 3)).astype(np.float32).astype(float)  # float inputs
    d = np.array(f.map(400)(pts.T)).T  # double reference
    got = _float32(f, pts).astype(float)
    E = FB.bound(f, [pts])[0]
    keep = np.isfinite(E) & np.isfinite(d)
    assert keep.mean() > 0.5  # most entries are decided
    excess = np.abs(got - d)[keep] - FB.SLACK * E[keep]
    assert np.all(excess <= 0), float(np.max(excess))


def test_the_bound_is_not_vacuous_and_follows_the_conditioning():
    x, y, w = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("w")
    # (x + y) - w at w = x: y in exact arithmetic, the float error is the rounding of x + y
    f = ca.Function("f", [ca.vertcat(x, y, w)], [(x + y) - w])
    for big in (1.0, 1e3, 1e6):
        pts = np.array([[big, 0.1, big], [big, 0.3, big]]).astype(np.float32).astype(float)
        E = FB.bound(f, [pts])[0][:, 0]
        got = _float32(f, pts)[:, 0].astype(float)
        assert np.all(np.abs(got - pts[:, 1]) <= FB.SLACK * E)
        assert E[0] >= big * FB.U  # grows with the cancelled magnitude
    rng = np.random.default_rng(0)
    z = ca.SX.sym("z", 2)
    g = ca.Function("g", [z], [ca.sin(z[0]) * z[1] + z[0] / (3 + z[1] ** 2)])
    pts = rng.uniform(-3, 3, (2000, 2)).astype(np.float32).astype(float)
    ratio = np.abs(_float32(g, pts)[:, 0] - np.array(g.map(2000)(pts.T)).ravel()) / \
        FB.bound(g, [pts])[0][:, 0]
    assert 0.1 < float(np.max(ratio)) <= FB.SLACK  # tight within an order of magnitude


def test_an_undecided_decision_is_not_compared():
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [ca.if_else(x * 3 < 1, 0.0, 1.0)])
    E = FB.bound(f, [np.array([[1.0 / 3.0], [0.2]])])[0][:, 0]
    assert np.isinf(E[0]) and E[1] == 0.0


def test_an_unknown_instruction_is_a_typed_error():
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [ca.erf(x)])
    from elsync.derive.codegen.errors import CodegenError

    with pytest.raises(CodegenError, match="has no float error rule"):
        FB.bound(f, [np.array([[0.5]])])
