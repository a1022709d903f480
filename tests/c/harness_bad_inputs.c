/* Run-time validation harness for a generated elsync library (any system).
 *
 * Build (see tests/test_codegen_harness.py):
 *   gcc -std=c99 -Wall -Wextra -Werror -pedantic -fsanitize=address,undefined \
 *       -DSYS=spacecraft -DSYSU=SPACECRAFT -I generated/spacecraft harness_bad_inputs.c \
 *       generated/spacecraft/spacecraft.c generated/spacecraft/spacecraft_kernels.c -lm
 * For every real input entry of every entry point and each of NaN, -NaN, signalling NaN, +Inf,
 * -Inf; for every pointer argument of every entry point set to NULL; for bad gains, limits and
 * dt (0, negative, huge, NaN, Inf): checks the status code, that the estimates are bit-identical
 * afterwards (memcmp) and that the output torque is the safe zero. Subnormal states, signals and
 * estimates are accepted (status OK, finite torque). Structure masks: both structures
 * ("full", "masked") run the whole matrix; a mask entry other than 0/1 gives E_MASK; masked-out
 * entries survive a step bit-identical. Precedence in the steps: a non-finite estimate with a bad
 * dt is E_NONFINITE, with a bad gain E_GAIN. Extreme but finite inputs (1e154 / 1e19, the largest
 * finite): OK only with finite outputs, else E_RESULT / E_DT_UNSTABLE with the safe outputs.
 * C89 as well as C99 (-std=c89 -pedantic):
 * no NAN/INFINITY/isfinite macros, the special values are built at run time.
 * Exit status = number of failed checks; one line per failure on stdout. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define XCAT(a, b) a##b
#define CAT(a, b) XCAT(a, b)
#define STR2(x) #x
#define STR(x) STR2(x)
#define FN(name) CAT(CAT(SYS, _), name)
#define ST(name) CAT(CAT(SYSU, _), name)
#include STR(SYS.h)

/* The bad-input matrix under a board's cost probe (embedded/flight/probe_bad_inputs.c) names
 * each group of cases; elsewhere the hook is empty. */
#ifdef HARNESS_PROBE
void harness_class(const char *name);
#define HARNESS_CLASS(name) harness_class(name)
#else
#define HARNESS_CLASS(name) ((void)0)
#endif

typedef CAT(SYS, _real) real;
typedef FN(status_t) status_t;
typedef FN(gains_t) gains_t;
typedef FN(limits_t) limits_t;
typedef FN(state_t) state_t;
typedef FN(leader_t) leader_t;
typedef FN(follower_t) follower_t;
typedef FN(output_t) output_t;
typedef FN(leader_mask_t) leader_mask_t;
typedef FN(follower_mask_t) follower_mask_t;

#define NQ ST(NQ)
#define NP ST(NP)
#define LEN(obj) ((int)(sizeof(obj) / sizeof(real)))

static int failures = 0;
static int checks = 0;

/* Special values, built at run time (C89 has no NAN/INFINITY; volatile defeats folding). */
static real v_inf, v_nan, v_snan, v_subnormal;

static int is_finite_real(real v) {
  volatile real d = v - v;
  return d == 0;
}

static void make_specials(void) {
  volatile real big = (real)1e30;
  unsigned char bytes[sizeof(real)];
  real one = 1;
  int little, i;
  v_inf = big * big * big * big * big * big * big * big * big * big * big;
  v_nan = v_inf - v_inf;
  /* signalling NaN: exponent all ones, quiet bit clear, payload 1 in the next-lower bit */
  memcpy(bytes, &one, sizeof one);
  little = bytes[sizeof(real) - 1] != 0;  /* sign/exponent byte of 1.0 is the last one */
  memset(bytes, 0, sizeof bytes);
  if (sizeof(real) == 8) {
    bytes[7] = 0x7F; bytes[6] = 0xF4;     /* 0x7FF4000000000000 */
  } else {
    bytes[3] = 0x7F; bytes[2] = 0xA0;     /* 0x7FA00000 */
  }
  if (!little) {
    for (i = 0; i < (int)sizeof(real) / 2; ++i) {
      unsigned char t = bytes[i];
      bytes[i] = bytes[sizeof(real) - 1 - i];
      bytes[sizeof(real) - 1 - i] = t;
    }
  }
  memcpy(&v_snan, bytes, sizeof v_snan);
  v_subnormal = (real)(sizeof(real) == 8 ? DBL_MIN : FLT_MIN);
  for (i = 0; i < 10; ++i) {
    v_subnormal = v_subnormal / 2;
  }
}

static void expect(int ok, const char *what, int index, int got) {
  ++checks;
  if (!ok) {
    ++failures;
    printf("FAIL %s [%d] (status %d)\n", what, index, got);
  }
}

