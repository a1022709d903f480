"""Golden vectors: random kernel inputs and CasADi's outputs, as exact hex floats.

File ``golden/<kernel>.txt``: comment lines start with ``#`` (the first names the kernel and the
input/output layout); then one vector per line, the inputs (each input column-major, in the
Function's order) then ``|`` then the outputs, every number as C99/Python hex float (``%a``,
``float.hex``), so a reader can compare bit for bit. Inputs come from a seeded PCG64 stream per
kernel (seed = crc32 of the kernel name) over physically valid ranges (:func:`sample`). Kernels that
invert mass matrices (``derive.codegen.laws.INVERTING``) get their parameter inputs redrawn until
every M(p, q) they invert is positive definite (their domain; :func:`on_domain`). A system whose
M is positive definite for every sampled p (the paper's spacecraft) never redraws, so its
vectors are those of :func:`sample`.
"""

from __future__ import annotations

import functools
import zlib
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import CodegenError

VECTORS = 200
MAX_DRAWS = 10_000  # parameter draws per vector before giving up on the kernel's domain

_UNIFORM = {"q": 1.5, "qm": 1.5, "q_i": 1.5, "qd": 2.0, "qdm": 2.0, "qd_i": 2.0, "r": 50.0,
            "tau_i": 1.0, "tau": 1.0, "dtau_ad": 1.0, "K_tau": 1.0}
_LOG = {"kp": (0.0, 2.5), "kv": (0.0, 1.5), "qlyap": (-1.0, 1.5), "gamma": (-1.0, 1.5),
        "lambda": (-1.0, 1.0), "tau_max": (-1.0, 0.5), "m_min": (-3.0, 0.0), "dt": (-7.0, -3.0),
        "w2": (-3.0, 5.0), "dtau2": (-4.0, 1.0), "p": (-2.0, 0.0),
        "p_i": (-2.0, 0.0), "p_j": (-2.0, 0.0)}


def sample(f: ca.Function, rng: np.random.Generator) -> list[np.ndarray]:
    """One valid input vector for ``f``: column-major arrays in input order.

    Ranges: q +-1.5 rad, qd +-2 rad/s, r +-50, torques +-1, Theta +-0.5, K_tau +-1; gains,
    tau_max, m_min, dt, p log-uniform (see ``_LOG``); delta = tau_max * U(0.01, 0.9);
    mu = 0 with probability 0.1, else 10^U(-2, 2); masks all ones with probability 0.3, else
    0/1 entries; m_k = 1 (leader) or 10^U(-3, 0); eps the double or the float machine epsilon;
    a step-bound state from sampled gains after a random number of Newton steps.
    """
    vals: dict[str, np.ndarray] = {}
    for i, name in enumerate(f.name_in()):
        vals[name] = _draw(f.name(), name, f.nnz_in(i), rng)
    if "delta" in vals:
        vals["delta"] = vals["delta"] * vals["tau_max"]
    return [vals[name] for name in f.name_in()]


def _draw(kernel: str, name: str, k: int, rng: np.random.Generator) -> np.ndarray:
    """k values of input ``name`` (the rules of :func:`sample`; delta not yet scaled)."""
    if name in _UNIFORM:
        return rng.uniform(-_UNIFORM[name], _UNIFORM[name], k)
    if name.startswith("Theta_"):
        return rng.uniform(-0.5, 0.5, k)
    if name in _LOG:
        lo, hi = _LOG[name]
        return 10.0 ** rng.uniform(lo, hi, k)
    if name == "delta":
        return rng.uniform(0.01, 0.9, k)  # scaled by tau_max in sample()
    if name == "mu":
        return np.zeros(k) if rng.random() < 0.1 else 10.0 ** rng.uniform(-2, 2, k)
    if name.startswith("mask_"):
        return np.ones(k) if rng.random() < 0.3 else rng.integers(0, 2, k).astype(float)
    if name == "m_k":
        return np.ones(k) if rng.random() < 0.5 else 10.0 ** rng.uniform(-3.0, 0.0, k)
    if name == "eps":  # machine epsilon of the double or the float library
        return np.full(k, 2.0**-52 if rng.random() < 0.5 else 2.0**-23)
    if name == "bound":
        return _bound(rng)
    raise KeyError(f"{kernel}: no sampling rule for input {name}")


# (mass_matrix Function, the (parameters, coordinates) input names of each M the kernel inverts)
Domain = tuple[ca.Function, tuple[tuple[str, str], ...]]


