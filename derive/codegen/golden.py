"""Golden vectors: kernel inputs and reference outputs as exact hex floats, the same bits on
every host.

File ``golden/<kernel>.txt``: comment lines start with ``#`` (the banner; ``# kernel``; the
input/output layout; ``# libm:`` the libm-dependent functions the kernel calls, ``none`` for
most); then one vector per line, the inputs (each input column-major, in the Function's order)
then ``|`` then the outputs, every number as C99/Python hex float (``%a``, ``float.hex``), so a
reader can compare bit for bit.

Portability (docs/codegen.md): nothing here goes through the host's libm or a CPU-dispatched
loop. Inputs come from a seeded :class:`Draws` stream per kernel (SplitMix64 in Python
integers, seed = crc32 of the kernel name) through exact operations only: a uniform double is
an integer times 2^-53, a range is one multiplication and one addition, a log-uniform value is
2^e (1 + f) by ``ldexp`` (:func:`loguniform`). Outputs are :func:`derive.codegen.reference.evaluate`
(IEEE 754 operations one by one, correctly rounded elementary functions), which for a kernel
with ``# libm: none`` equals CasADi's and the C's bits on any machine. Ranges are physically
valid (:func:`sample`). Kernels that invert mass matrices (``derive.codegen.laws.INVERTING``)
get their parameter inputs redrawn until every M(p, q) they invert is positive definite (their
domain; :func:`on_domain`). A system whose M is positive definite for every sampled p (the
paper's spacecraft) never redraws, so its vectors are those of :func:`sample`.
"""

from __future__ import annotations

import functools
import re
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import casadi as ca
import numpy as np

from . import reference
from .errors import CodegenError

VECTORS = 200
MAX_DRAWS = 10_000  # parameter draws per vector before giving up on the kernel's domain
LOG2_10 = 3.321928094887362  # log2(10) as a literal (no libm call): decades -> octaves

_UNIFORM = {"q": 1.5, "qm": 1.5, "q_i": 1.5, "qd": 2.0, "qdm": 2.0, "qd_i": 2.0, "r": 50.0,
            "tau_i": 1.0, "tau": 1.0, "dtau_ad": 1.0, "K_tau": 1.0}
_LOG = {"k_p": (0.0, 2.5), "k_v": (0.0, 1.5), "Q": (-1.0, 1.5), "S": (-1.0, 1.5),
        "Lambda": (-1.0, 1.0), "tau_max": (-1.0, 0.5), "m_min": (-3.0, 0.0), "dt": (-7.0, -3.0),
        "w2": (-3.0, 5.0), "dtau2": (-4.0, 1.0), "p": (-2.0, 0.0),
        "p_i": (-2.0, 0.0), "p_j": (-2.0, 0.0)}

_MASK64 = (1 << 64) - 1


class Stream(Protocol):
    """What sampling needs of a random stream (:class:`Draws`, or a NumPy Generator in tests)."""

    def random(self) -> float: ...

    def uniform(self, low: float, high: float, size: int) -> np.ndarray: ...

    def integers(self, low: int, high: int, size: int | None = None) -> np.ndarray | int: ...


class Draws:
    """A portable random stream: SplitMix64 (Steele, Lea, Flood 2014) in Python integers, so
    its values do not depend on NumPy's version, its SIMD paths or the CPU.

    >>> d = Draws(42); [d.integers(0, 10) for _ in range(5)], d.uniform(-1.0, 1.0, 2).tolist()
    ([7, 1, 2, 3, 0], [0.7364561530930647, -0.5631896125756313])
    """

    def __init__(self, seed: int) -> None:
        self.state = seed & _MASK64

    def next64(self) -> int:
        """The next 64-bit output."""
        self.state = (self.state + 0x9E3779B97F4A7C15) & _MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        return z ^ (z >> 31)

    def random(self) -> float:
        """Uniform on [0, 1): the top 53 bits times 2^-53 (exact)."""
        return (self.next64() >> 11) * 2.0**-53

    def uniform(self, low: float, high: float, size: int) -> np.ndarray:
        """``size`` values low + (high - low) u, one rounding per operation."""
        u = np.array([self.random() for _ in range(size)], dtype=float)
        return low + (high - low) * u

    def integers(self, low: int, high: int, size: int | None = None) -> np.ndarray | int:
        """Integers in [low, high) (multiply-shift of the 64-bit output)."""
        def one() -> int:
            return low + ((self.next64() * (high - low)) >> 64)
        if size is None:
            return one()
        return np.array([one() for _ in range(size)], dtype=np.int64)


