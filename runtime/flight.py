"""The discrete-time flight loop (issue 22): every agent's ``*_step`` at a fixed control rate,
torques held between samples, the plants and node 0 integrated on the host in between.

One loop for software- and processor-in-the-loop. The controllers sit behind a
:class:`Controller`: :class:`InProcess` runs ``csrc/flight_ctl.c`` with the generated library (in
float or double) in this process (SIL); a board runs the same source and answers the same frames
(``embedded/tools/pil_loop.py``, PIL). The host half is the same code in both: the reference
and the held-input RK4 of ``els_hold`` (double), so a PIL digest equals SIL's bit for bit when
the board computes the library's bits.

>>> from elsync.runtime.scenario import load
>>> sc = load("paper_mu1", {"output": {"t_final": 0.01, "dt": 0.001},
...                         "flight": {"rate_hz": 10000}})
>>> run = simulate_flight(sc, InProcess(sc.system, "float"))
>>> run.periods, run.result.y.shape[0], len(run.digest)
(101, 11, 64)

The library's ``*_step`` refuses a period longer than its forward-Euler bound dt_max (zero
torque, estimates kept); the run says which agents and how often. With the paper's gains the
bound is microseconds for the lightest agents:

>>> sorted(run.refusals), f"{run.dt_max:.1e} s"
([3, 5, 6], '5.5e-07 s')
>>> unguarded = simulate_flight(sc, InProcess(sc.system, "float"), guard=False)
>>> unguarded.refusals
{}
"""

from __future__ import annotations

import ctypes as C
import hashlib
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import native
from .build import FLIGHT_PRECISIONS, flight_library
from .errors import FlightError
from .scenario import Scenario, flight_settings
from .simulate import Layout, Result, config, initial_state, layout
from .system import SystemInfo

HELLO = 8  # reals of the hello frame (csrc/flight_ctl.h FLIGHT_HELLO)
MAGIC, VERSION = 20622, 1


class Controller(Protocol):
    """The flight side: frames of the library's real type in, frames out (flight_ctl.c)."""

    dtype: type

    def hello(self) -> np.ndarray: ...

    def configure(self, cfg: np.ndarray) -> None: ...

    def period(self, meas: np.ndarray, n_out: int) -> np.ndarray: ...

    def close(self) -> None: ...


class InProcess:
    """SIL: ``csrc/flight_ctl.c`` and the generated library of ``system`` in ``precision``, in
    this process (ctypes)."""

    def __init__(self, system: SystemInfo, precision: str = "double",
                 executive: bool = False) -> None:
        if precision not in FLIGHT_PRECISIONS:
            raise FlightError("precision", f"{precision!r}: expected one of {FLIGHT_PRECISIONS}")
        self.dtype = np.float32 if precision == "float" else np.float64
        self.name = f"sil-{precision}" + ("-executive" if executive else "")
        lib = C.CDLL(str(flight_library(system.name, precision, system.folder,
                                        executive=executive)))
        arr = np.ctypeslib.ndpointer(self.dtype, flags="C_CONTIGUOUS")
        lib.flight_hello.argtypes = [arr]
        lib.flight_configure.argtypes = [arr, C.c_int]
        lib.flight_period.argtypes = [arr, arr]
        self._lib = lib

    def hello(self) -> np.ndarray:
        out = np.zeros(HELLO, self.dtype)
        self._lib.flight_hello(out)
        return out

    def configure(self, cfg: np.ndarray) -> None:
        if self._lib.flight_configure(cfg, len(cfg)) != 0:
            raise FlightError("config", "the controller refused the configuration frame")

    def period(self, meas: np.ndarray, n_out: int) -> np.ndarray:
        out = np.zeros(n_out, self.dtype)
        self._lib.flight_period(meas, out)
        return out

    def close(self) -> None:
        pass


@dataclass
class FlightRun:
    """One flight-loop run: ``result`` (the runtime's Result, samples at output.dt, for
    :func:`runtime.metrics.metrics`), ``digest`` (SHA-256 of every response frame and of the
    plant states after every period), refusals (agent id -> {library status: periods})."""

    result: Result
    digest: str
    rate_hz: float
    substeps: int
    precision: str
    guard: bool
    controller: str
    periods: int
    refusals: dict[int, dict[int, int]]
    dt_max: float  # the smallest forward-Euler bound any step reported, s
    wall_s: float


