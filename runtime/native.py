"""The only module that touches pointers: ctypes binding of ``csrc/elsnet.c``.

Everything here takes and returns contiguous float64 numpy arrays with documented shapes; the
rest of the runtime never sees ctypes.
"""

from __future__ import annotations

import ctypes as C
from pathlib import Path

import numpy as np

from .build import library_path
from .errors import SimulationError

_D = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_I = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
_STATUS = {1: "bad argument", 2: "the generated library returned an error",
           3: "step size underflow", 4: "too many steps in one chunk", 5: "non-finite state"}
_WHERE = {1: "leader_control_rates", 3: "follower_control_rates", 5: "plant"}
METHODS = {"dopri5": 0, "rk4": 1}
STRUCTURES = {"full": 0, "masked": 1}  # els_create's structure code (csrc/elsnet.c)


_LIBS: dict[str, C.CDLL] = {}


def load(system: str, gen: Path | None = None) -> C.CDLL:
    """Compile (cached) and load the runtime of ``system``."""
    path = str(library_path(system, gen))
    if path not in _LIBS:
        lib = C.CDLL(path)
        lib.els_create.restype = C.c_void_p
        lib.els_create.argtypes = [C.c_int, _I, _I, _D, _D, _D, C.c_int, C.c_int, C.c_double,
                                   C.c_double, C.c_double, C.c_double, C.c_double, C.c_long,
                                   C.c_int]
        lib.els_destroy.argtypes = [C.c_void_p]
        lib.els_set_checked.argtypes = [C.c_void_p, C.c_int]
        lib.els_state_size.argtypes = [C.c_void_p]
        lib.els_signal_size.argtypes = [C.c_void_p]
        lib.els_stats.argtypes = [C.c_void_p, np.ctypeslib.ndpointer(np.int64), _I]
        lib.els_peaks.argtypes = [C.c_void_p, _D]
        lib.els_step_size.argtypes = [C.c_void_p]
        lib.els_step_size.restype = C.c_double
        lib.els_eval.argtypes = [C.c_void_p, C.c_double, _D, _D, _D]
        lib.els_run.argtypes = [C.c_void_p, _D, C.POINTER(C.c_double), C.c_int, _D, _D, _D]
        lib.els_xxh64.argtypes = [C.c_void_p, C.c_size_t]
        lib.els_xxh64.restype = C.c_uint64
        lib.els_scan.argtypes = [_D, C.c_size_t, C.c_size_t, C.c_size_t, _I, C.c_size_t, _D, _D]
        lib.els_scan.restype = C.c_uint64
        _LIBS[path] = lib
    return _LIBS[path]


def xxh64(lib: C.CDLL, a: np.ndarray) -> int:
    """XXH64 (seed 0, ``csrc/scan.c``) of the bytes of ``a`` in C order (any shape and dtype;
    a non-contiguous array is hashed as its contiguous copy)."""
    b = np.ascontiguousarray(a)
    return int(lib.els_xxh64(b.ctypes.data if b.nbytes else None, b.nbytes))


