/* elsync runtime: network right-hand side and integration loop over the generated library.
 *
 * Hand-written C99 (not generated). It calls the generated library <system>.h (the same code
 * that flies): the fused <sys>_leader_control_rates and <sys>_follower_control_rates (torques
 * and rates from one kernel call), their static unchecked twins (fast path, below) and
 * <sys>_plant. Build with -DELS_SYS=<sys> -DELS_SYS_UP=<SYS> -DELS_HEADER='"<sys>.h"'
 * -DELS_SOURCE='"<sys>.c"' -D<SYS>_INTERNAL_UNCHECKED (runtime/build.py).
 *
 * Network: nodes 0..N; node 0 is the reference model, agents 1..N; pred[a] is the predecessor
 * of agent a (0 for a leader). order[] lists the agents so that a predecessor precedes its
 * successors. State vector y (doubles):
 *   y[0 .. 2n)            unhedged reference x_0 = (q_0, qd_0)
 *   y[off[a] ..)          agent a: q (n), qd (n), then the estimate struct as doubles
 *                         (<sys>_leader_t for a leader, <sys>_follower_t for a follower).
 * The blocks are in tree order: each leader's subtree (the leader, then its successors in
 * order[] order) contiguous, the subtrees in the order of their leaders in order[]. off[] comes
 * with the configuration (runtime/simulate.layout is its one home); els_create refuses any
 * other arrangement. The integrators step a group of consecutive subtrees at a time.
 * Per agent, the gain row (els_config.gains, NG doubles) is the library's gains struct then its
 *   limits struct, member by member (layout.json "gains" then "limits", in order; all doubles).
 * Reference signal (ref, 1 + 4n doubles): mode (0: r = kp q_d, 1: r = q_d'' + kv q_d' + kp q_d),
 *   amp[n], omega[n] (rad/s), phase[n] (rad), offset[n]:  q_d = offset + amp sin(omega t + phase).
 * Signals per sample (ELS_SIG(N) doubles): q_d (n), r (n), then per agent 1..N
 *   tau_ad (n), tau_c (n), tau (n), u (n) where u is the plant input tau + sum of the children's
 *   injections K_tau_j dtau_j (eq. 8; only when inject != 0).
 * Fast path: when every gain/limit row passed the library's check_common once (els_create), and
 * y and r are finite at an evaluation, the preconditions of the unchecked fused kernels hold and
 * the checked calls would return OK with the same bits, so rhs uses the unchecked ones (and the
 * unchecked plant, which falls back to the checked one unless its pivots and result pass).
 * Otherwise (a NaN/Inf appeared) it takes the checked public API, which reports the error as
 * before. The integrators test y while they form it (one pass over the state per stage).
 * Integrators: the table of integrators.c (Dormand-Prince 5(4) with error control, classical
 * RK4), selected by index. Configuration: els_config (config.def).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <stddef.h>
#include <stdint.h>
#include "portable_math.h"
#include ELS_HEADER
/* The generated wrapper source, in this translation unit (build.py does not compile it
 * separately): with -D<SYS>_INTERNAL_UNCHECKED it adds the static, never exported
 * <sys>_leader/follower_control_rates_unchecked and makes check_common visible here. */
#include ELS_SOURCE

#define ELS_CAT2(a, b) a##b
#define ELS_CAT(a, b) ELS_CAT2(a, b)
#define SYM(name) ELS_CAT(ELS_SYS, name)
#define MAC(name) ELS_CAT(ELS_SYS_UP, name)

#define NQ MAC(_NQ)
#define NP MAC(_NP)
typedef SYM(_real) real_t;
typedef SYM(_gains_t) gains_t;
typedef SYM(_limits_t) limits_t;
typedef SYM(_state_t) state_t;
typedef SYM(_leader_t) leader_t;
typedef SYM(_output_t) output_t;

/* A leaders-only library (<SYS>_LEADERS_ONLY in its header: the follower law needs cross-agent
 * regressors that have no finite form) has no follower types or entry points: els_create then
 * refuses any agent whose predecessor is not node 0. */
#if MAC(_LEADERS_ONLY)
#define ELS_FOLLOWERS 0
#else
#define ELS_FOLLOWERS 1
typedef SYM(_follower_t) follower_t;
#endif

/* Estimate structure: the mask structs of the generated library (PROTOCOL C mask API), one per
 * role for the whole network, filled by <sys>_*_mask_init at els_create and passed right after
 * lim to every leader/follower entry point. structure: 0 = full, 1 = masked (Remark 7). */
