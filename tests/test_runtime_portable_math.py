"""The runtime's own elementary functions (runtime/csrc/portable_math.h): accurate, and built
from + - * / alone, so a trajectory's reference signal and step sizes are the same bits on
every host (issue 19)."""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest

from elsync.derive.codegen.reference import _to_double
from elsync.runtime import build

HARNESS = r"""
#include "portable_math.h"
void f(int which, const double *x, double *y, long n) {
  long i; double s, c;
  for (i = 0; i < n; ++i) {
    if (which == 2) { y[i] = els_pow_m1_5(x[i]); continue; }
    els_sincos(x[i], &s, &c); y[i] = which == 0 ? s : c;
  }
}
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory) -> ctypes.CDLL:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("pm")
    (d / "t.c").write_text(HARNESS)
    subprocess.run([cc, *build.STRICT, *build.OPT, "-shared", "-I", str(build.CSRC),
                    str(d / "t.c"), "-lm", "-o", str(d / "t.so")], check=True)
    return ctypes.CDLL(str(d / "t.so"))


def _call(lib: ctypes.CDLL, which: int, x: np.ndarray) -> np.ndarray:
    P = ctypes.POINTER(ctypes.c_double)
    x = np.ascontiguousarray(x, dtype=float)
    y = np.empty_like(x)
    lib.f(which, x.ctypes.data_as(P), y.ctypes.data_as(P), ctypes.c_long(x.size))
    return y


def _ulps(got: float, exact: mpmath.mpf) -> float:
    nearest = _to_double(exact)
    return float(abs(mpmath.mpf(got) - exact) / mpmath.mpf(math.ulp(nearest) or 5e-324))


@pytest.mark.parametrize(("which", "fn"), [(0, mpmath.sin), (1, mpmath.cos)])
def test_sin_cos_within_one_ulp(lib, which, fn) -> None:
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-10, 10, 3000), rng.uniform(-1.6e6, 1.6e6, 3000),
                        rng.uniform(-1e-8, 1e-8, 200), np.arange(-60, 60) * (np.pi / 2),
                        [0.0, -0.0, 0.7853981633974483, 1647099.0]])
    y = _call(lib, which, x)
    with mpmath.workprec(300):
        worst = max(_ulps(float(v), fn(mpmath.mpf(float(a)))) for a, v in zip(x, y, strict=True))
    assert worst < 1.0
    # beyond the exact reduction and for non-finite arguments: the libm (documented)
    big = np.array([1e7, np.inf, np.nan])
    want = np.sin(big) if which == 0 else np.cos(big)
    assert np.array_equal(_call(lib, which, big), want, equal_nan=True)


def test_pow_minus_one_fifth_within_two_ulp(lib) -> None:
    rng = np.random.default_rng(4)
    x = np.concatenate([10 ** rng.uniform(-300, 300, 3000), rng.uniform(0.5, 2.0, 1000),
                        [5e-324, 1e-310, 1.0, 32.0, 1.7e308]])
    y = _call(lib, 2, x)
    with mpmath.workprec(300):
        worst = max(_ulps(float(v), mpmath.power(mpmath.mpf(float(a)), -mpmath.mpf(1) / 5))
                    for a, v in zip(x, y, strict=True))
    assert worst <= 2.0
    assert _call(lib, 2, np.array([32.0]))[0] == 0.5


def test_runtime_calls_no_transcendental_libm_function(tmp_path: Path) -> None:
    """The compiled runtime (spacecraft) imports only sqrt/fabs-like libm symbols besides the
    out-of-range fallbacks of els_sincos: its sin and cos calls are guarded, pow is gone."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    so = build.library_path("spacecraft")
    out = subprocess.run([nm, "-D", "--undefined-only", str(so)], capture_output=True,
                         text=True, check=True).stdout
    undefined = {ln.split()[-1].split("@")[0] for ln in out.splitlines() if ln.strip()}
    assert not undefined & {"pow", "exp", "log", "tan", "atan", "atan2"}, undefined
