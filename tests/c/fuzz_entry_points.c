/* Bounded random fuzz of every entry point of a generated elsync library (any system).
 *
 * Build (see embedded/tools/fuzz_c.py): gcc -std=c99 -fsanitize=address,undefined
 *   -DSYS=<sys> -DSYSU=<SYS> -I <folder> fuzz_entry_points.c <sys>.c <sys>_kernels.c -lm
 * Usage: fuzz <calls per entry point> <seed>
 * Inputs: every real drawn from a mix of plausible values, extreme but finite magnitudes
 * (10^U(-300, 300) double, 10^U(-37, 38) float, the largest finite), zeros, subnormals and a
 * few NaN/Inf; masks mostly valid (a full or a random 0/1 pattern), sometimes not.
 * Invariants per call: status OK => every output (torque, rate, step bound, new estimate,
 * dx, M, ideal estimates) finite and |tau| <= tau_max; any other status => the safe zero
 * torque, the estimates bit-identical and the rates/dx/M/est outputs not written.
 * Prints "fuzz <entry> calls <n> ok <k> refused <r>" per entry point and "failures <f>";
 * exit status = number of failures (capped at 255 by the shell). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define XCAT(a, b) a##b
#define CAT(a, b) XCAT(a, b)
#define STR2(x) #x
#define STR(x) STR2(x)
#define FN(name) CAT(CAT(SYS, _), name)
#define ST(name) CAT(CAT(SYSU, _), name)
#include STR(SYS.h)

typedef CAT(SYS, _real) real;
typedef FN(status_t) status_t;
#define NQ ST(NQ)
#define NP ST(NP)
#define LEN(obj) ((int)(sizeof(obj) / sizeof(real)))
#define N_ENTRY 13

static unsigned long long rng_state;
static unsigned long long next_u64(void) {
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return rng_state * 2685821657736338717ULL;
}
static double uni(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }

static real v_inf, v_nan;
static long failures = 0;

static int finite_r(real v) {
  volatile real d = v - v;
  return d == 0;
}

static int all_finite(const real *p, int len) {
  int i;
  for (i = 0; i < len; ++i) {
    if (!finite_r(p[i])) return 0;
  }
  return 1;
}

/* One real: plausible (scale s), extreme finite, zero, subnormal, or rarely NaN/Inf. */
static real draw(double s, int positive) {
  double u = uni(), v;
  int big_exp = sizeof(real) == 8 ? 300 : 37;
  if (u < 0.55) {
    v = s * (positive ? uni() + 1e-3 : 2 * uni() - 1);
  } else if (u < 0.85) {
    v = pow(10.0, (2 * uni() - 1) * big_exp);
    if (!positive && uni() < 0.5) v = -v;
  } else if (u < 0.9) {
    v = sizeof(real) == 8 ? DBL_MAX : FLT_MAX;
    if (!positive && uni() < 0.5) v = -v;
  } else if (u < 0.95) {
    v = 0;
  } else if (u < 0.985) {
    v = (sizeof(real) == 8 ? DBL_MIN : FLT_MIN) / 64;
  } else {
    return uni() < 0.5 ? v_nan : (uni() < 0.5 ? v_inf : -v_inf);
  }
  return (real)v;
}

static void draw_n(real *p, int len, double s, int positive, double p_wild) {
  int i;
  for (i = 0; i < len; ++i) {
    p[i] = uni() < p_wild ? draw(s, positive) : (real)(s * (positive ? uni() + 0.05 : 2 * uni() - 1));
  }
}

static FN(gains_t) g;
static FN(limits_t) lim;
static FN(state_t) xi, xj;
static FN(leader_t) lead;
static FN(follower_t) foll;
static FN(leader_mask_t) lmask;
static FN(follower_mask_t) fmask;
static real r[NQ], tau_i[NQ], p[NP], p2[NP], dt;

static void draw_mask(real *m, int len) {
  double u = uni();
  int i;
  for (i = 0; i < len; ++i) {
    m[i] = u < 0.4 ? 1 : (real)(next_u64() & 1u);
  }
  if (uni() < 0.03) m[next_u64() % (unsigned)len] = draw(1.0, 0);
}