typedef SYM(_leader_mask_t) lmask_t;
#define NL ((int)(sizeof(leader_t) / sizeof(real_t)))
#if ELS_FOLLOWERS
typedef SYM(_follower_mask_t) fmask_t;
#define NF ((int)(sizeof(follower_t) / sizeof(real_t)))
#else
#define NF 0
#endif
#define NG_GAINS ((int)(sizeof(gains_t) / sizeof(real_t)))
#define NG (NG_GAINS + (int)(sizeof(limits_t) / sizeof(real_t)))
#define NSIG_AGENT (4 * NQ)
/* The runtime builds the double library: a gain row is copied into the structs as is. */
typedef char els_real_is_double[sizeof(real_t) == sizeof(double) ? 1 : -1];

/* The network configuration (config.def: the one home of its fields). */
typedef struct {
#define ELS_SCALAR(type, name) type name;
#define ELS_ARRAY(type, name) const type *name;
#include "config.def"
#undef ELS_SCALAR
#undef ELS_ARRAY
} els_config;

/* sizeof(els_config): runtime/native.py checks its ctypes Structure against it. */
size_t els_config_size(void) { return sizeof(els_config); }
int els_integrator_count(void); /* integrators.c */

/* Status codes of this runtime (the generated library's own code is kept in err_status). */
enum {
  ELS_OK = 0,
  ELS_E_ARG = 1,      /* bad argument to els_create / els_run */
  ELS_E_LIB = 2,      /* the generated library returned a non-OK status (err_agent, err_where) */
  ELS_E_STEP = 3,     /* step size underflow (adaptive) */
  ELS_E_MAXSTEPS = 4, /* more than max_steps steps in one els_run call */
  ELS_E_NONFINITE = 5 /* a state became NaN or Inf (fixed step) */
};

typedef struct {
  int N, D, method;
  int *pred, *order, *off, *is_leader;
  gains_t *g;
  limits_t *lim;
  real_t *p;                 /* NP per agent (index a) */
  double ref[1 + 4 * NQ];
  int inject;
  double rtol, atol, h, hmin, hmax;
  long max_steps;
  /* State and stage vectors (D each): ycur (the state the step starts from), ynew (its end),
   * k1 = f(ycur), k7 = f(ynew) (FSAL); an accepted step swaps ycur/ynew and k1/k7. */
  double *ycur, *ynew, *k1, *k7;
  double *work;              /* the four above, one allocation */
  double *scratch;           /* 6 x Lmax: the other stage vectors of one group */
  /* Groups (integrators.c steps them one at a time, every stage of a group before the next:
   * its part of the state stays in cache): consecutive leaders' subtrees, group g covering
   * y[grp_lo[g], grp_hi[g]) (group 0 from node 0 on), its agents listed in
   * grp_seq[grp_start[g] .. grp_start[g + 1]) in tree order (make_groups). Lmax: the longest. */
  int G, Lmax;
  int *grp_start, *grp_seq, *grp_lo, *grp_hi;
  double *sig;               /* signals at the last evaluation */
  double *sig_acc;           /* signals at the last accepted point */
  double *inj;               /* injection sums, NQ per agent */
  double *peaks;             /* per agent: max|tau_ad|, max|tau_c|, max|tau|, max|u|, sat time */
  long n_rhs, n_acc, n_rej;
  int lib_ok;                /* every agent's gains/limits pass check_common */
  lmask_t lmask;
#if ELS_FOLLOWERS
  fmask_t fmask;
#endif
  int have_k1;
  int err_agent, err_status, err_where;
} els_ctx;

void els_destroy(void *vctx) {
  els_ctx *c = (els_ctx *)vctx;
  if (c == 0) {
    return;
  }
  free(c->pred);
  free(c->order);
  free(c->off);
  free(c->is_leader);
  free(c->g);
  free(c->lim);
  free(c->p);
  free(c->work);
  free(c->scratch);
  free(c->sig);
  free(c->sig_acc);
  free(c->inj);
  free(c->peaks);
  free(c->grp_start);
  free(c->grp_seq);
  free(c->grp_lo);
  free(c->grp_hi);
  free(c);
}

/* One agent's gain row (NG doubles) into its gains and limits structs. */
static void unpack_gains(const double *v, gains_t *g, limits_t *lim) {
  memcpy(g, v, sizeof(gains_t));
  memcpy(lim, v + NG_GAINS, sizeof(limits_t));
}

