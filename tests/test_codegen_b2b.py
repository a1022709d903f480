"""Back-to-back: C kernels vs CasADi (0 ULP, fresh vectors), vs the symbolic model (the
lambdified derive.proofs.closedloop expressions, <= 1e-12 relative), and the float build vs double;
for the paper's spacecraft, the pendulum, spacecraft_full (non-diagonal inertia) and the
leaders-only library of planar_arm2 (generated under the recorded override: its follower law
needs M2M1, which has no finite form; every kernel it has is checked)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from conftest import derivation, kernel_libs

from elsync.derive.codegen import golden
from elsync.derive.codegen.casadi_expr import tree_size
from elsync.derive.codegen.laws import INVERTING, build
from elsync.derive.codegen.selftest import PIVOTS, condition, inverse_constant, kappa_ratio

# spacecraft_mrp (slow: about 3 min): its follower kernel's SymPy laws are a 45e6-node tree
# over 11 000 distinct nodes (the cross-agent phi as sums of products), so they are evaluated by
# a memoized walk over the DAG (_DagFunction) instead of lambdify.
SYSTEMS = ("spacecraft", "pendulum", "spacecraft_full", "planar_arm2",
           pytest.param("spacecraft_mrp", marks=[pytest.mark.slow, pytest.mark.xdist_group("mrp")]))
LEADERS_ONLY = {"planar_arm2"}  # generated with the override (its failed checks allowed)
OVERRIDE = LEADERS_ONLY | {"spacecraft_mrp"}  # Theorems 1 and 2 fail (findings 6-7)
N_VECTORS = 200


@pytest.fixture(scope="module", params=SYSTEMS)
def env(request, tmp_path_factory):
    """(derivation, laws, double library, float library) on the test run's published tree of
    the system (tests/conftest.py; the MRP one is the session's mrp_published)."""
    name = request.param
    der = derivation(name)
    if name == "spacecraft_mrp":
        folder = request.getfixturevalue("mrp_published").folder
    else:
        folder = request.getfixturevalue("published")(name, name in OVERRIDE).folder
    laws = build(der)
    assert laws.has_follower == (name not in LEADERS_ONLY)
    lib, flib = kernel_libs(folder, tmp_path_factory.mktemp(f"b2b_{name}"))
    return der, laws, lib, flib


def _sizes(f):
    return [f.nnz_out(i) for i in range(f.n_out())]


def test_zero_ulp_fresh_vectors(env):
    _, laws, lib, _ = env
    for f in laws.functions.values():
        rng = np.random.default_rng(12345)
        for _ in range(N_VECTORS):
            ins = golden.sample(f, rng)
            want = np.concatenate(golden.evaluate(f, ins))
            got = np.concatenate(lib.call(f.name(), ins, _sizes(f)))
            assert got.view(np.uint64).tolist() == want.view(np.uint64).tolist(), f.name()


def test_float_build_close_to_double(env):
    """Same float-representable inputs, the self-test's rules (derive.codegen.selftest):
    error relative to the kernel's full-scale output (max |d| over all vectors: a per-vector
    relative error is cancellation-limited) for every kernel but the M-inverting ones
    (laws.INVERTING), which are drawn on their domain (M positive definite) and bounded per
    vector by C_n kappa(M) u |y|; the M-factorizing ones (selftest.PIVOTS) are compared where
    M is positive definite, their pivots by the kappa rule, their other outputs at full scale
    with each vector's error over kappa(M) (fresh vectors, not the golden ones)."""
    der, laws, lib, flib = env
    for entry, f in laws.functions.items():
        rng = np.random.default_rng(7)
        pairs = INVERTING.get(entry)
        names = list(f.name_out())
        err, scale, worst, piv_worst = 0.0, 1e-30, 0.0, 0.0
        for _ in range(N_VECTORS):
            ins = golden.sample(f, rng)
            if pairs:
                ins = golden.on_domain(f, ins, rng, (laws.functions["mass_matrix"], pairs))
            ins = [x.astype(np.float32).astype(float) for x in ins]
            refs = lib.call(f.name(), ins, _sizes(f))
            gots = [y.astype(float) for y in flib.call(f.name(), ins, _sizes(f))]
            solve = 1.0
            if entry in PIVOTS:
                at = names.index("piv")
                if not np.all(refs[at] > 0):
                    continue  # M not positive definite: the pivots are meaningless in float
                named = dict(zip(f.name_in(), ins, strict=True))
                solve = condition(lib, der.spec.name, named, (PIVOTS[entry],), entry)
                piv_worst = max(piv_worst, kappa_ratio([refs[at]], [gots[at]], solve))
                refs, gots = refs[:at] + refs[at + 1:], gots[:at] + gots[at + 1:]
            if pairs:
                named = dict(zip(f.name_in(), ins, strict=True))
                kappa = condition(lib, der.spec.name, named, pairs, entry)
                worst = max(worst, kappa_ratio(refs, gots, kappa))
                continue
            ref, got = np.concatenate(refs), np.concatenate(gots)
            err = max(err, np.max(np.abs(got - ref)) / solve)
            scale = max(scale, np.max(np.abs(ref)))
        if pairs:
            assert 0 < worst <= inverse_constant(der.spec.n), (f.name(), worst)
        else:
            assert err <= 1e-5 * scale, (f.name(), err / scale)
        assert piv_worst <= inverse_constant(der.spec.n), (f.name(), piv_worst)


# ---- the symbolic model: the closedloop expressions the proofs consume (derive.proofs.closedloop)
# ---- No second writing of the laws here: the C kernels are compared with the very SymPy objects
# code generation converted (Laws.sympy), lambdified; the one independent numeric oracle is
# runtime/oracle.py (written from the equation spec).

ENTRIES = ("plant", "leader_control_rates", "follower_control_rates")


def _lambdified(laws, entry):
    ins = laws.inputs_sympy[entry]
    f = laws.functions[entry]
    # column-major flattening, as the kernels' arrays (SymPy iterates row-major)
    args = [[ins[nm][r, c] for c in range(ins[nm].cols) for r in range(ins[nm].rows)]
            for nm in f.name_in()]
    outs = laws.sympy[entry]
    big = {k: tree_size(list(sp.Matrix(outs[k])), DAG_TREE) > DAG_TREE for k in outs}
    return {k: (_DagFunction(args, outs[k]) if big[k] else
                sp.lambdify(args, outs[k], modules="numpy"))
            for k in f.name_out() if k in outs}


DAG_TREE = 1_000_000  # above this tree size (shared subtrees counted each time): _DagFunction
_FLOAT = {sp.sin: math.sin, sp.cos: math.cos, sp.tan: math.tan, sp.exp: math.exp,
          sp.log: math.log, sp.Abs: abs, sp.sign: lambda x: float(np.sign(x)),
          sp.Min: min, sp.Max: max}


class _DagFunction:
    """The matrix E at double inputs by one walk over its DAG (each distinct node once, IEEE
    double operations in SymPy's argument order), compiled once into a list of operations;
    returns rows x cols like lambdify."""

    def __init__(self, args: list[list[sp.Symbol]], E: sp.MatrixBase) -> None:
        self.E = sp.Matrix(E)
        # inputs by equality (SymPy's cache may hand back an equal symbol object), nodes by id
        inputs = {x: k for k, x in enumerate(s for group in args for s in group)}
        self.n_in = len(inputs)
        slot: dict[int, int] = {}
        n_slots = self.n_in
        keep: list[sp.Basic] = []  # keeps every node alive, so ids stay unique
        program: list[tuple] = []
        for root in self.E:
            stack = [(root, False)]
            while stack:
                e, done = stack.pop()
                if id(e) in slot:
                    continue
                if e.is_Symbol:
                    slot[id(e)] = inputs[e]  # KeyError: a symbol that is not an input
                    keep.append(e)
                    continue
                if e.is_Number:
                    slot[id(e)] = n_slots
                    n_slots += 1
                    program.append(("const", float(e), ()))
                    keep.append(e)
                    continue
                if not done:
                    stack.append((e, True))
                    stack.extend((x, False) for x in e.args if id(x) not in slot)
                    continue
                ins = tuple(slot[id(x)] for x in e.args)
                if e.is_Add:
                    op = ("add", None, ins)
                elif e.is_Mul:
                    op = ("mul", None, ins)
                elif e.is_Pow:
                    op = ("pow", None, ins)
                elif e.func in _FLOAT:
                    op = ("call", _FLOAT[e.func], ins)
                else:
                    raise TypeError(f"no double evaluation for {e.func.__name__}")
                slot[id(e)] = n_slots
                n_slots += 1
                program.append(op)
                keep.append(e)
        self.program, self.keep = program, keep
        self.out = [slot[id(e)] for e in self.E]

    def __call__(self, *values: list[float]) -> np.ndarray:
        v = [float(x) for g in values for x in g]
        if len(v) != self.n_in:
            raise ValueError("wrong number of inputs")
        for kind, f, ins in self.program:
            if kind == "const":
                v.append(f)
            elif kind == "add":
                acc = v[ins[0]]
                for k in ins[1:]:
                    acc += v[k]
                v.append(acc)
            elif kind == "mul":
                acc = v[ins[0]]
                for k in ins[1:]:
                    acc *= v[k]
                v.append(acc)
            elif kind == "pow":
                v.append(v[ins[0]] ** v[ins[1]])
            else:
                v.append(f(*[v[k] for k in ins]))
        return np.array([v[k] for k in self.out], float).reshape(self.E.rows, self.E.cols)


def test_c_matches_closedloop_expressions(env):
    _, laws, lib, _ = env
    entries = [e for e in ENTRIES if laws.has_follower or not e.startswith("follower")]
    assert set(entries) <= set(laws.functions)
    for entry in entries:
        f = laws.functions[entry]
        fns = _lambdified(laws, entry)
        rng = np.random.default_rng(99)
        for _ in range(N_VECTORS):
            ins = golden.sample(f, rng)
            got = dict(zip(f.name_out(), lib.call(f.name(), ins, _sizes(f)), strict=True))
            for k, y in got.items():
                if k == "piv":  # plant's positive-definiteness check (test_codegen_layout)
                    continue
                e = np.asarray(fns[k](*[list(x) for x in ins]), float).ravel(order="F")
                # floor 1: dtau_ad = tau - tau_ad cancels to ~1e-17 where the torques are O(1)
                scale = max(float(np.max(np.abs(e))), 1.0) if e.size else 1.0
                err = float(np.max(np.abs(y - e))) / scale if e.size else 0.0
                assert err <= 1e-12, (entry, k, y, e)


def test_dag_function_agrees_with_lambdify():
    """The oracle of the large kernels against lambdify on a small expression of every kind."""
    x, y = sp.symbols("x y", real=True)
    shared = sp.sin(x) * y + sp.Rational(1, 3)
    E = sp.Matrix([[shared**2 + sp.Min(x, y) * shared, sp.Max(x, -y) / (1 + x**2)],
                   [sp.sqrt(1 + y**2) * sp.cos(shared), sp.Abs(x - y) * sp.sign(y)]])
    dag, lam = _DagFunction([[x], [y]], E), sp.lambdify([[x], [y]], E, modules="numpy")
    for v in ([0.3], [-1.7]), ([2.5], [0.25]), ([-0.5], [-3.0]):
        np.testing.assert_allclose(dag(*v), lam(*v), rtol=1e-14, atol=1e-15)