static int zero_torque(const output_t *o) {
  int i;
  for (i = 0; i < NQ; ++i) {
    if (o->tau[i] != 0 || o->tau_c[i] != 0 || o->tau_ad[i] != 0 || o->inject[i] != 0 ||
        o->dtau_ad[i] != 0) {
      return 0;
    }
  }
  return 1;
}

static void fill(real *p, int len, double base, double step) {
  int i;
  for (i = 0; i < len; ++i) {
    p[i] = (real)(base + step * (double)(i % 7));
  }
}

static gains_t g;
static limits_t lim;
static state_t xi, xj;
static real r[NQ], tau_i[NQ], p[NP];
static leader_t lead;
static follower_t foll;
static real dt;
static leader_mask_t lmask;
static follower_mask_t fmask;
static FN(structure_t) structure;

static void reset(void) {
  g.k_p = 50; g.k_v = 10; g.Q = 10; g.S = 10;
  fill(g.Lambda, NQ, 1.0, 0.0);
  fill(lim.tau_max, NQ, 1.0, 0.0);
  fill(lim.delta, NQ, 0.1, 0.0);
  lim.mu = 1; lim.m_min = (real)0.01;
  fill(xi.q, NQ, 0.1, 0.05); fill(xi.qd, NQ, 0.1, -0.03);
  fill(xj.q, NQ, 0.2, -0.02); fill(xj.qd, NQ, -0.1, 0.04);
  fill(r, NQ, 0.5, 0.1); fill(tau_i, NQ, 0.3, -0.1); fill(p, NP, 0.02, 0.01);
  fill((real *)&lead, LEN(lead), 0.01, 0.002);
  fill((real *)&foll, LEN(foll), -0.01, 0.003);
  dt = (real)1e-7;
  FN(leader_mask_init)(structure, &lmask);
  FN(follower_mask_init)(structure, &fmask);
}

/* One call of every stateful entry point; returns the status of `which`. */
static status_t call(int which, output_t *o) {
  switch (which) {
    case 0: return FN(leader_step)(&xi, r, &g, &lim, &lmask, dt, &lead, o);
    case 1: return FN(follower_step)(&xj, &xi, tau_i, &g, &lim, &fmask, dt, &foll, o);
    case 2: return FN(leader_control)(&xi, r, &g, &lim, &lmask, &lead, o);
    case 3: return FN(follower_control)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, o);
    case 4: case 5: {
      leader_t dl; follower_t df;
      return which == 4 ? FN(leader_rates)(&xi, r, &g, &lim, &lmask, &lead, &dl)
                        : FN(follower_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, &df);
    }
    default: {
      /* fused control + rates: on failure the rates must stay unwritten (sentinel 7) */
      leader_t dl; follower_t df;
      status_t st;
      int i, kept = 1;
      fill((real *)&dl, LEN(dl), 7.0, 0.0);
      fill((real *)&df, LEN(df), 7.0, 0.0);
      st = which == 6 ? FN(leader_control_rates)(&xi, r, &g, &lim, &lmask, &lead, o, &dl)
                      : FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, o,
                                                   &df);
      for (i = 0; i < LEN(dl); ++i) kept = kept && ((real *)&dl)[i] == 7;
      for (i = 0; i < LEN(df); ++i) kept = kept && ((real *)&df)[i] == 7;
      if (st != ST(OK)) expect(kept, "fused: rates written on failure", 0, (int)st);
      return st;
    }
  }
}

static const char *NAMES[8] = {"leader_step", "follower_step", "leader_control",
                               "follower_control", "leader_rates", "follower_rates",
                               "leader_control_rates", "follower_control_rates"};

/* Inject v into entry k of buffer buf of length len for entry point `which`; expect `want`. */
static void poke(int which, real *buf, int len, real v, status_t want, const char *what) {
  int k;
  for (k = 0; k < len; ++k) {
    leader_t lead0;
    follower_t foll0;
    output_t o;
    status_t st;
    real saved;
    reset();
    saved = buf[k];
    buf[k] = v;
    memcpy(&lead0, &lead, sizeof lead);
    memcpy(&foll0, &foll, sizeof foll);
    fill(o.tau, NQ, 9.0, 0.0);
    st = call(which, &o);
    expect(st == want, what, k, (int)st);
    expect(memcmp(&lead0, &lead, sizeof lead) == 0, "leader estimates changed", k, (int)st);
    expect(memcmp(&foll0, &foll, sizeof foll) == 0, "follower estimates changed", k, (int)st);
    if (which < 4 || which > 5) {
      expect(zero_torque(&o), "torque not zero", k, (int)st);
    }
    buf[k] = saved;
  }
}