static void draw_all(void) {
  int i;
  double wild = uni() < 0.5 ? 0.0 : 0.3;
  draw_n(&g.k_p, 1, 100, 1, wild * 0.3);
  draw_n(&g.k_v, 1, 20, 1, wild * 0.3);
  draw_n(&g.Q, 1, 20, 1, wild * 0.3);
  draw_n(&g.S, 1, 20, 1, wild * 0.3);
  draw_n(g.Lambda, NQ, 2, 1, wild * 0.3);
  draw_n(lim.tau_max, NQ, 2, 1, wild * 0.3);
  for (i = 0; i < NQ; ++i) lim.delta[i] = lim.tau_max[i] * (real)(0.05 + 0.9 * uni());
  draw_n(&lim.mu, 1, 100, 1, wild * 0.3);
  draw_n(&lim.m_min, 1, 0.1, 1, wild * 0.3);
  draw_n((real *)&xi, LEN(xi), 2, 0, wild);
  draw_n((real *)&xj, LEN(xj), 2, 0, wild);
  draw_n(r, NQ, 50, 0, wild);
  draw_n(tau_i, NQ, 1, 0, wild);
  draw_n((real *)&lead, LEN(lead), 1, 0, wild);
  draw_n((real *)&foll, LEN(foll), 1, 0, wild);
  draw_n(p, NP, 0.1, 1, wild * 0.5);
  draw_n(p2, NP, 0.1, 1, wild * 0.5);
  if (uni() < 0.05) p[next_u64() % NP] = -p[0];
  dt = (real)(uni() < 0.9 ? pow(10.0, -7 + 4 * uni()) : (double)draw(1e-3, 0));
  draw_mask((real *)&lmask, LEN(lmask));
  draw_mask((real *)&fmask, LEN(fmask));
}

static int zero_out(const FN(output_t) *o) {
  int i;
  for (i = 0; i < NQ; ++i) {
    if (o->tau[i] != 0 || o->tau_ad[i] != 0 || o->tau_c[i] != 0 || o->dtau_ad[i] != 0 ||
        o->inject[i] != 0) {
      return 0;
    }
  }
  return 1;
}

static int tau_ok(const FN(output_t) *o) {
  int i;
  if (!all_finite((const real *)o, LEN(*o))) return 0;
  for (i = 0; i < NQ; ++i) {
    if (!(fabs((double)o->tau[i]) <= (double)lim.tau_max[i])) return 0;
  }
  return 1;
}

static const char *NAMES[N_ENTRY] = {
    "leader_step", "follower_step", "leader_control", "follower_control", "leader_rates",
    "follower_rates", "leader_control_rates", "follower_control_rates", "plant", "mass_matrix",
    "ideal_leader", "ideal_follower", "dt_max"};
static long calls[N_ENTRY], oks[N_ENTRY];

static void fail(int e, const char *why, int st) {
  ++failures;
  if (failures <= 20) printf("FAIL %s: %s (status %d)\n", NAMES[e], why, st);
}

