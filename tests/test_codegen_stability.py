"""Closed-form Lyapunov blocks and the forward-Euler step bound."""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import sympy as sp

from elsync.derive.codegen.laws import BOUND, bound_functions, newton_step
from elsync.derive.codegen.stability import NEWTON_STEPS, euler_bound, p_blocks
from elsync.derive.proofs import closedloop


def test_closed_form_P_solves_block_lyapunov():
    g = closedloop.Gains.symbols(1)
    kp, kv, q = g.k_p, g.k_v, g.Q
    p11, p12, p22 = closedloop.closed_form_blocks(kp, kv, q)
    n = 3
    I, Z = sp.eye(n), sp.zeros(n, n)
    A = sp.Matrix(sp.BlockMatrix([[Z, I], [-kp * I, -kv * I]]))
    P = sp.Matrix(sp.BlockMatrix([[p11 * I, p12 * I], [p12 * I, p22 * I]]))
    assert sp.simplify(P * A + A.T * P + q * sp.eye(2 * n)) == sp.zeros(2 * n, 2 * n)
    assert sp.simplify(p12 - q / (2 * kp)) == 0
    assert sp.simplify(p22 - q * (1 + kp) / (2 * kp * kv)) == 0
    # positive definite: p11 > 0 and det of the 2x2 block > 0
    assert sp.simplify(sp.factor(p11 * p22 - p12**2)).is_positive


def _bound_fn():
    kp, kv, q, g = (ca.SX.sym(s) for s in ("kp", "kv", "q", "g"))
    p12, p22 = p_blocks(kp, kv, q)
    return ca.Function("b", [kp, kv, q, g], [euler_bound(kv, kp, p12, p22, g)])


def test_p_blocks_is_the_closed_form_of_closedloop():
    """p_blocks converts closedloop.closed_form_blocks: equal at random gains (exact formula)."""
    kp, kv, q = (ca.SX.sym(s) for s in ("kp", "kv", "q"))
    f = ca.Function("p", [kp, kv, q], list(p_blocks(kp, kv, q)))
    rng = np.random.default_rng(1)
    for _ in range(50):
        a, b, c = 10 ** rng.uniform(-2, 3, 3)
        p12, p22 = (float(x) for x in f(a, b, c))
        assert abs(p12 - c / (2 * a)) <= 1e-14 * p12
        assert abs(p22 - c * (1 + a) / (2 * a * b)) <= 1e-14 * p22


def test_euler_bound_matches_roots():
    f = _bound_fn()
    rng = np.random.default_rng(0)
    for _ in range(3000):
        kp, kv, q = 10 ** rng.uniform(-2, 4), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-2, 2)
        g = 0.0 if rng.random() < 0.1 else 10 ** rng.uniform(-6, 10)
        p12, p22 = q / (2 * kp), q * (1 + kp) / (2 * kp * kv)
        roots = np.roots([1, kv, kp + g * p22, g * p12])
        exact = min(2 * -z.real / abs(z) ** 2 for z in roots if abs(z) > 0)
        assert abs(float(f(kp, kv, q, g)) - exact) <= 1e-6 * exact


def test_bound_separates_stable_from_unstable_euler_steps():
    """Discrete loop of the frozen linearization (e_q, e_qd, y): spectral radius of I + h J."""
    f = _bound_fn()
    kp, kv, q = 50.0, 10.0, 10.0
    p12, p22 = q / (2 * kp), q * (1 + kp) / (2 * kp * kv)
    for g in (0.0, 1.0, 1e3, 1e6):
        h = float(f(kp, kv, q, g))
        J = np.array([[0, 1, 0], [-kp, -kv, 1], [-g * p12, -g * p22, 0]])
        radius = [max(abs(np.linalg.eigvals(np.eye(3) + s * h * J))) for s in (0.99, 1.01)]
        assert radius[0] < 1 < radius[1] or (g == 0 and radius[0] <= 1 + 1e-12)


def test_min_over_gain_interval_is_at_an_end():
    """min over g in [0, g_up] of h(g) == min(h(0), h(g_up)): what step_bound evaluates."""
    f = _bound_fn()
    gs = np.concatenate([[0.0], np.logspace(-4, 10, 300)])
    for kp, kv, q in ((50, 10, 10), (1, 0.1, 1), (1000, 5, 0.1), (0.1, 30, 3), (5, 50, 1)):
        h = np.array([float(f(kp, kv, q, g)) for g in gs])
        prefix = np.minimum.accumulate(h)
        assert np.all(prefix >= np.minimum(h[0], h) * (1 - 1e-12)), (kp, kv, q)


def _mp_bound(kp, kv, q, g):
    import mpmath

    with mpmath.workdps(40):
        p12, p22 = q / (2 * kp), q * (1 + kp) / (2 * kp * kv)
        roots = mpmath.polyroots([1, kv, kp + g * p22, g * p12], maxsteps=200, extraprec=200)
        return float(min(2 * -mpmath.re(z) / abs(z) ** 2 for z in roots if abs(z) > 0))


def test_euler_bound_accuracy_vs_40_digit_roots():
    """Stated accuracy of the libm-free bound: relative error <= 1e-8 (docstring)."""
    f = _bound_fn()
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(1500):
        kp, kv, q = 10 ** rng.uniform(-2, 4), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-2, 2)
        g = 10 ** rng.uniform(-6, 10)
        exact = _mp_bound(kp, kv, q, g)
        worst = max(worst, abs(float(f(kp, kv, q, g)) - exact) / exact)
    assert worst <= 1e-8, worst


