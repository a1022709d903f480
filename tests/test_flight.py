"""The discrete-time flight loop on the host (SIL, issue 22): runtime/flight.py and
runtime/csrc/flight_ctl.c. The continuous-time runtime is the oracle of what the loop converges to;
the library's own *_step is the oracle of the unguarded update."""

from __future__ import annotations

import numpy as np
import pytest

from elsync.runtime import errors as E
from elsync.runtime import flight
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate


def _sc(t_final: float, rate: float, name: str = "paper_mu1", dt: float | None = None):
    return load(name, {"output": {"t_final": t_final, "dt": dt or 1.0 / rate * 10},
                       "flight": {"rate_hz": rate}})


def test_a_run_is_reproduced_bit_for_bit() -> None:
    sc = _sc(0.05, 10000.0)
    a = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"))
    b = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"))
    assert a.digest == b.digest and a.periods == 501
    assert np.array_equal(a.result.y, b.result.y)
    f = flight.simulate_flight(sc, flight.InProcess(sc.system, "float"))
    assert f.digest != a.digest and f.precision == "float"


class _Recorder(flight.InProcess):
    """InProcess that keeps every response frame."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)  # type: ignore[arg-type]
        self.frames: list[np.ndarray] = []

    def period(self, meas: np.ndarray, n_out: int) -> np.ndarray:
        out = super().period(meas, n_out)
        self.frames.append(out)
        return out


def test_unguarded_update_is_the_librarys_step_where_a_step_is_accepted() -> None:
    """Where the library's *_step accepts dt, the flight side's control_rates + forward Euler
    gives exactly its bits (status, torques, every estimate): compared on the first period, for
    every agent whose step was accepted (leaders and a follower at 10 kHz)."""
    for prec in ("double", "float"):
        sc = _sc(0.001, 10000.0, dt=0.001)
        g, u = _Recorder(sc.system, prec), _Recorder(sc.system, prec)
        flight.simulate_flight(sc, g, guard=True)
        flight.simulate_flight(sc, u, guard=False)
        lay = flight.layout(sc)
        ks, _ = flight._positions(sc)
        at, accepted = 0, []
        for k in ks:
            size = 2 + 4 * lay.n + lay.est_len[k]
            gf, uf = g.frames[0][at:at + size], u.frames[0][at:at + size]
            if gf[0] == 0:
                accepted.append(sc.agents[k].leader)
                assert np.array_equal(gf[2:], uf[2:]), (prec, k)  # dt_max: 0 unguarded
            at += size
        assert True in accepted and False in accepted, accepted


def test_a_rate_below_the_step_bound_is_refused_and_reported() -> None:
    """At 1 kHz the paper's gains give dt > dt_max for most agents (the bound scales with the
    agent's smallest inertia eigenvalue): those steps refuse (status 6, <SYS>_E_DT_UNSTABLE) with
    zero torque and estimates kept, and the run reports which agents and how often."""
    sc = _sc(0.02, 1000.0, dt=0.01)
    run = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"))
    assert run.dt_max < 1e-3
    assert {1, 2, 3, 5, 6} <= set(run.refusals) and 4 not in run.refusals
    assert all(set(d) == {6} for d in run.refusals.values())
    n = sc.system.n
    for k, a in enumerate(sc.agents):
        tau = run.result.sig[-1, 2 * n + 4 * n * k + 2 * n:2 * n + 4 * n * k + 3 * n]
        assert (np.all(tau == 0.0)) == (a.id in run.refusals), a.id


def test_the_loop_converges_to_the_continuous_runtime_at_first_order() -> None:
    """Halving the control period halves the distance to the continuous-time trajectory
    (forward Euler on the estimates, zero-order hold on the torques): the discrete loop is the
    continuous one's discretization, not another system."""
    t_final, dt_out = 0.02, 0.01
    ref = simulate(load("paper_mu100", {"output": {"t_final": t_final, "dt": dt_out},
                                        "integrator": {"rtol": 1e-10, "atol": 1e-12}}))
    errs = []
    # (below ~100 kHz the paper network's lightest agents' Euler update is not yet in its
    # asymptotic range: their step bound dt_max is 0.5-4 us at t = 0)
    for rate in (100000.0, 200000.0, 400000.0):
        sc = _sc(t_final, rate, "paper_mu100", dt=dt_out)
        run = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"), guard=False)
        assert run.result.y.shape == ref.y.shape
        errs.append(float(np.abs(run.result.y - ref.y).max()))
    assert errs[0] > errs[1] > errs[2]
    for a, b in zip(errs, errs[1:], strict=False):
        assert 1.7 < a / b < 3.2, errs


def test_metrics_of_a_flight_run_use_the_runtimes_definitions() -> None:
    from elsync.runtime import metrics

    sc = _sc(0.1, 10000.0, dt=0.01)
    m = metrics.metrics(flight.simulate_flight(sc, flight.InProcess(sc.system, "double")).result)
    assert set(m["agents"]) == {str(a.id) for a in sc.agents}
    assert m["integrator"].startswith("flight 10000 Hz")


@pytest.mark.parametrize("flight_table, item", [
    ({"rate_hz": 0.0}, "flight.rate_hz"),
    ({"rate_hz": 3e7}, "flight.rate_hz"),
    ({"rate_hz": 333.0}, "flight.rate_hz"),      # 60 s and 0.01 s are not whole periods
    ({"substeps": 0}, "flight.substeps"),
    ({"rate": 1000.0}, "flight"),
])
def test_flight_table_is_validated(flight_table: dict, item: str) -> None:
    with pytest.raises(E.ScenarioError) as exc:
        load("paper_mu1", {"flight": flight_table})
    assert exc.value.item.startswith(item) and item in str(exc.value)


def test_a_controller_of_another_system_is_refused() -> None:
    sc = _sc(0.01, 10000.0, dt=0.001)

    class Wrong(flight.InProcess):
        def hello(self) -> np.ndarray:
            h = super().hello()
            h[2] = 7  # NQ of another system
            return h

    with pytest.raises(E.FlightError, match="NQ 7"):
        flight.simulate_flight(sc, Wrong(sc.system, "double"))
    with pytest.raises(E.FlightError, match="precision"):
        flight.InProcess(sc.system, "half")


def test_the_bare_metal_executive_is_the_librarys_step_where_no_step_is_refused() -> None:
    """The generated executive (CRC-checked table, safe mode) around every agent gives the bits
    of the library's step on the whole network while no step is refused (4 MHz: every agent's
    dt_max is above the period); once a step is refused, safe mode holds zero torque."""
    sc = load("paper_mu1", {"output": {"t_final": 0.0002, "dt": 0.0001},
                            "flight": {"rate_hz": 4e6}})
    a = flight.simulate_flight(sc, flight.InProcess(sc.system, "double"))
    b = flight.simulate_flight(sc, flight.InProcess(sc.system, "double", executive=True))
    assert a.refusals == {} and a.digest == b.digest
    sc = _sc(0.005, 10000.0, dt=0.001)
    run = flight.simulate_flight(sc, flight.InProcess(sc.system, "double", executive=True))
    assert set(run.refusals) == {3, 5, 6}