/* Entries of y below which consecutive subtrees share a group: a group's ~10 live stage
 * vectors (8 bytes an entry) then stay within a core's L2 cache, and a small network is one
 * group (one pass per stage over its whole state, as without groups). */
#define ELS_GROUP_MIN 4096

/* The groups of els_ctx from pred[] and order[] (every predecessor before its successors, so
 * each agent's root leader is known when it is reached), and D. Subtrees (each leader's, in the
 * order of their leaders in order[]) are taken in turn into the current group until it reaches
 * ELS_GROUP_MIN entries; group 0 starts with node 0. Returns 0 when order[] is not such an
 * order (an agent twice, or before its predecessor), when off[] is not the tree order of the
 * blocks (els_ctx), or when out of memory. */
static int make_groups(els_ctx *c) {
  int N = c->N, s, S = 0, pos, a, n = 0, at = 2 * NQ, g = 0;
  int *root = (int *)calloc((size_t)N + 1, sizeof(int)); /* agent -> its subtree 1..S */
  int *first = 0, *seq = 0;
  if (root == 0) {
    return 0;
  }
  for (pos = 0; pos < N; ++pos) {
    a = c->order[pos];
    if (root[a] != 0 || (c->pred[a] != 0 && root[c->pred[a]] == 0)) {
      free(root); /* listed twice, or before its predecessor: not an order of the tree */
      return 0;
    }
    root[a] = c->pred[a] == 0 ? ++S : root[c->pred[a]];
  }
  /* the agents by subtree, each in order[] order (a counting sort) */
  first = (int *)calloc((size_t)S + 2, sizeof(int));
  seq = (int *)calloc((size_t)N + 1, sizeof(int));
  c->grp_start = (int *)calloc((size_t)S + 2, sizeof(int));
  c->grp_seq = (int *)calloc((size_t)N + 1, sizeof(int));
  c->grp_lo = (int *)calloc((size_t)S + 1, sizeof(int));
  c->grp_hi = (int *)calloc((size_t)S + 1, sizeof(int));
  if (!first || !seq || !c->grp_start || !c->grp_seq || !c->grp_lo || !c->grp_hi) {
    free(root);
    free(first);
    free(seq);
    return 0;
  }
  for (a = 1; a <= N; ++a) first[root[a] + 1]++;
  for (s = 1; s <= S + 1; ++s) first[s] += first[s - 1];
  for (pos = 0; pos < N; ++pos) {
    a = c->order[pos];
    seq[first[root[a]]++] = a; /* first[s] ends at the start of subtree s + 1 */
  }
  for (s = 1, pos = 0; s <= S; ++s) { /* S >= 1: every agent has a root leader (N >= 1) */
    for (; pos < first[s]; ++pos) { /* subtree s: seq[first[s - 1] .. first[s]) */
      a = seq[pos];
      if (c->off[a] != at) {
        free(root); /* not the tree order of the blocks */
        free(first);
        free(seq);
        return 0;
      }
      c->grp_seq[n++] = a;
      at += 2 * NQ + (c->is_leader[a] ? NL : NF);
    }
    if (at - c->grp_lo[g] >= ELS_GROUP_MIN || s == S) { /* close group g */
      c->grp_hi[g] = at;
      c->grp_start[++g] = n;
      c->grp_lo[g] = at;
    }
  }
  c->G = g - 1; /* groups 0 .. G */
  c->Lmax = 0;
  for (g = 0; g <= c->G; ++g) {
    if (c->grp_hi[g] - c->grp_lo[g] > c->Lmax) c->Lmax = c->grp_hi[g] - c->grp_lo[g];
  }
  c->D = at;
  free(root);
  free(first);
  free(seq);
  return 1;
}

/* Returns a context or NULL (a bad configuration: a null array, sizes that are not the
 * library's, an unknown integrator or structure, a non-positive h0 or max_steps). */