static void nonfinite(int which) {
  real bad[5];
  int b;
  bad[0] = v_nan; bad[1] = -v_nan; bad[2] = v_snan; bad[3] = v_inf; bad[4] = -v_inf;
  for (b = 0; b < 5; ++b) {
    real v = bad[b];
    status_t nf = ST(E_NONFINITE);
    char what[96];
    sprintf(what, "%s non-finite %d", NAMES[which], b);
    poke(which, (real *)&g, LEN(g), v, nf, what);
    poke(which, (real *)&lim, LEN(lim), v, nf, what);
    if (which % 2 == 0) {
      poke(which, (real *)&xi, LEN(xi), v, nf, what);
      poke(which, r, NQ, v, nf, what);
      poke(which, (real *)&lead, LEN(lead), v, nf, what);
    } else {
      poke(which, (real *)&xj, LEN(xj), v, nf, what);
      poke(which, (real *)&xi, LEN(xi), v, nf, what);
      poke(which, tau_i, NQ, v, nf, what);
      poke(which, (real *)&foll, LEN(foll), v, nf, what);
    }
    if (which < 2) {
      poke(which, &dt, 1, v, nf, what);
    }
  }
}

static void bad_values(int which) {
  char what[96];
  HARNESS_CLASS("gain");
  sprintf(what, "%s gain", NAMES[which]);
  poke(which, &g.k_p, 1, 0, ST(E_GAIN), what);
  poke(which, &g.k_v, 1, -1, ST(E_GAIN), what);
  poke(which, &g.Q, 1, 0, ST(E_GAIN), what);
  poke(which, &g.S, 1, 0, ST(E_GAIN), what);
  poke(which, g.Lambda, NQ, 0, ST(E_GAIN), what);
  HARNESS_CLASS("limit");
  sprintf(what, "%s limit", NAMES[which]);
  poke(which, lim.tau_max, NQ, 0, ST(E_LIMIT), what);
  poke(which, lim.tau_max, NQ, -1, ST(E_LIMIT), what);
  poke(which, lim.tau_max, NQ, (real)0.05, ST(E_LIMIT), what);  /* delta (0.1) >= tau_max */
  poke(which, lim.delta, NQ, 0, ST(E_LIMIT), what);
  poke(which, lim.delta, NQ, 1, ST(E_LIMIT), what);              /* delta == tau_max */
  poke(which, &lim.mu, 1, (real)-0.1, ST(E_LIMIT), what);
  poke(which, &lim.m_min, 1, 0, ST(E_LIMIT), what);
  if (which < 2) {
    HARNESS_CLASS("dt");
    sprintf(what, "%s dt", NAMES[which]);
    poke(which, &dt, 1, 0, ST(E_DT), what);
    poke(which, &dt, 1, (real)-1e-3, ST(E_DT), what);
    poke(which, &dt, 1, 10, ST(E_DT_UNSTABLE), what);
    poke(which, &dt, 1, (real)1e30, ST(E_DT_UNSTABLE), what);
    poke(which, &dt, 1, (real)(sizeof(real) == 8 ? DBL_MAX : FLT_MAX), ST(E_DT_UNSTABLE), what);
  }
}

/* Precedence in the steps (which check reports first), as in the other entry points: a
 * non-finite estimate with a bad dt (0, negative, over the step bound) is E_NONFINITE with
 * dt_max 0 (the steps check the estimates after their update, then classify a refusal); with
 * a bad gain it is E_GAIN (gains and limits are checked first). */
static void precedence(int which) {
  real dts[4];
  int b, k, len = which == 0 ? LEN(lead) : LEN(foll);
  char what[96];
  dts[0] = 0; dts[1] = (real)-1e-3; dts[2] = 10; dts[3] = (real)1e30;
  sprintf(what, "%s precedence", NAMES[which]);
  for (b = 0; b < 5; ++b) {
    for (k = 0; k < len; ++k) {
      leader_t lead0;
      follower_t foll0;
      output_t o;
      status_t st;
      real *est = which == 0 ? (real *)&lead : (real *)&foll;
      real v = b == 0 ? v_nan : b == 1 ? v_inf : b == 2 ? -v_inf : b == 3 ? v_snan : -v_nan;
      int d;
      for (d = 0; d < 5; ++d) {
        reset();
        est[k] = v;
        if (d < 4) {
          dt = dts[d];
        } else {
          g.k_p = 0;
        }
        memcpy(&lead0, &lead, sizeof lead);
        memcpy(&foll0, &foll, sizeof foll);
        fill(o.tau, NQ, 9.0, 0.0);
        o.dt_max = 9;
        st = call(which, &o);
        expect(st == (d < 4 ? ST(E_NONFINITE) : ST(E_GAIN)), what, k, (int)st);
        expect(zero_torque(&o) && o.dt_max == 0, "precedence: outputs not safe", k, (int)st);
        expect(memcmp(&lead0, &lead, sizeof lead) == 0, "precedence: estimates changed", k, st);
        expect(memcmp(&foll0, &foll, sizeof foll) == 0, "precedence: estimates changed", k, st);
      }
    }
  }
}

