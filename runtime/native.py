"""The only module that touches pointers: ctypes binding of ``csrc/elsnet.c``.

Everything here takes and returns contiguous float64 numpy arrays with documented shapes; the
rest of the runtime never sees ctypes.
"""

from __future__ import annotations

import ctypes as C
import functools
import re
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from . import integrators
from .build import library_path
from .errors import SimulationError

_D = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_I = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
_STATUS = {1: "bad argument", 2: "the generated library returned an error",
           3: "step size underflow", 4: "too many steps in one chunk", 5: "non-finite state"}
_WHERE = {1: "leader_control_rates", 3: "follower_control_rates", 5: "plant"}
CONFIG_DEF = Path(__file__).resolve().parent / "csrc" / "config.def"
_FIELD = re.compile(r"^ELS_(SCALAR|ARRAY)\((\w+), (\w+)\)", re.M)
_SCALARS: dict[str, tuple[Any, Any]] = {"int": (C.c_int, np.int32),
                                         "long": (C.c_long, np.int64),
                                         "double": (C.c_double, np.float64)}


@functools.cache
def config_fields() -> tuple[tuple[str, str, str], ...]:
    """(kind "scalar" | "array", C element type, name) of every els_config field, in order,
    from ``csrc/config.def`` (the one home of the layout)."""
    rows = tuple((k.lower(), t, n) for k, t, n in _FIELD.findall(CONFIG_DEF.read_text()))
    for _, t, n in rows:
        if t not in _SCALARS:
            raise RuntimeError(f"{CONFIG_DEF}: field {n}: type {t} has no ctypes counterpart")
    return rows


@functools.cache
def config_type() -> type[C.Structure]:
    """The ctypes Structure of els_config, built from :func:`config_fields`."""
    fields = [(n, _SCALARS[t][0] if k == "scalar" else C.POINTER(_SCALARS[t][0]))
              for k, t, n in config_fields()]
    return type("ElsConfig", (C.Structure,), {"_fields_": fields})


def array_dtype(name: str) -> type:
    """The NumPy dtype of array field ``name``."""
    return next(_SCALARS[t][1] for k, t, n in config_fields() if n == name and k == "array")


def write_dump(values: dict, extra: list[np.ndarray], f: BinaryIO) -> None:
    """The benchmark dump ``csrc/bench_main.c`` reads: every els_config field in order (a scalar
    as its bytes, an array as an int64 count then its elements), then each of ``extra`` as an
    int64 count then float64 values."""
    for kind, t, name in config_fields():
        if kind == "scalar":
            f.write(np.array(values[name], dtype=_SCALARS[t][1]).tobytes())
        else:
            a = np.ascontiguousarray(values[name], dtype=_SCALARS[t][1]).ravel()
            f.write(np.int64(a.size).tobytes() + a.tobytes())
    for a in extra:
        a = np.ascontiguousarray(a, dtype=np.float64).ravel()
        f.write(np.int64(a.size).tobytes() + a.tobytes())


_LIBS: dict[str, C.CDLL] = {}


def load(system: str, gen: Path | None = None) -> C.CDLL:
    """Compile (cached) and load the runtime of ``system``; its els_config and integrator
    table are checked against config.def and integrators.c."""
    path = str(library_path(system, gen))
    if path not in _LIBS:
        lib = C.CDLL(path)
        lib.els_config_size.restype = C.c_size_t
        if lib.els_config_size() != C.sizeof(config_type()):
            raise RuntimeError(f"{path}: els_config is {lib.els_config_size()} bytes, "
                               f"{CONFIG_DEF.name} gives {C.sizeof(config_type())}")
        integrators.check_library(lib)
        lib.els_create.restype = C.c_void_p
        lib.els_create.argtypes = [C.POINTER(config_type())]
        lib.els_destroy.argtypes = [C.c_void_p]
        lib.els_set_checked.argtypes = [C.c_void_p, C.c_int]
        lib.els_state_size.argtypes = [C.c_void_p]
        lib.els_signal_size.argtypes = [C.c_void_p]
        lib.els_stats.argtypes = [C.c_void_p, np.ctypeslib.ndpointer(np.int64), _I]
        lib.els_peaks.argtypes = [C.c_void_p, _D]
        lib.els_step_size.argtypes = [C.c_void_p]
        lib.els_step_size.restype = C.c_double
        lib.els_eval.argtypes = [C.c_void_p, C.c_double, _D, _D, _D]
        lib.els_reference.argtypes = [C.c_void_p, C.c_double, _D, _D]
        lib.els_reference.restype = None
        lib.els_hold.argtypes = [C.c_void_p, C.c_double, C.c_double, C.c_int, _D, _D]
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
        values: every els_config field by name (``csrc/config.def``: arrays as NumPy arrays,
            e.g. ``gains`` (N+1, n_gains) in layout.json's "gains" then "limits" order,
            ``integrator`` an integer code of :mod:`runtime.integrators`, ``structure`` the
            code of layout.json's "structures").
    """

    def __init__(self, lib: C.CDLL, values: dict) -> None:
        self._ctx = None  # set first: __del__ stays quiet when els_create fails
        self._lib = lib
        cfg = config_type()()
        self._keep = []
        for kind, t, name in config_fields():
            if name not in values:
                raise SimulationError("els_create", f"configuration field {name} missing", 0.0)
            if kind == "scalar":
                setattr(cfg, name, values[name])
                continue
            a = np.ascontiguousarray(values[name], dtype=_SCALARS[t][1])
            self._keep.append(a)
            setattr(cfg, name, a.ctypes.data_as(C.POINTER(_SCALARS[t][0])))
        self._cfg = cfg
        ptr = lib.els_create(C.byref(cfg))
        if not ptr:
            raise SimulationError("els_create", "invalid network configuration (arrays, sizes, "
                                  "integrator or structure the library does not implement)", 0.0)
        self._ctx = C.c_void_p(ptr)
        self.state_size = int(lib.els_state_size(self._ctx))
        self.signal_size = int(lib.els_signal_size(self._ctx))
        self.n_agents = int(values["n_agents"])
        self.n = self.signal_size // (2 + 4 * self.n_agents)  # S = 2n + 4nN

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

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_d (n,), r (n,)) of the reference at t (the flight loop samples them)."""
        n = self.n
        qdes, r = np.zeros(n), np.zeros(n)
        self._lib.els_reference(self._ctx, t, qdes, r)
        return qdes, r

    def hold(self, t: float, dt: float, substeps: int, y: np.ndarray, u: np.ndarray) -> None:
        """Advance node 0 and every plant of y (D,) in place over [t, t + dt], inputs u (N, n)
        held (RK4, ``substeps`` steps); the estimate parts of y are left as they are."""
        st = self._lib.els_hold(self._ctx, t, dt, substeps, y, np.ascontiguousarray(u, np.float64))
        self._check(st, t)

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