void *els_create(const els_config *cfg) {
  els_ctx *c;
  int a, pos, D, N;
  const int *pred, *order;
  const double *params, *gains;
  if (cfg == 0) {
    return 0;
  }
  N = cfg->n_agents;
  pred = cfg->pred;
  order = cfg->order;
  params = cfg->params;
  gains = cfg->gains;
  if (N < 1 || pred == 0 || order == 0 || cfg->off == 0 || params == 0 || gains == 0 ||
      cfg->ref == 0 ||
      cfg->n_params != NP || cfg->n_gains != NG || cfg->integrator < 0 ||
      cfg->integrator >= els_integrator_count() || !(cfg->h0 > 0) || cfg->max_steps < 1 ||
      cfg->structure < 0 || cfg->structure >= MAC(_N_STRUCTURES)) {
    return 0;
  }
  c = (els_ctx *)calloc(1, sizeof(els_ctx));
  if (c == 0) {
    return 0;
  }
  c->N = N;
  c->pred = (int *)calloc((size_t)N + 1, sizeof(int));
  c->order = (int *)calloc((size_t)N, sizeof(int));
  c->off = (int *)calloc((size_t)N + 1, sizeof(int));
  c->is_leader = (int *)calloc((size_t)N + 1, sizeof(int));
  c->g = (gains_t *)calloc((size_t)N + 1, sizeof(gains_t));
  c->lim = (limits_t *)calloc((size_t)N + 1, sizeof(limits_t));
  c->p = (real_t *)calloc(((size_t)N + 1) * NP, sizeof(real_t));
  c->sig = (double *)calloc(2 * NQ + (size_t)(N + 1) * NSIG_AGENT, sizeof(double));
  c->sig_acc = (double *)calloc(2 * NQ + (size_t)(N + 1) * NSIG_AGENT, sizeof(double));
  c->inj = (double *)calloc(((size_t)N + 1) * NQ, sizeof(double));
  c->peaks = (double *)calloc(((size_t)N + 1) * 5, sizeof(double));
  if (!c->pred || !c->order || !c->off || !c->is_leader || !c->g || !c->lim || !c->p ||
      !c->sig || !c->sig_acc || !c->inj || !c->peaks) {
    els_destroy(c);
    return 0;
  }
  for (a = 1; a <= N; ++a) {
    if (pred[a] < 0 || pred[a] > N || pred[a] == a || (!ELS_FOLLOWERS && pred[a] != 0)) {
      els_destroy(c);
      return 0;
    }
    c->pred[a] = pred[a];
    c->is_leader[a] = pred[a] == 0;
    c->off[a] = cfg->off[a]; /* checked by make_groups */
    memcpy(&c->p[(size_t)a * NP], &params[(size_t)a * NP], NP * sizeof(real_t));
    unpack_gains(&gains[(size_t)a * NG], &c->g[a], &c->lim[a]);
  }
  {
    SYM(_structure_t) s = (SYM(_structure_t))cfg->structure;
    if (SYM(_leader_mask_init)(s, &c->lmask) != MAC(_OK)
#if ELS_FOLLOWERS
        || SYM(_follower_mask_init)(s, &c->fmask) != MAC(_OK)
#endif
    ) {
      els_destroy(c);
      return 0;
    }
  }
  c->lib_ok = 1;
  for (a = 1; a <= N; ++a) {
    c->lib_ok = c->lib_ok && check_common(&c->g[a], &c->lim[a]) == MAC(_OK);
  }
  for (pos = 0; pos < N; ++pos) {
    c->order[pos] = order[pos];
    if (order[pos] < 1 || order[pos] > N) {
      els_destroy(c);
      return 0;
    }
  }
  if (!make_groups(c)) {
    els_destroy(c);
    return 0;
  }
  D = c->D;
  c->work = (double *)calloc(4 * (size_t)D, sizeof(double));
  c->scratch = (double *)calloc(6 * (size_t)c->Lmax, sizeof(double));
  if (c->work == 0 || c->scratch == 0) {
    els_destroy(c);
    return 0;
  }
  c->ycur = c->work;
  c->ynew = c->work + (size_t)D;
  c->k1 = c->work + 2 * (size_t)D;
  c->k7 = c->work + 3 * (size_t)D;
  memcpy(c->ref, cfg->ref, sizeof(c->ref));
  c->inject = cfg->inject;
  c->method = cfg->integrator;
  c->rtol = cfg->rtol;
  c->atol = cfg->atol;
  c->h = cfg->h0;
  c->hmin = cfg->hmin;
  c->hmax = cfg->hmax > 0 ? cfg->hmax : 1e300;
  c->max_steps = cfg->max_steps;
  return c;
}

