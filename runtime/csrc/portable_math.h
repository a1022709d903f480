/* Portable elementary functions of the runtime: the same bits on every IEEE 754 host.
 *
 * glibc picks its sin, cos and pow by CPU feature (FMA, AVX2, AVX-512) and other C libraries
 * have their own, so a trajectory that calls them depends on the machine in its last bits, and
 * a saturated, chaotic run (the paper's mu = 100) then ends elsewhere. The runtime's own
 * transcendental calls -- the reference signal's sin and cos and the step controller's
 * err^(-1/5) -- are therefore written here with + - * / only (and frexp/ldexp, which are exact),
 * compiled with -ffp-contract=off: their results are a function of their inputs alone.
 *
 * sin/cos: fdlibm's method (Sun Microsystems, 1993; as in FreeBSD's msun): Cody-Waite reduction
 * by pi/2 split into 33-bit parts, up to three rounds (exact for |x| < 2^20 pi/2), then the
 * minimax kernels on [-pi/4, pi/4]; error < 1 ulp (tests/test_runtime_portable_math.py checks
 * it against mpmath). Beyond 2^20 pi/2 (10^6 rad) the reduction is no longer exact and the
 * libm is called: the only host-dependent case, documented in docs/runtime.md.
 * els_pow_m1_5: x^(-1/5) for finite x > 0 by frexp, a table of 2^(-s/5) and Newton's iteration
 * for y^-5 = m; error <= 2 ulp.
 */
#ifndef ELS_PORTABLE_MATH_H
#define ELS_PORTABLE_MATH_H

#include <math.h>

#define ELS_PIO2_1 1.57079632673412561417e+00  /* first 33 bits of pi/2 */
#define ELS_PIO2_1T 6.07710050650619224932e-11 /* pi/2 - ELS_PIO2_1 */
#define ELS_PIO2_2 6.07710050630396597660e-11  /* second 33 bits of pi/2 */
#define ELS_PIO2_2T 2.02226624879595063154e-21 /* pi/2 - (ELS_PIO2_1 + ELS_PIO2_2) */
#define ELS_PIO2_3 2.02226624871116645580e-21  /* third 33 bits of pi/2 */
#define ELS_PIO2_3T 8.47842766036889956997e-32 /* pi/2 - (the three parts) */
#define ELS_INVPIO2 6.36619772367581382433e-01 /* 2/pi */
#define ELS_REDUCE_MAX 1647099.3291652855       /* 2^20 pi/2 */

/* sin(x + y) for |x + y| <= pi/4, y the tail of x (fdlibm __kernel_sin). */
static double els_kernel_sin(double x, double y) {
  const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
               S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
               S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
  double z = x * x, v = z * x;
  double r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
  return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

/* cos(x + y) for |x + y| <= pi/4 (fdlibm __kernel_cos, FreeBSD's form). */
static double els_kernel_cos(double x, double y) {
  const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
               C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
               C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
  double z = x * x, w = z * z;
  double r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
  double hz = 0.5 * z;
  w = 1.0 - hz;
  return w + (((1.0 - w) - hz) + (z * r - x * y));
}

/* x = n pi/2 + (y[0] + y[1]) for |x| <= ELS_REDUCE_MAX; returns n mod 4 (fdlibm's medium
 * case of __ieee754_rem_pio2; the rounds stop once no cancellation is left). */
static int els_rem_pio2(double x, double *y) {
  double fn = floor(x * ELS_INVPIO2 + 0.5), r, w, t;
  int ex, ey, n;
  long k = (long)fn;
  r = x - fn * ELS_PIO2_1; /* exact: fn has at most 21 bits, the part 33 */
  w = fn * ELS_PIO2_1T;
  y[0] = r - w;
  (void)frexp(x, &ex);
  (void)frexp(y[0], &ey);
  if (ex - ey > 16) { /* second round, good to 118 bits */
    t = r;
    w = fn * ELS_PIO2_2;
    r = t - w;
    w = fn * ELS_PIO2_2T - ((t - r) - w);
    y[0] = r - w;
    (void)frexp(y[0], &ey);
    if (ex - ey > 49) { /* third round, good to 151 bits */
      t = r;
      w = fn * ELS_PIO2_3;
      r = t - w;
      w = fn * ELS_PIO2_3T - ((t - r) - w);
      y[0] = r - w;
    }
  }
  y[1] = (r - y[0]) - w;
  n = (int)(((k % 4) + 4) % 4);
  return n;
}

/* sin and cos of one argument. */
static void els_sincos(double x, double *s, double *c) {
  double y[2];
  int n;
  if (!(fabs(x) <= ELS_REDUCE_MAX)) { /* NaN, +-Inf, or beyond the exact reduction */
    *s = sin(x);
    *c = cos(x);
    return;
  }
  if (fabs(x) <= 0.7853981633974483) { /* |x| <= pi/4: no reduction */
    *s = els_kernel_sin(x, 0.0);
    *c = els_kernel_cos(x, 0.0);
    return;
  }
  n = els_rem_pio2(x, y);
  switch (n) {
    case 0: *s = els_kernel_sin(y[0], y[1]); *c = els_kernel_cos(y[0], y[1]); break;
    case 1: *s = els_kernel_cos(y[0], y[1]); *c = -els_kernel_sin(y[0], y[1]); break;
    case 2: *s = -els_kernel_sin(y[0], y[1]); *c = -els_kernel_cos(y[0], y[1]); break;
    default: *s = -els_kernel_cos(y[0], y[1]); *c = els_kernel_sin(y[0], y[1]); break;
  }
}

/* x^(-1/5) for finite x > 0 (the DOPRI step controller's factor). */
static double els_pow_m1_5(double x) {
  static const double two_m_s5[5] = {1.0, 0.87055056329612413914, 0.75785828325519904117,
                                     0.65975395538644712969, 0.5743491774985175034};
  int e, q, s, i;
  double m = frexp(x, &e), y; /* x = m 2^e, m in [1/2, 1) */
  q = e >= 0 ? e / 5 : -((4 - e) / 5); /* floor(e / 5) */
  s = e - 5 * q;                       /* 0..4 */
  y = 1.1486983549970351 - 0.29739670999407 * (m - 0.5); /* the chord of m^(-1/5) */
  for (i = 0; i < 6; ++i) y = y + 0.2 * (y * (1.0 - m * ((y * y) * (y * y) * y)));
  return ldexp(y * two_m_s5[s], -q);
}

#endif
