"""derive.codegen.emit: the written-out casadi_fmax / casadi_fmin of the shipped kernels give
CasADi's own fmax / fmin bits (the golden vectors' reference) on every special value, compiled
as C90 and C99, double and float; no libm fmax/fmin call is left; a changed CasADi helper is
refused."""

from __future__ import annotations

import math
import re
import shutil
import struct
import subprocess
from pathlib import Path

import casadi as ca
import pytest

from elsync.derive.codegen import emit, toolchain
from elsync.derive.codegen.errors import CodegenError

ROOT = Path(__file__).resolve().parent.parent / "generated" / "spacecraft"
KERNELS = {"double": "spacecraft_kernels.c", "float": "spacecraft_kernels_f32.c"}

HARNESS = r"""
#include <stdio.h>
typedef %(real)s spacecraft_real;
#define SPACECRAFT_INLINE
%(helpers)s
int main(void) {
  volatile spacecraft_real zero = 0, one = 1;
  spacecraft_real v[10];
  int i, j;
  v[0] = zero; v[1] = -zero; v[2] = one; v[3] = -one; v[4] = one / zero; v[5] = -one / zero;
  v[6] = zero / zero; v[7] = -(zero / zero); v[8] = (spacecraft_real)1e-40;
  v[9] = (spacecraft_real)3.5;
  for (i = 0; i < 10; ++i) {
    for (j = 0; j < 10; ++j) {
      printf("%%a %%a %%a %%a\n", (double)v[i], (double)v[j], (double)casadi_fmax(v[i], v[j]),
             (double)casadi_fmin(v[i], v[j]));
    }
  }
  return 0;
}
"""


def helpers(text: str) -> str:
    """The casadi_fmax and casadi_fmin definitions of a generated kernel source."""
    found = re.findall(r"^static SPACECRAFT_INLINE spacecraft_real casadi_fm(?:ax|in)\(.*?^\}$",
                       text, re.M | re.S)
    assert len(found) == 2, found
    return "\n".join(found)


def test_no_libm_fmax_fmin_call_is_left() -> None:
    for name in KERNELS.values():
        text = (ROOT / name).read_text()
        calls = set(re.findall(r"(?<![\w.])([a-z]\w*)\s*\(", text))
        assert not calls & {"fmax", "fmin", "fmaxf", "fminf"}, name
        assert "casadi_fmax(" in text and "casadi_fmin(" in text, name


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
@pytest.mark.parametrize("prec", ["double", "float"])
@pytest.mark.parametrize("std", ["c89", "c99"])
def test_written_out_maxmin_give_casadis_bits(tmp_path: Path, prec: str, std: str) -> None:
    """Bit for bit what CasADi's own evaluation gives (the golden vectors' reference) on zeros of
    both signs, +-1, +-Inf, NaNs, a subnormal: a NaN operand gives the other one, and a tie of
    +0 and -0 gives the first operand (C99 leaves that sign open: libm's fmax answers either way
    depending on how the compiler orders the operands)."""
    src = tmp_path / "maxmin.c"
    src.write_text(HARNESS % {"real": prec,
                              "helpers": helpers((ROOT / KERNELS[prec]).read_text())})
    exe = tmp_path / "maxmin"
    # printf's %a is C99; the helpers alone are also compiled as C90 by the embedded gates
    subprocess.run(["gcc", *toolchain.strict(std), "-O2", "-Wno-format", str(src), "-o",
                    str(exe)], check=True)
    rows = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    ref = ca.Function("ref", [x, y], [ca.fmax(x, y), ca.fmin(x, y)])
    seen = 0
    for row in filter(None, rows):
        a, b, mx, mn = (float.fromhex(t) for t in row.split())
        want = [float(v) for v in ref(a, b)]
        # fmax/fmin return an operand: no rounding to float needed (and none done here, so
        # the test process's own FTZ/DAZ state, which some loaded library may set, is moot)
        for got, w in zip((mx, mn), want, strict=True):
            assert (math.isnan(got) and math.isnan(w)) or \
                struct.pack("<d", got) == struct.pack("<d", w), (row, want)
        seen += 1
    assert seen == 100


def test_changed_casadi_helper_is_refused() -> None:
    helper = ("static inline spacecraft_real casadi_fmax(spacecraft_real x, spacecraft_real y) {\n"
              "/* Pre-c99 compatibility */\n#if __STDC_VERSION__ < 199901L\n"
              "  return x>y ? x : y;\n#else\n  return fmax(x, y);\n#endif\n}\n")
    out = emit._maxmin(helper, "sys")
    assert "return (x >= y || y != y) ? x : y;" in out and "fmax(x, y)" not in out
    with pytest.raises(CodegenError, match="casadi_fmax/casadi_fmin layout changed"):
        emit._maxmin(helper.replace("return fmax(x, y);", "return std_fmax(x, y);"), "sys")