/* checked != 0: always take the checked public API (the fast path off; tests compare the two). */
void els_set_checked(void *vctx, int checked) {
  els_ctx *c = (els_ctx *)vctx;
  int a;
  c->lib_ok = !checked;
  for (a = 1; a <= c->N && c->lib_ok; ++a) {
    c->lib_ok = check_common(&c->g[a], &c->lim[a]) == MAC(_OK);
  }
}

int els_state_size(const void *vctx) { return ((const els_ctx *)vctx)->D; }
int els_signal_size(const void *vctx) { return 2 * NQ + ((const els_ctx *)vctx)->N * NSIG_AGENT; }

void els_stats(const void *vctx, long *stats, int *err) {
  const els_ctx *c = (const els_ctx *)vctx;
  stats[0] = c->n_rhs;
  stats[1] = c->n_acc;
  stats[2] = c->n_rej;
  err[0] = c->err_agent;
  err[1] = c->err_status;
  err[2] = c->err_where;
}

/* peaks: 5 per agent for agents 1..N (N x 5, row-major), see els_ctx. */
void els_peaks(const void *vctx, double *peaks) {
  const els_ctx *c = (const els_ctx *)vctx;
  memcpy(peaks, c->peaks + 5, (size_t)c->N * 5 * sizeof(double));
}

double els_step_size(const void *vctx) { return ((const els_ctx *)vctx)->h; }

static void reference(const els_ctx *c, double t, double kp, double kv, double *qd_out,
                      double *r) {
  int i;
  for (i = 0; i < NQ; ++i) {
    double amp = c->ref[1 + i], w = c->ref[1 + NQ + i], ph = c->ref[1 + 2 * NQ + i];
    double s, co;
    els_sincos(w * t + ph, &s, &co);
    double q = c->ref[1 + 3 * NQ + i] + amp * s;
    qd_out[i] = q;
    r[i] = kp * q;
    if (c->ref[0] != 0) {
      r[i] += -amp * w * w * s + kv * amp * w * co;
    }
  }
}

static void load_state(const double *y, state_t *x) {
  int i;
  for (i = 0; i < NQ; ++i) {
    x->q[i] = y[i];
    x->qd[i] = y[NQ + i];
  }
}

#define FAIL(where, status)   \
  do {                         \
    c->err_agent = a;          \
    c->err_status = (int)(status); \
    c->err_where = (where);    \
    return ELS_E_LIB;          \
  } while (0)

/* Bit 63 set when v is NaN or +-Inf (its 11 exponent bits all set, IEEE 754 binary64): the
 * masked exponent plus one exponent unit carries into bit 63 exactly then. An integer test, so a
 * loop that ORs it over a vector is branch-free and vectorized (three operations per entry; a
 * floating-point sum cannot be reordered without -ffast-math: it was a serial chain over the
 * whole state, a fifth of the run time). integrators.c fuses it into the loops that form each
 * stage; test the OR with NONFINITE_ANY. */
static uint64_t nonfinite_bit(double v) {
  const uint64_t EXP = UINT64_C(0x7ff0000000000000), UNIT = UINT64_C(0x0010000000000000);
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  return (u & EXP) + UNIT;
}
#define NONFINITE_ANY(bits) (((bits) >> 63) != 0)

/* 1 when every entry is finite. */
static int finite_all(const double *p, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i) {
    bad |= nonfinite_bit(p[i]);
  }
  return !NONFINITE_ANY(bad);
}

/* Node 0, the reference model: its rates into dy[0 .. 2n) and q_d, r into the signals. */
static void node0_rhs(els_ctx *c, const double *y, double *dy, const double *qdes,
                      const real_t *r) {
  int i;
  double *sig = c->sig;
  const gains_t *g0 = &c->g[c->order[0]];
  for (i = 0; i < NQ; ++i) {
    sig[i] = qdes[i];
    sig[NQ + i] = r[i];
    dy[i] = y[NQ + i];
    dy[NQ + i] = -g0->k_p * y[i] - g0->k_v * y[NQ + i] + r[i];
  }
}

/* The agents seq[0 .. m) (every predecessor before its successors; a follower's predecessor
 * and children in the same list, as in a group or the whole order[]): their rates into dy, their
 * signals into c->sig, at reference r. y and dy hold the state from index base on (agent a's
 * block at y + off[a] - base: a group's stage vectors are its own, integrators.c). fast: the
 * unchecked kernels' preconditions hold (y and r finite, lib_ok). Returns ELS_OK or ELS_E_LIB
 * (err_* say which agent and call). */