/* Mask entries not exactly 0 or 1: E_MASK, zero torque, estimates bit-identical. */
static void bad_masks(int which) {
  real bad[6];
  int b;
  char what[96];
  bad[0] = (real)0.5; bad[1] = 2; bad[2] = -1; bad[3] = v_nan; bad[4] = v_inf; bad[5] = v_subnormal;
  sprintf(what, "%s mask", NAMES[which]);
  for (b = 0; b < 6; ++b) {
    if (which % 2 == 0) {
      poke(which, (real *)&lmask, LEN(lmask), bad[b], ST(E_MASK), what);
    } else {
      poke(which, (real *)&fmask, LEN(fmask), bad[b], ST(E_MASK), what);
    }
  }
}

/* A bad mask reports first, whatever else is wrong (the steps check their mask in their
 * update and classify every refusal): a mask entry of 0.5 or NaN together with a bad gain, a
 * NaN state, a NaN estimate, dt = 0 or dt over the step bound gives E_MASK, zero torque,
 * dt_max 0 and the estimates bit-identical, in every entry point. */
static void mask_precedence(int which) {
  int b, k, c, len = which % 2 == 0 ? LEN(lmask) : LEN(fmask);
  char what[96];
  sprintf(what, "%s mask precedence", NAMES[which]);
  for (b = 0; b < 2; ++b) {
    for (k = 0; k < len; ++k) {
      for (c = 0; c < 5; ++c) {
        leader_t lead0;
        follower_t foll0;
        output_t o;
        status_t st;
        reset();
        if (which % 2 == 0) {
          ((real *)&lmask)[k] = b == 0 ? (real)0.5 : v_nan;
        } else {
          ((real *)&fmask)[k] = b == 0 ? (real)0.5 : v_nan;
        }
        if (c == 0) {
          g.k_p = 0;
        } else if (c == 1) {
          xi.q[0] = v_nan;
          xj.q[0] = v_nan;
        } else if (c == 2) {
          ((real *)&lead)[0] = v_nan;
          ((real *)&foll)[0] = v_nan;
        } else {
          dt = c == 3 ? 0 : (real)1e30;
        }
        memcpy(&lead0, &lead, sizeof lead);
        memcpy(&foll0, &foll, sizeof foll);
        fill(o.tau, NQ, 9.0, 0.0);
        o.dt_max = 9;
        st = call(which, &o);
        expect(st == ST(E_MASK), what, k, (int)st);
        expect(memcmp(&lead0, &lead, sizeof lead) == 0, "mask precedence: estimates changed", k,
               (int)st);
        expect(memcmp(&foll0, &foll, sizeof foll) == 0, "mask precedence: estimates changed", k,
               (int)st);
        if (which < 4 || which > 5) {
          expect(zero_torque(&o) && o.dt_max == 0, "mask precedence: outputs not safe", k,
                 (int)st);
        }
      }
    }
  }
}

/* Extreme but finite inputs (|x| up to 1e154 double, 1e19 float, and the largest finite):
 * either OK with every output finite and |tau| <= tau_max, or a refusal (E_RESULT,
 * E_DT_UNSTABLE) with zero torque and estimates bit-identical. Never OK with NaN/Inf. */
static int n_extreme_ok = 0, n_extreme_refused = 0;
static void extreme_one(int which, real *buf, int len, real v, const char *what) {
  int k, i;
  for (k = 0; k < len; ++k) {
    leader_t lead0;
    follower_t foll0;
    output_t o;
    status_t st;
    reset();
    buf[k] = v;
    memcpy(&lead0, &lead, sizeof lead);
    memcpy(&foll0, &foll, sizeof foll);
    st = call(which, &o);
    if (st == ST(OK)) {
      int fin = 1;
      ++n_extreme_ok;
      if (which < 4 || which > 5) {
        for (i = 0; i < NQ; ++i) {
          fin = fin && is_finite_real(o.tau[i]) && is_finite_real(o.tau_c[i]) &&
                is_finite_real(o.tau_ad[i]) && is_finite_real(o.dtau_ad[i]) &&
                is_finite_real(o.inject[i]) && fabs((double)o.tau[i]) <= (double)lim.tau_max[i];
        }
        fin = fin && is_finite_real(o.dt_max);
      }
      for (i = 0; i < LEN(lead) && which % 2 == 0; ++i) fin = fin && is_finite_real(((real *)&lead)[i]);
      for (i = 0; i < LEN(foll) && which % 2 == 1; ++i) fin = fin && is_finite_real(((real *)&foll)[i]);
      expect(fin, what, k, (int)st);
    } else {
      ++n_extreme_refused;
      expect(st == ST(E_RESULT) || st == ST(E_DT_UNSTABLE), what, k, (int)st);
      expect(memcmp(&lead0, &lead, sizeof lead) == 0, "extreme: leader estimates changed", k, st);
      expect(memcmp(&foll0, &foll, sizeof foll) == 0, "extreme: follower estimates changed", k, st);
      if (which < 4 || which > 5) {
        expect(zero_torque(&o), "extreme: torque not zero", k, (int)st);
      }
    }
  }
}