def test_euler_bound_near_triple_root():
    """Cubic close to (s + a)^3 (the slowest case for Newton): still within 1e-8."""
    f = _bound_fn()
    rng = np.random.default_rng(8)
    worst, cases = 0.0, 0
    for _ in range(1500):
        kv, q = 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-2, 2)
        a = kv / 3 * (1 + rng.uniform(-1e-6, 1e-6))
        kp = (3 * a * a - a**3 / kv) / (1 + a**3 / kv)
        if kp <= 0:
            continue
        g = 2 * kp * a**3 / q * (1 + rng.uniform(-1e-5, 1e-5))
        exact = _mp_bound(kp, kv, q, g)
        worst = max(worst, abs(float(f(kp, kv, q, g)) - exact) / exact)
        cases += 1
    assert cases > 500 and worst <= 1e-8, (cases, worst)


def test_generated_kernels_use_no_transcendental_libm():
    """Only correctly rounded operations: sqrt, fabs, fmin, fmax (bit-identical on any libm)."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "generated" / "spacecraft"
    for name in ("spacecraft_kernels.c", "spacecraft_kernels_f32.c"):
        calls = set(re.findall(r"(?<![\w.])([a-z]\w*)\s*\(", (root / name).read_text()))
        bad = calls & {"sin", "cos", "tan", "acos", "asin", "atan", "atan2", "pow", "exp", "log",
                       "cbrt", "sinf", "cosf", "acosf", "powf", "expf", "logf", "cbrtf"}
        assert not bad, (name, bad)


def _double_root_cases(count):
    """(kp, kv, q, g) with g a relative 1e-10 .. 1e-4 away from a double root of the cubic (the
    other slow case for Newton: linear convergence until the distance reaches the separation)."""
    rng = np.random.default_rng(9)
    gs = sp.Symbol("g")
    out = []
    while len(out) < count:
        kp, kv, q = (sp.Rational(10 ** float(rng.uniform(lo, hi))).limit_denominator(10**6)
                     for lo, hi in ((-2, 4), (-2, 3), (-2, 2)))
        p12, p22 = q / (2 * kp), q * (1 + kp) / (2 * kp * kv)
        b, c, d = kv, kp + gs * p22, gs * p12
        disc = sp.Poly(18 * b * c * d - 4 * b**3 * d + b**2 * c**2 - 4 * c**3 - 27 * d**2, gs)
        for r in np.roots([float(x) for x in disc.all_coeffs()]):
            if abs(r.imag) < 1e-9 * abs(r) and r.real > 0:
                for rel in (1e-4, 1e-7, 1e-10):
                    out.append((float(kp), float(kv), float(q),
                                float(r.real) * (1 + rel * rng.choice([-1, 1]))))
    return out


def test_euler_bound_near_double_root():
    """Two close real roots: within 1e-8 of the 40-digit bound (the convergence test must not
    stop in Newton's linear phase)."""
    f = _bound_fn()
    worst = 0.0
    for kp, kv, q, g in _double_root_cases(150):
        exact = _mp_bound(kp, kv, q, g)
        worst = max(worst, abs(float(f(kp, kv, q, g)) - exact) / exact)
    assert worst <= 1e-8, worst


@functools.lru_cache(maxsize=1)
def _bound_kernels():
    return bound_functions("t", 1)  # built once: CasADi construction dominates a step


def _newton_steps(kp, kv, q, g, eps=2.0**-52):
    """Newton steps the wrapper's loop runs (bound_newton calls until done)."""
    fs = _bound_kernels()
    b = np.array(fs["bound_start"](k_p=kp, k_v=kv, Q=q, S=1.0, Lambda=0.0,
                                   m_min=1.0, m_k=1.0, w2=g, dtau2=0.0, eps=eps)["bound"],
                 dtype=float).ravel()
    steps = 0
    while b[BOUND.index("done")] == 0:
        b = newton_step(fs["bound_newton"], b)
        steps += 1
        assert steps <= NEWTON_STEPS
    assert np.array_equal(newton_step(fs["bound_newton"], b), b)  # a done state is kept
    return steps


def test_newton_steps_are_few_and_done_states_are_fixed():
    """From the start next to the real root the loop is short: over random gains and g in
    [1e-6, 1e10], median 1 step and at most 12 (the old bracketed start needed 8 and 32);
    next to a triple root, where Newton is linear, still well within NEWTON_STEPS."""
    rng = np.random.default_rng(3)
    steps = []
    for _ in range(400):
        kp, kv, q = 10 ** rng.uniform(-2, 4), 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-2, 2)
        steps.append(_newton_steps(kp, kv, q, 10 ** rng.uniform(-6, 10)))
    assert np.median(steps) <= 2 and max(steps) <= 12, (np.median(steps), max(steps))
    kv = 3.0
    a = kv / 3
    kp = (3 * a * a - a**3 / kv) / (1 + a**3 / kv)
    assert _newton_steps(kp, kv, 1.0, 2 * kp * a**3) <= NEWTON_STEPS - 8  # a triple root
    assert _newton_steps(50.0, 10.0, 10.0, 1e3, eps=2.0**-23) <= 12  # float tolerance