static int agents_rhs(els_ctx *c, const int *seq, int m, const real_t *r, const double *y,
                      double *dy, int base, int fast) {
  int pos, a, i;
  double *sig = c->sig;
  if (c->inject) {
    for (pos = 0; pos < m; ++pos) {
      memset(c->inj + (size_t)seq[pos] * NQ, 0, NQ * sizeof(double));
    }
  }
  for (pos = 0; pos < m; ++pos) {
    /* an agent's block starts with q then qd: the library's state_t, read in place */
    const double *ya;
    double *dya;
    const state_t *x;
    output_t o;
    int st;
    double *sa;
    a = seq[pos];
    ya = y + (c->off[a] - base); /* agent a's block and its rates */
    dya = dy + (c->off[a] - base);
    sa = sig + 2 * NQ + (size_t)(a - 1) * NSIG_AGENT;
    x = (const state_t *)ya;
    if (c->is_leader[a]) {
      leader_t est, rates;
      if (fast) {
        SYM(_leader_control_rates_unchecked)(x, r, &c->g[a], &c->lim[a], &c->lmask,
                                             (const leader_t *)(ya + 2 * NQ), &o,
                                             (leader_t *)(dya + 2 * NQ));
      } else {
        memcpy(&est, ya + 2 * NQ, sizeof est);
        st = SYM(_leader_control_rates)(x, r, &c->g[a], &c->lim[a], &c->lmask, &est, &o,
                                        &rates);
        if (st != 0) FAIL(1, st);
        memcpy(dya + 2 * NQ, &rates, sizeof rates);
      }
    } else {
#if ELS_FOLLOWERS
      follower_t est, rates;
      int ip = c->pred[a];
      const state_t *xi = (const state_t *)(y + (c->off[ip] - base));
      /* the predecessor's applied torque, written by its evaluation (order[]: earlier) */
      const real_t *tau_i = sig + 2 * NQ + (size_t)(ip - 1) * NSIG_AGENT + 2 * NQ;
      if (fast) {
        SYM(_follower_control_rates_unchecked)(x, xi, tau_i, &c->g[a], &c->lim[a], &c->fmask,
                                               (const follower_t *)(ya + 2 * NQ), &o,
                                               (follower_t *)(dya + 2 * NQ));
      } else {
        memcpy(&est, ya + 2 * NQ, sizeof est);
        st = SYM(_follower_control_rates)(x, xi, tau_i, &c->g[a], &c->lim[a], &c->fmask, &est,
                                          &o, &rates);
        if (st != 0) FAIL(3, st);
        memcpy(dya + 2 * NQ, &rates, sizeof rates);
      }
      if (c->inject) {
        for (i = 0; i < NQ; ++i) {
          c->inj[(size_t)ip * NQ + i] += o.inject[i];
        }
      }
#else
      return ELS_E_ARG; /* unreachable: els_create refuses followers */
#endif
    }
    for (i = 0; i < NQ; ++i) {
      sa[i] = o.tau_ad[i];
      sa[NQ + i] = o.tau_c[i];
      sa[2 * NQ + i] = o.tau[i];
    }
  }
  for (pos = 0; pos < m; ++pos) {
    const state_t *x;
    state_t *dx; /* dq, dqd in place: the same layout */
    int st;
    double *sa;
    real_t *u;
    a = seq[pos];
    x = (const state_t *)(y + (c->off[a] - base));
    dx = (state_t *)(dy + (c->off[a] - base));
    sa = sig + 2 * NQ + (size_t)(a - 1) * NSIG_AGENT;
    u = sa + 3 * NQ;
    for (i = 0; i < NQ; ++i) {
      u[i] = sa[2 * NQ + i] + c->inj[(size_t)a * NQ + i]; /* inj stays 0 without injection */
    }
    /* fast path: the unchecked plant; a failed pivot or result test (or the checked path)
     * takes the checked plant, which reports the error as before */
    if (!fast || !SYM(_plant_unchecked)(x, u, &c->p[(size_t)a * NP], dx)) {
      st = SYM(_plant)(x, u, &c->p[(size_t)a * NP], dx);
      if (st != 0) FAIL(5, st);
    }
  }
  return ELS_OK;
}

/* dy = f(t, y) of the whole network; signals into c->sig. y_finite: the caller found every
 * entry of y finite; with lib_ok and a finite r, the unchecked kernels' preconditions hold.
 * Returns ELS_OK or ELS_E_LIB. (integrators.c evaluates group by group, the same arithmetic.) */