def positive_definite(mass_matrix: ca.Function, p: np.ndarray, q: np.ndarray) -> bool:
    """M(p, q) positive definite by the library's own rule: every LDL^T pivot of
    ``mass_matrix`` (outputs M, piv) is > 0."""
    piv = evaluate(mass_matrix, [p, q])[1]
    return bool(np.all(piv > 0))


def on_domain(f: ca.Function, ins: list[np.ndarray], rng: np.random.Generator,
              domain: Domain) -> list[np.ndarray]:
    """``ins`` with the parameters of each pair of ``domain`` redrawn (same rule) until M(p, q)
    is positive definite, also with p and q rounded to float (the self-test checks the float
    build on the rounded inputs); nothing is drawn when it already is.

    Raises:
        CodegenError: no positive definite M in :data:`MAX_DRAWS` draws.
    """
    mass_matrix, pairs = domain
    names = list(f.name_in())
    out = list(ins)
    for pname, qname in pairs:
        i, j = names.index(pname), names.index(qname)
        for _ in range(MAX_DRAWS):
            p32, q32 = (x.astype(np.float32).astype(float) for x in (out[i], out[j]))
            if positive_definite(mass_matrix, out[i], out[j]) and \
                    positive_definite(mass_matrix, p32, q32):
                break
            out[i] = _draw(f.name(), pname, f.nnz_in(i), rng)
        else:
            raise CodegenError(f"{f.name()}: no {pname} with M({pname}, {qname}) positive "
                               f"definite in {MAX_DRAWS} draws")
    return out


def evaluate(f: ca.Function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    """CasADi's (VM) outputs, column-major flat arrays."""
    outs = f.call([ca.DM(ca.Sparsity.dense(f.size1_in(i), f.size2_in(i)),
                         x.tolist()) for i, x in enumerate(inputs)])
    return [np.asarray(o.full()).ravel(order="F") for o in outs]


@functools.lru_cache(maxsize=1)
def _bound_kernels() -> tuple[ca.Function, ca.Function]:
    """(bound_start, bound_newton) for sampling (built once: CasADi construction is seconds)."""
    from .laws import bound_functions

    fs = bound_functions("golden")
    return fs["bound_start"], fs["bound_newton"]


def _bound(rng: np.random.Generator) -> np.ndarray:
    """A step-bound state: bound_start of sampled gains, then 0..3 Newton steps (the state
    converges in a few; once done it no longer changes)."""
    from .laws import newton_step

    start, newton = _bound_kernels()
    b = evaluate(start, sample(start, rng))[0]
    for _ in range(int(rng.integers(0, 4))):
        b = newton_step(newton, b)
    return b


Vector = tuple[list[np.ndarray], list[np.ndarray]]


def vectors(f: ca.Function, count: int = VECTORS, domain: Domain | None = None) -> list[Vector]:
    """``count`` (inputs, outputs) pairs from the kernel's own seeded stream; ``domain``: draw
    the inputs on it (:func:`on_domain`)."""
    rng = np.random.default_rng(zlib.crc32(f.name().encode()))
    out = []
    for _ in range(count):
        ins = sample(f, rng)
        if domain is not None:
            ins = on_domain(f, ins, rng, domain)
        out.append((ins, evaluate(f, ins)))
    return out


def _layout(f: ca.Function, io: str) -> str:
    names = f.name_in() if io == "in" else f.name_out()
    size = f.size_in if io == "in" else f.size_out
    return " ".join(f"{nm}[{size(i)[0]}x{size(i)[1]}]" for i, nm in enumerate(names))


def text(f: ca.Function, banner: str, count: int = VECTORS, domain: Domain | None = None) -> str:
    """The golden file of ``f`` (inputs drawn on ``domain`` when given)."""
    lines = [banner, f"# kernel {f.name()}", f"# in: {_layout(f, 'in')}",
             f"# out: {_layout(f, 'out')}"]
    for ins, outs in vectors(f, count, domain):
        a = " ".join(float(v).hex() for x in ins for v in x)
        b = " ".join(float(v).hex() for y in outs for v in y)
        lines.append(f"{a} | {b}")
    return "\n".join(lines) + "\n"


def read(path: Path) -> tuple[str, list[tuple[list[float], list[float]]]]:
    """(kernel name, [(flat inputs, flat outputs)]) of a golden file."""
    name, rows = "", []
    for line in path.read_text().splitlines():
        if line.startswith("# kernel "):
            name = line.split()[2]
        if not line or line.startswith("#"):
            continue
        a, b = line.split("|")
        rows.append(([float.fromhex(t) for t in a.split()], [float.fromhex(t) for t in b.split()]))
    return name, rows