def loguniform(rng: Stream, lo: float, hi: float, k: int) -> np.ndarray:
    """``k`` values spread log-uniformly over [10^lo, 10^hi] by exact operations: y uniform on
    [lo log2 10, hi log2 10), then 2^floor(y) (1 + frac(y)) (``ldexp``; exact but for the one
    rounding of 1 + frac), i.e. log-uniform between octaves and linear within one (the ends
    are within 6 % of 10^lo and 10^hi)."""
    y = rng.uniform(lo * LOG2_10, hi * LOG2_10, k)
    e = np.floor(y)
    return np.ldexp(1.0 + (y - e), e.astype(np.int64))


def sample(f: ca.Function, rng: Stream) -> list[np.ndarray]:
    """One valid input vector for ``f``: column-major arrays in input order.

    Ranges: q +-1.5 rad, qd +-2 rad/s, r +-50, torques +-1, Theta +-0.5, K_tau +-1; gains,
    tau_max, m_min, dt, p log-uniform (:func:`loguniform` over the decades of ``_LOG``);
    delta = tau_max * U(0.01, 0.9); mu = 0 with probability 0.1, else log-uniform over
    [1e-2, 1e2]; masks all ones with probability 0.3, else 0/1 entries; m_k = 1 (leader) or
    log-uniform over [1e-3, 1]; eps the double or the float machine epsilon; a step-bound state
    from sampled gains after a random number of Newton steps.
    """
    vals: dict[str, np.ndarray] = {}
    for i, name in enumerate(f.name_in()):
        vals[name] = _draw(f.name(), name, f.nnz_in(i), rng)
    if "delta" in vals:
        vals["delta"] = vals["delta"] * vals["tau_max"]
    return [vals[name] for name in f.name_in()]


def _draw(kernel: str, name: str, k: int, rng: Stream) -> np.ndarray:
    """k values of input ``name`` (the rules of :func:`sample`; delta not yet scaled)."""
    if name in _UNIFORM:
        return rng.uniform(-_UNIFORM[name], _UNIFORM[name], k)
    if name.startswith("Theta_"):
        return rng.uniform(-0.5, 0.5, k)
    if name in _LOG:
        lo, hi = _LOG[name]
        return loguniform(rng, lo, hi, k)
    if name == "delta":
        return rng.uniform(0.01, 0.9, k)  # scaled by tau_max in sample()
    if name == "mu":
        return np.zeros(k) if rng.random() < 0.1 else loguniform(rng, -2.0, 2.0, k)
    if name.startswith("mask_"):
        return np.ones(k) if rng.random() < 0.3 else \
            np.asarray(rng.integers(0, 2, k)).astype(float)
    if name == "m_k":
        return np.ones(k) if rng.random() < 0.5 else loguniform(rng, -3.0, 0.0, k)
    if name == "eps":  # machine epsilon of the double or the float library
        return np.full(k, 2.0**-52 if rng.random() < 0.5 else 2.0**-23)
    if name == "bound":
        return _bound(rng)
    raise KeyError(f"{kernel}: no sampling rule for input {name}")


# (mass_matrix Function, the (parameters, coordinates) input names of each M the kernel inverts)
Domain = tuple[ca.Function, tuple[tuple[str, str], ...]]


def positive_definite(mass_matrix: ca.Function, p: np.ndarray, q: np.ndarray) -> bool:
    """M(p, q) positive definite by the library's own rule: every LDL^T pivot of
    ``mass_matrix`` (outputs M, piv) is > 0 (portable evaluation: the same answer on every
    host)."""
    piv = reference.evaluate_one(mass_matrix, [p, q])[1]
    return bool(np.all(piv > 0))