static int rhs(els_ctx *c, double t, const double *y, double *dy, int y_finite) {
  real_t r[NQ];
  double qdes[NQ];
  const gains_t *g0 = &c->g[c->order[0]];
  c->n_rhs++;
  reference(c, t, g0->k_p, g0->k_v, qdes, r);
  node0_rhs(c, y, dy, qdes, r);
  return agents_rhs(c, c->order, c->N, r, y, dy, 0,
                    c->lib_ok && y_finite && finite_all(r, NQ));
}

#undef FAIL

/* Evaluate f(t, y) once: dy (D) and signals (els_signal_size) at (t, y). */
int els_eval(void *vctx, double t, const double *y, double *dy, double *sig) {
  els_ctx *c = (els_ctx *)vctx;
  int st = rhs(c, t, y, dy, finite_all(y, c->D));
  if (st == ELS_OK && sig != 0) {
    memcpy(sig, c->sig, (size_t)els_signal_size(c) * sizeof(double));
  }
  return st;
}

/* The flight loop's host half (issue 22): the reference signal at t (qdes, r: NQ each, for the
 * controllers sampled at t) and the network between two samples. els_hold advances, over
 * [t, t + dt] with `substeps` classical RK4 steps, node 0's reference model and every agent's
 * plant with its input u (N x NQ, agent a at (a - 1) NQ: its torque plus injections) held; the
 * estimate parts of y are the controllers' and are not touched. Returns an ELS_* status. */
void els_reference(void *vctx, double t, double *qdes, double *r) {
  els_ctx *c = (els_ctx *)vctx;
  const gains_t *g0 = &c->g[c->order[0]];
  real_t rr[NQ];
  int i;
  reference(c, t, g0->k_p, g0->k_v, qdes, rr);
  for (i = 0; i < NQ; ++i) {
    r[i] = rr[i];
  }
}

static int hold_rate(els_ctx *c, int a, double t, const double *x, const double *u, double *dx) {
  int i;
  if (a == 0) {
    const gains_t *g0 = &c->g[c->order[0]];
    double qdes[NQ];
    real_t r[NQ];
    reference(c, t, g0->k_p, g0->k_v, qdes, r);
    for (i = 0; i < NQ; ++i) {
      dx[i] = x[NQ + i];
      dx[NQ + i] = -g0->k_p * x[i] - g0->k_v * x[NQ + i] + r[i];
    }
    return ELS_OK;
  } else {
    state_t xs, d;
    real_t uu[NQ];
    int st;
    load_state(x, &xs);
    for (i = 0; i < NQ; ++i) {
      uu[i] = u[i];
    }
    st = SYM(_plant)(&xs, uu, &c->p[(size_t)a * NP], &d);
    if (st != 0) {  /* reported like rhs's plant failures: agent, status, where = plant */
      c->err_agent = a;
      c->err_status = st;
      c->err_where = 5;
      return ELS_E_LIB;
    }
    for (i = 0; i < NQ; ++i) {
      dx[i] = d.q[i];
      dx[NQ + i] = d.qd[i];
    }
    return ELS_OK;
  }
}

int els_hold(void *vctx, double t, double dt, int substeps, double *y, const double *u) {
  els_ctx *c = (els_ctx *)vctx;
  int a, s, i, j;
  double h;
  if (c == 0 || y == 0 || u == 0 || substeps < 1 || !(dt > 0)) {
    return ELS_E_ARG;
  }
  h = dt / substeps;
  for (a = 0; a <= c->N; ++a) {
    double *x = a == 0 ? y : y + c->off[a];
    const double *ua = a == 0 ? u : u + (size_t)(a - 1) * NQ;
    for (s = 0; s < substeps; ++s) {
      double k[4][2 * NQ], tmp[2 * NQ];
      double ts = t + s * h;
      static const double cs[4] = {0.0, 0.5, 0.5, 1.0};
      for (j = 0; j < 4; ++j) {
        for (i = 0; i < 2 * NQ; ++i) {
          tmp[i] = j == 0 ? x[i] : x[i] + cs[j] * h * k[j - 1][i];
        }
        if (hold_rate(c, a, ts + cs[j] * h, tmp, ua, k[j]) != ELS_OK) {
          return ELS_E_LIB;
        }
      }
      for (i = 0; i < 2 * NQ; ++i) {
        x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
      }
      if (!finite_all(x, 2 * NQ)) {
        return ELS_E_NONFINITE;
      }
    }
  }
  return ELS_OK;
}