def scan(lib: C.CDLL, y: np.ndarray, cut: int,
         idx: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """One pass over y (K, D) float64 (``csrc/scan.c``): (XXH64 of y's bytes in C order,
    ext (2, 3, D): for rows [0, cut) then [cut, K), the column max and min of the non-NaN
    entries (-inf / +inf when none) and the column sum of x - x (0: all finite; NaN: one is
    not), take (K, U) = y[:, idx])."""
    y = np.ascontiguousarray(y, np.float64)
    idx = np.ascontiguousarray(idx, np.int32)
    if y.ndim != 2 or not 0 <= cut <= y.shape[0] or idx.ndim != 1 or (
            idx.size and not (0 <= idx.min() and idx.max() < y.shape[1])):
        raise ValueError(f"scan: y {y.shape}, cut {cut}, columns out of range")
    ext = np.empty((2, 3, y.shape[1]))
    take = np.empty((y.shape[0], idx.size))
    h = lib.els_scan(y, y.shape[0], y.shape[1], cut, idx, idx.size, ext, take)
    return int(h), ext, take


class Network:
    """A network integrator living in C.

    Args:
        pred: (N+1,) int, predecessor of agent a (index a = 1..N; 0 = leader; entry 0 unused).
        order: (N,) int, agents with every predecessor before its successors.
        params: (N+1, n_params) true plant parameters per agent.
        gains: (N+1, n_gains) kp, kv, q, gamma, lambda[n], tau_max[n], delta[n], mu, m_min.
        ref: (1 + 4n,) mode, amp[n], omega[n] (rad/s), phase[n] (rad), offset[n].
    """

    def __init__(self, lib: C.CDLL, pred: np.ndarray, order: np.ndarray, params: np.ndarray,
                 gains: np.ndarray, ref: np.ndarray, inject: bool, method: str, rtol: float,
                 atol: float, h0: float, hmin: float, hmax: float, max_steps: int,
                 structure: str = "full") -> None:
        self._ctx = None  # set first: __del__ stays quiet when els_create fails
        self._lib = lib
        n_agents = len(order)
        f64 = np.float64
        self._keep = [np.ascontiguousarray(pred, np.int32), np.ascontiguousarray(order, np.int32),
                      np.ascontiguousarray(params, f64), np.ascontiguousarray(gains, f64),
                      np.ascontiguousarray(ref, f64)]
        if structure not in STRUCTURES:
            raise SimulationError("els_create", f"unknown structure {structure!r}", 0.0)
        ptr = lib.els_create(n_agents, *self._keep, int(inject), METHODS[method], rtol, atol, h0,
                             hmin, hmax, max_steps, STRUCTURES[structure])
        if not ptr:
            raise SimulationError("els_create", "invalid network arrays (or a structure the "
                                  "library does not implement)", 0.0)
        self._ctx = C.c_void_p(ptr)
        self.state_size = int(lib.els_state_size(self._ctx))
        self.signal_size = int(lib.els_signal_size(self._ctx))
        self.n_agents = n_agents

    def set_checked(self, checked: bool) -> None:
        """True: every evaluation through the checked public API (no unchecked fast path)."""
        self._lib.els_set_checked(self._ctx, int(checked))

    def close(self) -> None:
        """Free the C context (idempotent)."""
        if self._ctx is not None:
            self._lib.els_destroy(self._ctx)
            self._ctx = None

    def __del__(self) -> None:
        self.close()

    def eval(self, t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dy/dt (D,), signals (S,)) at (t, y)."""
        dy, sig = np.zeros(self.state_size), np.zeros(self.signal_size)
        st = self._lib.els_eval(self._ctx, t, np.ascontiguousarray(y, np.float64), dy, sig)
        self._check(st, t)
        return dy, sig

    def run(self, y: np.ndarray, t: float, t_samples: np.ndarray,
            y_out: np.ndarray, sig_out: np.ndarray) -> float:
        """Integrate y (D,) in place from t through t_samples (k,), filling y_out (k, D) and
        sig_out (k, S) at each sample; returns the new time (t_samples[-1])."""
        tt = C.c_double(t)
        st = self._lib.els_run(self._ctx, y, C.byref(tt), len(t_samples),
                               np.ascontiguousarray(t_samples, np.float64), y_out, sig_out)
        self._check(st, tt.value)
        return tt.value

    def stats(self) -> dict[str, int]:
        """Counters: rhs evaluations, accepted and rejected steps."""
        s, e = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int32)
        self._lib.els_stats(self._ctx, s, e)
        return {"rhs": int(s[0]), "accepted": int(s[1]), "rejected": int(s[2])}

    def peaks(self) -> np.ndarray:
        """(N, 5) per agent (internal order 1..N): max|tau_ad|, max|tau_c|, max|tau|, max|u|
        over every accepted step, and the time (s) with any |tau_c| > tau_max."""
        out = np.zeros((self.n_agents, 5))
        self._lib.els_peaks(self._ctx, out)
        return out

    def step_size(self) -> float:
        """Current (proposed) step size, s."""
        return float(self._lib.els_step_size(self._ctx))

    def _check(self, st: int, t: float) -> None:
        if st == 0:
            return
        s, e = np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int32)
        self._lib.els_stats(self._ctx, s, e)
        why = _STATUS.get(st, f"status {st}")
        item = "integrator"
        if st == 2:
            item = f"agent #{int(e[0])} {_WHERE.get(int(e[2]), '?')} (library status {int(e[1])})"
        raise SimulationError(item, why, t)


class Kernels:
    """The generated library's numeric kernels (layout.json "kernels"): M(p, q) and the ideal
    estimates. Arrays: p (n_params,), q (n,); results float64, column-major matrices.
    A non-OK status (e.g. M not positive definite) gives NaN entries, which every caller's
    positive-definiteness / finiteness check turns into its typed error."""

    def __init__(self, lib: C.CDLL, info) -> None:
        s = info.name
        self.n, self.np_, self.nl, self.nf = info.n, len(info.params), info.n_leader, \
            info.n_follower
        self._M = lib[f"{s}_mass_matrix"]
        self._M.argtypes = [_D, _D, _D]
        self._L = lib[f"{s}_ideal_leader"]
        self._L.argtypes = [_D, _D, _D]
        self._F = None  # a leaders-only library has no follower kernels
        if not info.leaders_only:
            self._F = lib[f"{s}_ideal_follower"]
            self._F.argtypes = [_D, _D, _D, _D, _D]
        for f in (self._M, self._L, self._F):
            if f is not None:
                f.restype = C.c_int

    def _vec(self, v, k: int) -> np.ndarray:
        a = np.ascontiguousarray(v, dtype=np.float64).reshape(-1)
        if a.size != k:
            raise ValueError(f"expected {k} entries, got {a.size}")
        return a

    def mass_matrix(self, p, q) -> np.ndarray:
        """M(p, q) (n, n)."""
        out = np.zeros(self.n * self.n)
        if self._M(self._vec(p, self.np_), self._vec(q, self.n), out) != 0:
            out[:] = np.nan
        return out.reshape(self.n, self.n, order="F")

    def ideal_leader(self, p, q) -> np.ndarray:
        """(n_leader,) leader estimate block at the truth (Theta*, K_tau* = M^-1, qm = qdm = 0)."""
        out = np.zeros(self.nl)
        if self._L(self._vec(p, self.np_), self._vec(q, self.n), out) != 0:
            out[:] = np.nan
        return out

    def ideal_follower(self, p_j, p_i, q_j, q_i) -> np.ndarray:
        """(n_follower,) follower block at the truth of the pair (K_tau* = M_i M_j^-1)."""
        if self._F is None:
            raise ValueError("leaders-only library: no follower estimates")
        out = np.zeros(self.nf)
        if self._F(self._vec(p_j, self.np_), self._vec(p_i, self.np_), self._vec(q_j, self.n),
                   self._vec(q_i, self.n), out) != 0:
            out[:] = np.nan
        return out


_KERNELS: dict[str, Kernels] = {}


def kernels(info) -> Kernels:
    """The numeric kernels of the system ``info`` (runtime.system.SystemInfo), compiled on first
    use into the cached runtime library."""
    key = str(library_path(info.name, info.folder))
    if key not in _KERNELS:
        _KERNELS[key] = Kernels(load(info.name, info.folder), info)
    return _KERNELS[key]
