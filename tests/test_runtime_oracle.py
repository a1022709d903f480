"""C runtime (generated library + csrc/elsnet.c) against the independent NumPy oracle."""

from __future__ import annotations

import numpy as np
import pytest

from elsync.runtime.oracle import Oracle, simulate_oracle
from elsync.runtime.scenario import load
from elsync.runtime.simulate import initial_state, simulate

# Fixed-step RK4 at dt = 1e-4 for 0.3 s through the saturated start: the same arithmetic in a
# different order, so the runs agree to rounding growth. Tolerance on every state entry:
RK4_TOL = 1e-8
# C DOPRI5 vs SciPy RK45 (same tableau, different step controllers) at rtol 1e-10, 0.3 s through
# the saturation kinks, where the two step sequences differ: measured 1.0e-6 (masked) and
# 1.0e-5 (full, not run here: its SciPy run takes minutes); a wrong law gives O(1e-1).
DOPRI_TOL = 1e-5


def _structure(name: str, overrides: dict, structure: str):
    sc = load(name, overrides)
    if structure not in sc.system.structures:
        pytest.skip(f"the generated library does not implement {structure!r} yet")
    return load(name, {**overrides, "estimates": {**overrides.get("estimates", {}),
                                                  "structure": structure}})


@pytest.mark.parametrize("structure", ["full", "masked"])
def test_rhs_matches_at_random_states(structure: str) -> None:
    sc = _structure("paper_mu1", {"estimates": {"init": "truth_fraction", "fraction": 0.5}},
                    structure)
    rng = np.random.default_rng(1)
    from elsync.runtime import native
    from elsync.runtime.simulate import config

    lib = native.load("spacecraft")
    net = native.Network(lib, config(sc))
    orc = Oracle(sc)
    for _ in range(20):
        y = initial_state(sc) + 0.3 * rng.standard_normal(net.state_size)
        t = float(rng.uniform(0, 60))
        dc, _ = net.eval(t, y)
        do = orc.rhs(t, y)
        np.testing.assert_allclose(dc, do, rtol=1e-12, atol=1e-11)
    net.close()


@pytest.mark.parametrize("structure", ["full", "masked"])
def test_rk4_trajectories_agree(structure: str) -> None:
    sc = _structure("paper_mu1", {"output": {"t_final": 0.3},
                                  "integrator": {"method": "rk4", "dt": 1e-4}}, structure)
    res = simulate(sc)
    _, Y, _, _ = simulate_oracle(sc)
    assert np.abs(res.y - Y).max() < RK4_TOL


def test_dopri_against_scipy() -> None:
    """Masked structure: the full one is pinned by the RK4 and right-hand-side tests above
    (C DOPRI5 and SciPy RK45 step differently across the saturation kinks: docs/runtime.md)."""
    sc = load("paper_mu100_masked", {"output": {"t_final": 0.3},
                              "integrator": {"rtol": 1e-10, "atol": 1e-12}})
    res = simulate(sc)
    _, Y, _, _ = simulate_oracle(sc)
    assert np.abs(res.y - Y).max() < DOPRI_TOL


@pytest.mark.parametrize("structure", ["full", "masked"])
def test_structure_reaches_the_c_kernels(structure: str) -> None:
    """Masked-out Theta entries (layout.json masks) have rate exactly 0 in the C runtime; under
    `full` every Theta entry moves (the mask really is passed to the kernels)."""
    sc = _structure("paper_mu1", {"output": {"t_final": 0.2}}, structure)
    res = simulate(sc)
    for k, a in enumerate(sc.agents):
        mask = sc.system.mask_vector(a.leader, structure)
        est = res.estimates(k)
        moved = np.any(est[1:] != est[0], axis=0)
        theta = np.zeros(mask.size, bool)
        for m in sc.system.members(a.leader):
            if m.mask:
                theta[m.offset:m.offset + m.size] = True
        assert not np.any(moved[theta & (mask == 0)]), a.id
        if structure == "full":
            assert np.all(moved[theta]), a.id


def test_fast_path_gate_sends_any_nonfinite_state_to_the_checked_api() -> None:
    """elsnet.c takes the unchecked kernels only when every state entry is finite (its
    ``finite_all``, an exponent-bit test): a NaN or an Inf at any position of y must reach the
    checked API, which reports a library error; subnormal, signed-zero and large entries are
    finite and evaluate to the same bits through both paths. (y[0:2n], the unhedged reference
    model, is not a library input: a NaN there only reaches dy.)"""
    from elsync.runtime import native
    from elsync.runtime.errors import SimulationError
    from elsync.runtime.simulate import config

    sc = load("paper_mu1", {"estimates": {"init": "truth_fraction", "fraction": 0.5}})
    lib = native.load("spacecraft")
    nets = [native.Network(lib, config(sc)) for _ in range(2)]
    nets[1].set_checked(True)
    y0 = initial_state(sc)
    rng = np.random.default_rng(7)
    n2 = 2 * len(sc.system.q)
    positions = sorted({n2, y0.size - 1,
                        *(n2 + rng.choice(y0.size - n2, 40, replace=False)).tolist()})
    for pos in positions:
        for bad in (np.nan, np.inf, -np.inf):
            y = y0.copy()
            y[pos] = bad
            with pytest.raises(SimulationError):
                nets[0].eval(0.5, y)
        for odd in (-0.0, 5e-324, -2.2250738585072014e-308, 1e4):
            y = y0.copy()
            y[pos] = odd
            checked = nets[1].eval(0.5, y)  # finite results at these values: OK
            fast = nets[0].eval(0.5, y)
            np.testing.assert_array_equal(fast[0], checked[0])
            np.testing.assert_array_equal(fast[1], checked[1])
    for net in nets:
        net.close()