static void one(int e) {
  FN(leader_t) l0 = lead, dl;
  FN(follower_t) f0 = foll, df;
  FN(output_t) o;
  FN(state_t) dx;
  real M[NQ * NQ], h = 7;
  status_t st;
  int has_out = e < 4 || e == 6 || e == 7, est_out = 0;
  memset(&o, 0x5a, sizeof o);
  memset(&dl, 0x5a, sizeof dl);
  memset(&df, 0x5a, sizeof df);
  memset(&dx, 0x5a, sizeof dx);
  memset(M, 0x5a, sizeof M);
  switch (e) {
    case 0: st = FN(leader_step)(&xi, r, &g, &lim, &lmask, dt, &lead, &o); break;
    case 1: st = FN(follower_step)(&xj, &xi, tau_i, &g, &lim, &fmask, dt, &foll, &o); break;
    case 2: st = FN(leader_control)(&xi, r, &g, &lim, &lmask, &lead, &o); break;
    case 3: st = FN(follower_control)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, &o); break;
    case 4: st = FN(leader_rates)(&xi, r, &g, &lim, &lmask, &lead, &dl); break;
    case 5: st = FN(follower_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, &df); break;
    case 6: st = FN(leader_control_rates)(&xi, r, &g, &lim, &lmask, &lead, &o, &dl); break;
    case 7: st = FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, &o, &df);
            break;
    case 8: st = FN(plant)(&xi, tau_i, p, &dx); break;
    case 9: st = FN(mass_matrix)(p, xi.q, M); break;
    case 10: st = FN(ideal_leader)(p, xi.q, &dl); est_out = 1; break;
    case 11: st = FN(ideal_follower)(p, p2, xj.q, xi.q, &df); est_out = 1; break;
    default: st = FN(follower_dt_max)(&g, &lim, xi.qd[0] * xi.qd[0], tau_i[0] * tau_i[0], &h);
  }
  ++calls[e];
  if (st == ST(OK)) {
    ++oks[e];
    if (has_out && !tau_ok(&o)) fail(e, "OK with a non-finite output or |tau| > tau_max", st);
    if ((e == 4 || e == 6 || e == 10) && !all_finite((real *)&dl, LEN(dl))) fail(e, "OK, rates", st);
    if ((e == 5 || e == 7 || e == 11) && !all_finite((real *)&df, LEN(df))) fail(e, "OK, rates", st);
    if (e == 0 && !all_finite((real *)&lead, LEN(lead))) fail(e, "OK, new estimate", st);
    if (e == 1 && !all_finite((real *)&foll, LEN(foll))) fail(e, "OK, new estimate", st);
    if (e == 8 && !all_finite((real *)&dx, LEN(dx))) fail(e, "OK, dx", st);
    if (e == 9 && !all_finite(M, NQ * NQ)) fail(e, "OK, M", st);
    if (e == 12 && !(finite_r(h) && h >= 0)) fail(e, "OK, dt_max", st);
  } else {
    FN(leader_t) sl;
    FN(follower_t) sf;
    FN(state_t) sx;
    real sM[NQ * NQ];
    memset(&sl, 0x5a, sizeof sl);
    memset(&sf, 0x5a, sizeof sf);
    memset(&sx, 0x5a, sizeof sx);
    memset(sM, 0x5a, sizeof sM);
    if (has_out && !zero_out(&o)) fail(e, "torque not zero", st);
    if (memcmp(&l0, &lead, sizeof lead) != 0) fail(e, "leader estimates changed", st);
    if (memcmp(&f0, &foll, sizeof foll) != 0) fail(e, "follower estimates changed", st);
    if (memcmp(&sl, &dl, sizeof dl) != 0 && !est_out) fail(e, "leader rates written", st);
    if (memcmp(&sl, &dl, sizeof dl) != 0 && est_out) fail(e, "ideal estimate written", st);
    if (memcmp(&sf, &df, sizeof df) != 0) fail(e, "follower rates written", st);
    if (memcmp(&sx, &dx, sizeof dx) != 0) fail(e, "dx written", st);
    if (memcmp(sM, M, sizeof M) != 0) fail(e, "M written", st);
    if (e == 12 && h != 7) fail(e, "dt_max written", st);
  }
}

int main(int argc, char **argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000, k;
  int e;
  volatile real big = (real)1e30;
  rng_state = argc > 2 ? strtoull(argv[2], 0, 10) | 1u : 88172645463325252ULL;
  v_inf = big * big * big * big * big * big * big * big * big * big * big;
  v_nan = v_inf - v_inf;
  for (k = 0; k < n; ++k) {
    for (e = 0; e < N_ENTRY; ++e) {
      draw_all();
      one(e);
    }
  }
  for (e = 0; e < N_ENTRY; ++e) {
    printf("fuzz %s calls %ld ok %ld refused %ld\n", NAMES[e], calls[e], oks[e],
           calls[e] - oks[e]);
  }
  printf("failures %ld\n", failures);
  return failures > 255 ? 255 : (int)failures;
}