def on_domain(f: ca.Function, ins: list[np.ndarray], rng: Stream,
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
    """CasADi's (VM) outputs on this machine, column-major flat arrays (the same-machine
    comparison; committed outputs come from :func:`derive.codegen.reference.evaluate`)."""
    outs = f.call([ca.DM(ca.Sparsity.dense(f.size1_in(i), f.size2_in(i)),
                         x.tolist()) for i, x in enumerate(inputs)])
    return [np.asarray(o.full()).ravel(order="F") for o in outs]


@functools.lru_cache(maxsize=1)
def _bound_kernels() -> tuple[ca.Function, ca.Function]:
    """(bound_start, bound_newton) for sampling (built once: CasADi construction is seconds)."""
    from .laws import bound_functions

    fs = bound_functions("golden")
    return fs["bound_start"], fs["bound_newton"]


def _bound(rng: Stream) -> np.ndarray:
    """A step-bound state: bound_start of sampled gains, then 0..3 Newton steps (the state
    converges in a few; once done it no longer changes)."""
    from .laws import newton_step

    start, newton = _bound_kernels()
    b = reference.evaluate_one(start, sample(start, rng))[0]
    for _ in range(int(rng.integers(0, 4))):
        b = newton_step(newton, b)
    return b


Vector = tuple[list[np.ndarray], list[np.ndarray]]


def vectors(f: ca.Function, count: int = VECTORS, domain: Domain | None = None) -> list[Vector]:
    """``count`` (inputs, outputs) pairs from the kernel's own seeded :class:`Draws` stream,
    outputs by the portable reference; ``domain``: draw the inputs on it (:func:`on_domain`)."""
    rng = Draws(zlib.crc32(f.name().encode()))
    inputs = []
    for _ in range(count):
        ins = sample(f, rng)
        if domain is not None:
            ins = on_domain(f, ins, rng, domain)
        inputs.append(ins)
    if not inputs:
        return []
    batch = [np.stack([ins[i] for ins in inputs]) for i in range(f.n_in())]
    outs = reference.evaluate(f, batch)
    return [(ins, [y[v] for y in outs]) for v, ins in enumerate(inputs)]


def _layout(f: ca.Function, io: str) -> str:
    names = f.name_in() if io == "in" else f.name_out()
    size = f.size_in if io == "in" else f.size_out
    return " ".join(f"{nm}[{size(i)[0]}x{size(i)[1]}]" for i, nm in enumerate(names))


def text(f: ca.Function, banner: str, count: int = VECTORS, domain: Domain | None = None) -> str:
    """The golden file of ``f`` (inputs drawn on ``domain`` when given)."""
    libm = " ".join(reference.libm_calls(f)) or "none"
    lines = [banner, f"# kernel {f.name()}", f"# in: {_layout(f, 'in')}",
             f"# out: {_layout(f, 'out')}", f"# libm: {libm}"]
    for ins, outs in vectors(f, count, domain):
        a = " ".join(float(v).hex() for x in ins for v in x)
        b = " ".join(float(v).hex() for y in outs for v in y)
        lines.append(f"{a} | {b}")
    return "\n".join(lines) + "\n"


Row = tuple[list[float], list[float]]


@dataclass(frozen=True)
class File:
    """A parsed golden file.

    Attributes:
        kernel: the kernel's C name.
        inputs, outputs: (name, size) of each input and output, in order.
        libm: the libm-dependent functions the kernel calls (empty: its outputs are the C's
            bits on any host).
        rows: (flat inputs, flat outputs) per vector.
    """

    kernel: str
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]
    libm: tuple[str, ...]
    rows: tuple[Row, ...]


def parse(path: Path) -> File:
    """Read one golden file (the format of the module docstring).

    Raises:
        CodegenError: no kernel line, a layout line missing, or a row of the wrong length.
    """
    kernel, layout, libm, rows = "", {}, None, []
    for line in Path(path).read_text().splitlines():
        if line.startswith("# kernel "):
            kernel = line.split()[2]
        elif line.startswith(("# in: ", "# out: ")):
            io = line[2:line.index(":")]
            layout[io] = tuple((nm, int(a) * int(b))
                               for nm, a, b in re.findall(r"(\w+)\[(\d+)x(\d+)\]", line))
        elif line.startswith("# libm: "):
            libm = tuple(t for t in line.split()[2:] if t != "none")
        elif line and not line.startswith("#"):
            a, _, b = line.partition("|")
            rows.append(([float.fromhex(t) for t in a.split()],
                         [float.fromhex(t) for t in b.split()]))
    if not kernel or set(layout) != {"in", "out"} or libm is None:
        raise CodegenError(f"{path}: not a golden file (kernel, in, out and libm lines)")
    n_in, n_out = (sum(k for _, k in layout[io]) for io in ("in", "out"))
    for i, (x, y) in enumerate(rows):
        if len(x) != n_in or len(y) != n_out:
            raise CodegenError(f"{path}: vector {i}: {len(x)} inputs and {len(y)} outputs, "
                               f"the layout says {n_in} and {n_out}")
    return File(kernel, layout["in"], layout["out"], libm, tuple(rows))


def read(path: Path) -> tuple[str, list[Row]]:
    """(kernel name, [(flat inputs, flat outputs)]) of a golden file."""
    g = parse(path)
    return g.kernel, list(g.rows)
