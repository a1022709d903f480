"""Exact rational rotations for a URDF's ``rpy`` angles, the same bits on every machine.

An angle within :data:`QUARTER_TOL` of a multiple of pi/2 (a file's decimal of pi/2, say
``1.5707963267948966``) is that quarter turn exactly. Any other angle a (the file's decimal read
as an exact rational) becomes the rotation of the rational half-angle tangent t ~ tan(a/2):
cos = (1 - t^2)/(1 + t^2), sin = 2 t/(1 + t^2), so every elementary rotation, and their product
Rz(yaw) Ry(pitch) Rx(roll), is exactly orthogonal with rational entries (M stays exactly
symmetric, R^T R = I exactly). t is the first continued-fraction convergent of tan(a/2) within
:data:`TAN_TOL`, tan(a/2) evaluated with mpmath at 50 significant digits (pure integer
arithmetic, no float libm): the rotation differs from the one of the exact angle a by
2 |dt| / (1 + t^2) <= 2e-18 rad, below a double's resolution.
"""

from __future__ import annotations

from fractions import Fraction

import mpmath
import sympy as sp

QUARTER_TOL = Fraction(1, 10**12)   # rad: closer to k pi/2 than this is the quarter turn k
TAN_TOL = Fraction(1, 10**18)       # |t - tan(a/2)| bound of the rational half-angle tangent
DIGITS = 50


def _fraction(x: mpmath.mpf) -> Fraction:
    """The exact binary rational an mpf holds."""
    sign, man, exp, _ = mpmath.mpf(x)._mpf_
    value = Fraction(int(man)) * Fraction(2) ** int(exp)
    return -value if sign else value


def convergent(x: Fraction, tol: Fraction) -> Fraction:
    """The first continued-fraction convergent p/q of ``x`` with |x - p/q| <= ``tol``."""
    h0, h1, k0, k1 = 0, 1, 1, 0
    rest = x
    while True:
        a = rest.numerator // rest.denominator
        h0, h1 = h1, a * h1 + h0
        k0, k1 = k1, a * k1 + k0
        approx = Fraction(h1, k1)
        if abs(x - approx) <= tol or rest == a:
            return approx
        rest = 1 / (rest - a)


def cos_sin(angle: sp.Rational) -> tuple[sp.Rational, sp.Rational]:
    """Exact rational (cos, sin) of a rotation by ``angle`` (rad), with cos^2 + sin^2 = 1."""
    a = Fraction(int(angle.p), int(angle.q))
    with mpmath.workdps(DIGITS):
        half_pi = mpmath.pi / 2
        k = int(mpmath.nint(mpmath.mpf(a.numerator) / a.denominator / half_pi))
        off = _fraction(mpmath.mpf(a.numerator) / a.denominator - k * half_pi)
        if abs(off) <= QUARTER_TOL:
            return ((sp.Integer(1), sp.Integer(0)), (sp.Integer(0), sp.Integer(1)),
                    (sp.Integer(-1), sp.Integer(0)), (sp.Integer(0), sp.Integer(-1)))[k % 4]
        tan_half = _fraction(mpmath.tan(mpmath.mpf(a.numerator) / a.denominator / 2))
    t = convergent(tan_half, TAN_TOL)
    c, s = (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)
    return sp.Rational(c.numerator, c.denominator), sp.Rational(s.numerator, s.denominator)


def rpy_matrix(rpy: list[sp.Rational]) -> sp.Matrix:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (the URDF convention), exactly orthogonal and rational."""
    (cr, sr), (cp, sp_), (cy, sy) = (cos_sin(a) for a in rpy)
    rx = sp.Matrix([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = sp.Matrix([[cp, 0, sp_], [0, 1, 0], [-sp_, 0, cp]])
    rz = sp.Matrix([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz * ry * rx