static void extremes(int which) {
  real vals[6];
  int b;
  char what[96];
  vals[0] = (real)(sizeof(real) == 8 ? 1e154 : 1e19);
  vals[1] = -vals[0];
  vals[2] = (real)(sizeof(real) == 8 ? DBL_MAX : FLT_MAX);
  vals[3] = -vals[2];
  vals[4] = (real)(sizeof(real) == 8 ? 1e77 : 1e10);
  vals[5] = -vals[4];
  sprintf(what, "%s extreme finite", NAMES[which]);
  for (b = 0; b < 6; ++b) {
    if (which % 2 == 0) {
      extreme_one(which, (real *)&xi, LEN(xi), vals[b], what);
      extreme_one(which, r, NQ, vals[b], what);
      extreme_one(which, (real *)&lead, LEN(lead), vals[b], what);
    } else {
      extreme_one(which, (real *)&xj, LEN(xj), vals[b], what);
      extreme_one(which, (real *)&xi, LEN(xi), vals[b], what);
      extreme_one(which, tau_i, NQ, vals[b], what);
      extreme_one(which, (real *)&foll, LEN(foll), vals[b], what);
    }
    extreme_one(which, &g.k_p, 1, vals[b] > 0 ? vals[b] : -vals[b], what);
    extreme_one(which, &g.S, 1, vals[b] > 0 ? vals[b] : -vals[b], what);
    extreme_one(which, &lim.mu, 1, vals[b] > 0 ? vals[b] : -vals[b], what);
  }
}

/* Masked structure: a successful step leaves the masked-out Theta entries bit-identical. */
static void masked_entries_kept(void) {
  output_t o;
  leader_t lead0;
  follower_t foll0;
  int i, changed = 0;
  reset();
  memcpy(&lead0, &lead, sizeof lead);
  memcpy(&foll0, &foll, sizeof foll);
  expect(call(0, &o) == ST(OK), "masked: leader_step ok", 0, 0);
  expect(call(1, &o) == ST(OK), "masked: follower_step ok", 0, 0);
  for (i = 0; i < LEN(lmask); ++i) {
    int same = memcmp((real *)&lead + i, (real *)&lead0 + i, sizeof(real)) == 0;
    if (((real *)&lmask)[i] == 0) expect(same, "masked-out leader entry changed", i, 0);
    changed += !same;
  }
  for (i = 0; i < LEN(fmask); ++i) {
    int same = memcmp((real *)&foll + i, (real *)&foll0 + i, sizeof(real)) == 0;
    if (((real *)&fmask)[i] == 0) expect(same, "masked-out follower entry changed", i, 0);
    changed += !same;
  }
  expect(changed > 0, "masked: adapted entries advanced", 0, 0);
}

static void mask_inits(void) {
  leader_mask_t m;
  follower_mask_t f;
  int i, ones = 0, zeros = 0;
  fill((real *)&m, LEN(m), 7.0, 0.0);
  expect(FN(leader_mask_init)((FN(structure_t))7, &m) == ST(E_MASK), "mask_init unknown", 0, 0);
  expect(((real *)&m)[0] == 7, "mask_init unknown wrote", 0, 0);
  expect(FN(leader_mask_init)(ST(STRUCTURE_FULL), 0) == ST(E_NULL), "mask_init NULL", 0, 0);
  expect(FN(follower_mask_init)((FN(structure_t))-1, &f) == ST(E_MASK), "fmask unknown", 0, 0);
  expect(FN(follower_mask_init)(ST(STRUCTURE_MASKED), 0) == ST(E_NULL), "fmask NULL", 0, 0);
  expect(FN(leader_mask_init)(ST(STRUCTURE_FULL), &m) == ST(OK), "mask_init full", 0, 0);
  for (i = 0; i < LEN(m); ++i) expect(((real *)&m)[i] == 1, "full mask entry not 1", i, 0);
  expect(FN(leader_mask_init)(ST(STRUCTURE_MASKED), &m) == ST(OK), "mask_init masked", 0, 0);
  for (i = 0; i < LEN(m); ++i) {
    ones += ((real *)&m)[i] == 1;
    zeros += ((real *)&m)[i] == 0;
  }
  expect(ones + zeros == LEN(m) && ones > 0, "masked mask entries 0/1", ones, zeros);
}