static double fmax3(double a, double b) { return a > b ? a : b; }

/* Update peaks from the signals at an accepted point reached with step h. */
static void accept_point(els_ctx *c, double h) {
  int a, i;
  memcpy(c->sig_acc, c->sig, (size_t)els_signal_size(c) * sizeof(double));
  for (a = 1; a <= c->N; ++a) {
    const double *sa = c->sig + 2 * NQ + (size_t)(a - 1) * NSIG_AGENT;
    double *pk = c->peaks + (size_t)a * 5;
    int sat = 0;
    for (i = 0; i < NQ; ++i) {
      pk[0] = fmax3(pk[0], fabs(sa[i]));
      pk[1] = fmax3(pk[1], fabs(sa[NQ + i]));
      pk[2] = fmax3(pk[2], fabs(sa[2 * NQ + i]));
      pk[3] = fmax3(pk[3], fabs(sa[3 * NQ + i]));
      sat = sat || fabs(sa[NQ + i]) > c->lim[a].tau_max[i];
    }
    if (sat) {
      pk[4] += h;
    }
  }
}

#include "integrators.c"

/* Integrate from *t to the last sample time t_s[ns-1], writing y and the signals at every sample
 * time t_s[k] (increasing, > *t) into y_out (ns x D) and sig_out (ns x els_signal_size).
 * y (D) and *t are advanced in place. Returns an ELS_* status. */
int els_run(void *vctx, double *y, double *t, int ns, const double *t_s, double *y_out,
            double *sig_out) {
  els_ctx *c = (els_ctx *)vctx;
  int D, S, k = 0, st = ELS_OK;
  long steps = 0;
  if (c == 0 || y == 0 || t == 0 || t_s == 0 || y_out == 0 || sig_out == 0 || ns < 1) {
    return ELS_E_ARG;
  }
  D = c->D;
  S = els_signal_size(c);
  memcpy(c->ycur, y, (size_t)D * sizeof(double)); /* the integrator's own copy (swapped) */
  if (!c->have_k1) {
    st = rhs(c, *t, c->ycur, c->k1, finite_all(c->ycur, D));
    if (st != ELS_OK) return st;
    accept_point(c, 0.0);
    c->have_k1 = 1;
  }
  while (k < ns) {
    double target = t_s[k];
    double h = c->h, err, *swap;
    int clipped = 0;
    if (!(target > *t)) {
      memcpy(y_out + (size_t)k * D, c->ycur, (size_t)D * sizeof(double));
      memcpy(sig_out + (size_t)k * S, c->sig_acc, (size_t)S * sizeof(double));
      ++k;
      continue;
    }
    if (++steps > c->max_steps) {
      st = ELS_E_MAXSTEPS;
      break;
    }
    if (h > c->hmax) h = c->hmax;
    if (*t + h >= target || target - (*t + h) < 1e-12 * fabs(target)) {
      h = target - *t;
      clipped = 1;
    }
    st = ELS_INTEGRATORS[c->method].step(c, *t, c->ycur, h, &err);
    if (st != ELS_OK) break;
    if (!ELS_INTEGRATORS[c->method].adaptive) {
      c->n_acc++;
    } else {
      double fac;
      if (err > 1.0) {
        c->n_rej++;
        fac = isfinite(err) ? 0.9 * els_pow_m1_5(err) : 0.1;
        if (fac < 0.1) fac = 0.1;
        c->h = h * fac;
        if (!(c->h > c->hmin) || c->h < 1e-14 * fabs(*t)) {
          st = ELS_E_STEP;
          break;
        }
        continue;
      }
      c->n_acc++;
      fac = err > 0 ? 0.9 * els_pow_m1_5(err) : 5.0;
      if (fac > 5.0) fac = 5.0;
      if (fac < 0.2) fac = 0.2;
      /* a step shortened to hit a sample does not shrink the proposal */
      if (!clipped || h * fac > c->h) c->h = h * fac;
    }
    if (ELS_INTEGRATORS[c->method].accepted != 0) ELS_INTEGRATORS[c->method].accepted(c);
    swap = c->ycur; /* the step's end becomes its start: no copy of the state */
    c->ycur = c->ynew;
    c->ynew = swap;
    *t = clipped ? target : *t + h;
    accept_point(c, h);
  }
  memcpy(y, c->ycur, (size_t)D * sizeof(double));
  return st;
}