def _positions(sc: Scenario) -> tuple[list[int], list[int]]:
    """(layout index of each controller position, predecessor position or -1): positions follow
    the evaluation order (leaders before their followers)."""
    index = {a.id: k for k, a in enumerate(sc.agents)}
    pos = {aid: p for p, aid in enumerate(sc.order)}
    ks = [index[aid] for aid in sc.order]
    preds = [-1 if sc.agents[k].leader else pos[sc.agents[k].pred] for k in ks]
    return ks, preds


class _Indices:
    """Where each value of the frames comes from and goes to: index arrays over y (layout
    order), the response frame (position order), the signals and the plant inputs u (N n)."""

    def __init__(self, sc: Scenario, lay: Layout, ks: list[int], preds: list[int],
                 est_len: list[int]) -> None:
        n = lay.n
        ar = np.arange
        self.meas = np.concatenate([ar(lay.off[k], lay.off[k] + 2 * n) for k in ks])
        status, dt_max, sig_src, sig_dst, tau_src, tau_dst = [], [], [], [], [], []
        inj_src, inj_dst, est_src, est_dst = [], [], [], []
        at = 0
        for p, k in enumerate(ks):
            status.append(at)
            dt_max.append(at + 1)
            b = 2 * n + 4 * n * k
            sig_src.append(ar(at + 2, at + 2 + 3 * n))
            sig_dst.append(ar(b, b + 3 * n))
            tau_src.append(ar(at + 2 + 2 * n, at + 2 + 3 * n))
            tau_dst.append(ar(k * n, (k + 1) * n))
            if preds[p] >= 0:
                inj_src.append(ar(at + 2 + 3 * n, at + 2 + 4 * n))
                inj_dst.append(ar(ks[preds[p]] * n, (ks[preds[p]] + 1) * n))
            at += 2 + 4 * n
            o = lay.off[k] + 2 * n
            est_src.append(ar(at, at + est_len[p]))
            est_dst.append(ar(o, o + est_len[p]))
            at += est_len[p]

        def cat(xs: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(xs) if xs else np.zeros(0, int)

        self.status, self.dt_max = np.array(status), np.array(dt_max)
        self.sig_src, self.sig_dst = cat(sig_src), cat(sig_dst)
        self.tau_src, self.tau_dst = cat(tau_src), cat(tau_dst)
        self.inj_src, self.inj_dst = cat(inj_src), cat(inj_dst)
        self.est_src, self.est_dst = cat(est_src), cat(est_dst)


def config_frame(sc: Scenario, dt: float, dtype: type, guard: bool = True) -> np.ndarray:
    """The configuration frame (flight_ctl.c): N, dt, guard, per position role, predecessor,
    structure, gain row, initial estimates."""
    lay, y0, gains = layout(sc), initial_state(sc), config(sc)["gains"]
    st = sc.system.structures.index(sc.structure)
    parts: list[np.ndarray] = [np.array([len(sc.agents), dt, 1.0 if guard else 0.0])]
    ks, preds = _positions(sc)
    for k, pred in zip(ks, preds, strict=True):
        o = lay.off[k] + 2 * lay.n
        parts += [np.array([1.0 if lay.leader[k] else 0.0, pred, st]), gains[k + 1],
                  y0[o:o + lay.est_len[k]]]
    return np.concatenate(parts).astype(dtype)


def check_hello(hello: np.ndarray, sc: Scenario, gain_size: int) -> None:
    """Refuse a controller built for another system, precision or protocol."""
    sysi = sc.system
    want = {1: VERSION, 2: sysi.n, 4: gain_size, 5: sysi.n_leader, 6: sysi.n_follower}
    names = {1: "protocol version", 2: "NQ", 4: "gain row size", 5: "leader estimates",
             6: "follower estimates"}
    if int(hello[0]) != MAGIC:
        raise FlightError("hello", f"not an elsync flight controller (magic {hello[0]!r})")
    for i, v in want.items():
        if int(hello[i]) != v:
            raise FlightError("hello", f"{names[i]} {int(hello[i])}, the scenario's system "
                              f"{sysi.name!r} has {v}")
    if int(hello[7]) < len(sc.agents):
        raise FlightError("hello", f"the controller holds at most {int(hello[7])} agents, the "
                          f"scenario has {len(sc.agents)}")


def simulate_flight(sc: Scenario, ctl: Controller, guard: bool = True,
                    progress: Callable[[float], None] | None = None) -> FlightRun:
    """Run ``sc`` in the flight loop with controller ``ctl`` at ``sc.rate_hz``. ``guard``: the
    library's ``*_step`` (a period with dt above the step's bound dt_max is refused: zero torque,
    estimates kept); False: the same update without that refusal (``*_control_rates`` and
    forward Euler)."""
    rate, substeps = flight_settings(sc.name, {"rate_hz": sc.rate_hz, "substeps": sc.substeps},
                                     sc.t_final, sc.dt_out)
    dt = 1.0 / rate
    lay: Layout = layout(sc)
    n, N = lay.n, len(sc.agents)
    lib = native.load(sc.system.name, sc.system.folder)
    net = native.Network(lib, config(sc))
    gain_size = config(sc)["n_gains"]
    check_hello(ctl.hello(), sc, gain_size)
    ctl.configure(config_frame(sc, dt, ctl.dtype, guard))
    ks, preds = _positions(sc)
    est_len = [lay.est_len[k] for k in ks]
    n_out = sum(2 + 4 * n + e for e in est_len)
    periods = int(round(sc.t_final * rate))
    every = int(round(sc.dt_out * rate))
    K = periods // every + 1
    y = initial_state(sc)
    t_s, y_s = np.zeros(K), np.zeros((K, lay.state_size))
    sig_s = np.zeros((K, 2 * n + 4 * n * N))
    peaks = np.zeros((N, 5))
    tau_max = np.asarray(sc.tau_max, float)
    refusals: dict[int, dict[int, int]] = {}
    h = hashlib.sha256()
    ix = _Indices(sc, lay, ks, preds, est_len)
    meas = np.zeros(n + 2 * n * N)
    u = np.zeros(N * n)
    sig = np.zeros(2 * n + 4 * n * N)
    bound = np.full(N, np.inf)  # smallest forward-Euler bound dt_max seen, per position
    wall = time.perf_counter()
    for k in range(periods + 1):
        t = k * dt
        qdes, r = net.reference(t)
        meas[:n] = r
        meas[n:] = y[ix.meas]
        with np.errstate(over="ignore"):  # a diverging state: the controller sees +-Inf and
            frame: np.ndarray = meas.astype(ctl.dtype)  # refuses (E_NONFINITE); the plant stops
        resp = ctl.period(frame, n_out)
        if resp.shape != (n_out,):
            raise FlightError("response", f"{resp.size} reals, expected {n_out}")
        h.update(resp.tobytes())
        status = resp[ix.status]
        if np.any(status != 0):
            for p in np.flatnonzero(status):
                aid, code = sc.agents[ks[p]].id, int(status[p])
                refusals.setdefault(aid, {}).setdefault(code, 0)
                refusals[aid][code] += 1
        d = resp[ix.dt_max]
        bound = np.minimum(bound, np.where(d > 0, d, np.inf))
        u[:] = 0.0
        u[ix.tau_dst] += resp[ix.tau_src]
        if sc.inject:  # each follower's K_tau dtau_ad into its predecessor's plant, in order
            np.add.at(u, ix.inj_dst, resp[ix.inj_src].astype(float))
        sig[:n], sig[n:2 * n] = qdes, r
        sig[ix.sig_dst] = resp[ix.sig_src]
        sa = sig[2 * n:].reshape(N, 4, n)
        sa[:, 3, :] = u.reshape(N, n)
        peaks[:, :4] = np.maximum(peaks[:, :4], np.abs(sa).max(axis=2))
        if k < periods:
            peaks[:, 4] += dt * np.any(np.abs(sa[:, 1, :]) > tau_max, axis=1)
        if k % every == 0:  # the sample at t: states, and the estimates the torques used
            i = k // every
            t_s[i], y_s[i], sig_s[i] = t, y, sig
        y[ix.est_dst] = resp[ix.est_src]  # the estimates after this period's step
        if k == periods:
            break
        net.hold(t, dt, substeps, y, u)
        h.update(y.tobytes())
        if progress is not None and k % 1000 == 0:
            progress(t / sc.t_final)
    wall = time.perf_counter() - wall
    net.close()
    ctl.close()
    res = Result(sc, lay, t_s, y_s, sig_s, peaks, {"periods": periods + 1}, wall,
                 f"flight {rate:g} Hz, RK4 x{substeps}")
    return FlightRun(res, h.hexdigest(), rate, substeps,
                     "float" if ctl.dtype == np.float32 else "double", guard,
                     getattr(ctl, "name", type(ctl).__name__), periods + 1, refusals,
                     float(bound.min()), wall)