/* Every pointer argument of every entry point NULL: E_NULL, estimates untouched, zero torque. */
static output_t n_o;
static void null_check(status_t st, int out_given, const char *what) {
  expect(st == ST(E_NULL), what, 0, (int)st);
  if (out_given) {
    expect(zero_torque(&n_o) && n_o.dt_max == 0, "NULL: torque not zero", 0, (int)st);
  }
}

static void nulls(void) {
  leader_t dl, lead0;
  follower_t df, foll0;
  state_t dx;
  real h = 0;
  reset();
  memcpy(&lead0, &lead, sizeof lead);
  memcpy(&foll0, &foll, sizeof foll);
#define NUL(expr, out_given) \
  do { fill(n_o.tau, NQ, 9.0, 0.0); fill(n_o.tau_ad, NQ, 9.0, 0.0); n_o.dt_max = 9; \
       null_check((expr), (out_given), #expr); } while (0)
  NUL(FN(leader_step)(&xi, r, &g, &lim, 0, dt, &lead, &n_o), 1);
  NUL(FN(leader_step)(0, r, &g, &lim, &lmask, dt, &lead, &n_o), 1);
  NUL(FN(leader_step)(&xi, 0, &g, &lim, &lmask, dt, &lead, &n_o), 1);
  NUL(FN(leader_step)(&xi, r, 0, &lim, &lmask, dt, &lead, &n_o), 1);
  NUL(FN(leader_step)(&xi, r, &g, 0, &lmask, dt, &lead, &n_o), 1);
  NUL(FN(leader_step)(&xi, r, &g, &lim, &lmask, dt, 0, &n_o), 1);
  NUL(FN(leader_step)(&xi, r, &g, &lim, &lmask, dt, &lead, 0), 0);
  NUL(FN(follower_step)(&xj, &xi, tau_i, &g, &lim, 0, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(0, &xi, tau_i, &g, &lim, &fmask, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(&xj, 0, tau_i, &g, &lim, &fmask, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(&xj, &xi, 0, &g, &lim, &fmask, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(&xj, &xi, tau_i, 0, &lim, &fmask, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(&xj, &xi, tau_i, &g, 0, &fmask, dt, &foll, &n_o), 1);
  NUL(FN(follower_step)(&xj, &xi, tau_i, &g, &lim, &fmask, dt, 0, &n_o), 1);
  NUL(FN(follower_step)(&xj, &xi, tau_i, &g, &lim, &fmask, dt, &foll, 0), 0);
  NUL(FN(leader_control)(&xi, r, &g, &lim, 0, &lead, &n_o), 1);
  NUL(FN(leader_control)(0, r, &g, &lim, &lmask, &lead, &n_o), 1);
  NUL(FN(leader_control)(&xi, 0, &g, &lim, &lmask, &lead, &n_o), 1);
  NUL(FN(leader_control)(&xi, r, 0, &lim, &lmask, &lead, &n_o), 1);
  NUL(FN(leader_control)(&xi, r, &g, 0, &lmask, &lead, &n_o), 1);
  NUL(FN(leader_control)(&xi, r, &g, &lim, &lmask, 0, &n_o), 1);
  NUL(FN(leader_control)(&xi, r, &g, &lim, &lmask, &lead, 0), 0);
  NUL(FN(follower_control)(&xj, &xi, tau_i, &g, &lim, 0, &foll, &n_o), 1);
  NUL(FN(follower_control)(0, &xi, tau_i, &g, &lim, &fmask, &foll, &n_o), 1);
  NUL(FN(follower_control)(&xj, 0, tau_i, &g, &lim, &fmask, &foll, &n_o), 1);
  NUL(FN(follower_control)(&xj, &xi, 0, &g, &lim, &fmask, &foll, &n_o), 1);
  NUL(FN(follower_control)(&xj, &xi, tau_i, 0, &lim, &fmask, &foll, &n_o), 1);
  NUL(FN(follower_control)(&xj, &xi, tau_i, &g, 0, &fmask, &foll, &n_o), 1);
  NUL(FN(follower_control)(&xj, &xi, tau_i, &g, &lim, &fmask, 0, &n_o), 1);
  NUL(FN(follower_control)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, 0), 0);
  NUL(FN(leader_rates)(&xi, r, &g, &lim, 0, &lead, &dl), 0);
  NUL(FN(leader_rates)(0, r, &g, &lim, &lmask, &lead, &dl), 0);
  NUL(FN(leader_rates)(&xi, 0, &g, &lim, &lmask, &lead, &dl), 0);
  NUL(FN(leader_rates)(&xi, r, 0, &lim, &lmask, &lead, &dl), 0);
  NUL(FN(leader_rates)(&xi, r, &g, 0, &lmask, &lead, &dl), 0);
  NUL(FN(leader_rates)(&xi, r, &g, &lim, &lmask, 0, &dl), 0);
  NUL(FN(leader_rates)(&xi, r, &g, &lim, &lmask, &lead, 0), 0);
  NUL(FN(follower_rates)(&xj, &xi, tau_i, &g, &lim, 0, &foll, &df), 0);
  NUL(FN(follower_rates)(0, &xi, tau_i, &g, &lim, &fmask, &foll, &df), 0);
  NUL(FN(follower_rates)(&xj, 0, tau_i, &g, &lim, &fmask, &foll, &df), 0);
  NUL(FN(follower_rates)(&xj, &xi, 0, &g, &lim, &fmask, &foll, &df), 0);
  NUL(FN(follower_rates)(&xj, &xi, tau_i, 0, &lim, &fmask, &foll, &df), 0);
  NUL(FN(follower_rates)(&xj, &xi, tau_i, &g, 0, &fmask, &foll, &df), 0);
  NUL(FN(follower_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, 0, &df), 0);
  NUL(FN(follower_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, 0), 0);
  NUL(FN(leader_control_rates)(&xi, r, &g, &lim, 0, &lead, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(0, r, &g, &lim, &lmask, &lead, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(&xi, 0, &g, &lim, &lmask, &lead, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(&xi, r, 0, &lim, &lmask, &lead, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(&xi, r, &g, 0, &lmask, &lead, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(&xi, r, &g, &lim, &lmask, 0, &n_o, &dl), 1);
  NUL(FN(leader_control_rates)(&xi, r, &g, &lim, &lmask, &lead, 0, &dl), 0);
  NUL(FN(leader_control_rates)(&xi, r, &g, &lim, &lmask, &lead, &n_o, 0), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, 0, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(0, &xi, tau_i, &g, &lim, &fmask, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, 0, tau_i, &g, &lim, &fmask, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, 0, &g, &lim, &fmask, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, 0, &lim, &fmask, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, &g, 0, &fmask, &foll, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, 0, &n_o, &df), 1);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, 0, &df), 0);
  NUL(FN(follower_control_rates)(&xj, &xi, tau_i, &g, &lim, &fmask, &foll, &n_o, 0), 1);
  NUL(FN(plant)(0, tau_i, p, &dx), 0);
  NUL(FN(plant)(&xi, 0, p, &dx), 0);
  NUL(FN(plant)(&xi, tau_i, 0, &dx), 0);
  NUL(FN(plant)(&xi, tau_i, p, 0), 0);
  NUL(FN(leader_dt_max)(0, &lim, 1, 1, &h), 0);
  NUL(FN(leader_dt_max)(&g, 0, 1, 1, &h), 0);
  NUL(FN(leader_dt_max)(&g, &lim, 1, 1, 0), 0);
  NUL(FN(follower_dt_max)(0, &lim, 1, 1, &h), 0);
  NUL(FN(follower_dt_max)(&g, 0, 1, 1, &h), 0);
  NUL(FN(follower_dt_max)(&g, &lim, 1, 1, 0), 0);
#undef NUL
  expect(memcmp(&lead0, &lead, sizeof lead) == 0, "NULL: leader estimates changed", 0, 0);
  expect(memcmp(&foll0, &foll, sizeof foll) == 0, "NULL: follower estimates changed", 0, 0);
}

/* Subnormal states, signals and estimates are valid inputs: status OK and finite torque. */
static void subnormal_one(int which, real *buf, int len, const char *what) {
  int k, i;
  for (k = 0; k < len; ++k) {
    output_t o;
    status_t st;
    reset();
    buf[k] = v_subnormal;
    st = call(which, &o);
    expect(st == ST(OK), what, k, (int)st);
    if (which < 4 || which > 5) {
      for (i = 0; i < NQ; ++i) {
        expect(is_finite_real(o.tau[i]), "subnormal: torque not finite", k, (int)st);
      }
    }
  }
}

static void subnormals(int which) {
  char what[96];
  sprintf(what, "%s subnormal accepted", NAMES[which]);
  if (which % 2 == 0) {
    subnormal_one(which, (real *)&xi, LEN(xi), what);
    subnormal_one(which, r, NQ, what);
    subnormal_one(which, (real *)&lead, LEN(lead), what);
  } else {
    subnormal_one(which, (real *)&xj, LEN(xj), what);
    subnormal_one(which, (real *)&xi, LEN(xi), what);
    subnormal_one(which, tau_i, NQ, what);
    subnormal_one(which, (real *)&foll, LEN(foll), what);
  }
}

static void others(void) {
  state_t dx;
  real h = 0;
  int k;
  reset();
  expect(FN(plant)(&xi, tau_i, p, &dx) == ST(OK), "plant ok", 0, 0);
  {
    real bad[5];
    int b;
    bad[0] = v_nan; bad[1] = -v_nan; bad[2] = v_snan; bad[3] = v_inf; bad[4] = -v_inf;
    for (b = 0; b < 5; ++b) {
      state_t dx0;
      for (k = 0; k < NP + NQ + LEN(xi); ++k) {
        real *slot = k < NP ? &p[k] : k < NP + NQ ? &tau_i[k - NP] : (real *)&xi + (k - NP - NQ);
        reset();
        fill((real *)&dx, LEN(dx), 7.0, 0.0);
        memcpy(&dx0, &dx, sizeof dx);
        *slot = bad[b];
        expect(FN(plant)(&xi, tau_i, p, &dx) == ST(E_NONFINITE), "plant non-finite", k, b);
        expect(memcmp(&dx0, &dx, sizeof dx) == 0, "plant: dx written on error", k, b);
      }
      for (k = 0; k < 2; ++k) {
        real w2 = k == 0 ? bad[b] : 1, dtau2 = k == 1 ? bad[b] : 1;
        reset();
        h = 5;
        expect(FN(leader_dt_max)(&g, &lim, w2, dtau2, &h) == ST(E_NONFINITE) && h == 5,
               "leader_dt_max non-finite", k, b);
        expect(FN(follower_dt_max)(&g, &lim, w2, dtau2, &h) == ST(E_NONFINITE) && h == 5,
               "follower_dt_max non-finite", k, b);
      }
      for (k = 0; k < LEN(g) + LEN(lim); ++k) {
        real *slot = k < LEN(g) ? (real *)&g + k : (real *)&lim + (k - LEN(g));
        reset();
        h = 5;
        *slot = bad[b];
        expect(FN(leader_dt_max)(&g, &lim, 1, 1, &h) == ST(E_NONFINITE) && h == 5,
               "leader_dt_max gains/limits non-finite", k, b);
        reset();
        *slot = bad[b];
        expect(FN(follower_dt_max)(&g, &lim, 1, 1, &h) == ST(E_NONFINITE) && h == 5,
               "follower_dt_max gains/limits non-finite", k, b);
      }
    }
  }
  reset();
  expect(FN(leader_dt_max)(&g, &lim, 100, 1, &h) == ST(OK) && h > 0, "leader_dt_max ok", 0, 0);
  expect(FN(follower_dt_max)(&g, &lim, -1, 1, &h) == ST(E_LIMIT), "dt_max w2 < 0", 0, 0);
  reset();
  xi.q[0] = v_subnormal;
  tau_i[0] = v_subnormal;
  expect(FN(plant)(&xi, tau_i, p, &dx) == ST(OK), "plant subnormal accepted", 0, 0);
}

static void success(void) {
  output_t o;
  leader_t lead0;
  follower_t foll0;
  int k;
  reset();
  memcpy(&lead0, &lead, sizeof lead);
  memcpy(&foll0, &foll, sizeof foll);
  expect(call(0, &o) == ST(OK), "leader_step ok", 0, 0);
  expect(o.dt_max > dt, "leader dt_max > dt", 0, 0);
  for (k = 0; k < NQ; ++k) {
    expect(is_finite_real(o.tau[k]) && fabs((double)o.tau[k]) <= (double)lim.tau_max[k], "tau",
           k, 0);
  }
  expect(memcmp(&lead0, &lead, sizeof lead) != 0, "leader estimates advanced", 0, 0);
  expect(call(1, &o) == ST(OK), "follower_step ok", 0, 0);
  expect(memcmp(&foll0, &foll, sizeof foll) != 0, "follower estimates advanced", 0, 0);
  for (k = 2; k < 8; ++k) {
    reset();
    expect(call(k, &o) == ST(OK), NAMES[k], 0, 0);
  }
}

int main(void) {
  int which, k;
  make_specials();
  HARNESS_CLASS("mask_init");
  mask_inits();
  for (k = 0; k < 2; ++k) {
    structure = k == 0 ? ST(STRUCTURE_FULL) : ST(STRUCTURE_MASKED);
    HARNESS_CLASS("nominal");
    success();
    for (which = 0; which < 8; ++which) {
      HARNESS_CLASS("nonfinite");
      nonfinite(which);
      bad_values(which);
      HARNESS_CLASS("mask");
      bad_masks(which);
      HARNESS_CLASS("mask_precedence");
      mask_precedence(which);
      HARNESS_CLASS("subnormal");
      subnormals(which);
      HARNESS_CLASS("extreme");
      extremes(which);
      if (which < 2) {
        HARNESS_CLASS("precedence");
        precedence(which);
      }
    }
    HARNESS_CLASS("null");
    nulls();
    HARNESS_CLASS("others");
    others();
    if (k == 1) {
      HARNESS_CLASS("nominal");
      masked_entries_kept();
    }
  }
  printf("extreme finite inputs: %d OK (finite), %d refused\n", n_extreme_ok, n_extreme_refused);
  printf("%d checks, %d failures\n", checks, failures);
  return failures;
}
