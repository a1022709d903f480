/* The runtime's integrators: one step function each and the table els_run dispatches through.
 *
 * #included by elsnet.c after the context and the right-hand side (single translation unit).
 * The table below is the one home of the integrator set: elsnet.c builds ELS_INTEGRATORS from
 * it, runtime/integrators.py reads the same lines (name, adaptive) for scenario validation and
 * the codes, and a test compares both with the compiled library (els_integrator_*).
 *
 * Adding an integrator: write its step function here (signature of els_step_fn) and add its
 * line to ELS_INTEGRATOR_TABLE, at the end (codes are positions); plus its test.
 *   ELS_INTEGRATOR(name, adaptive, step function, after-accept hook or 0)
 * An adaptive step returns its scaled error norm in *err (> 1: rejected; the controller in
 * els_run sets the next step); a fixed-step one sets *err = 0 and its step is always taken.
 */
#define ELS_INTEGRATOR_TABLE                       \
  ELS_INTEGRATOR(dopri5, 1, dopri_step, dopri_fsal) \
  ELS_INTEGRATOR(rk4, 0, rk4_step, 0)

typedef int (*els_step_fn)(els_ctx *c, double t, const double *y, double h, double *err);
typedef void (*els_accept_fn)(els_ctx *c);
typedef struct {
  const char *name;
  int adaptive;
  els_step_fn step;
  els_accept_fn accepted; /* after an accepted step (e.g. FSAL), or 0 */
} els_integrator_t;

/* Dormand-Prince 5(4) coefficients. */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192, B5 = -2187.0 / 6784,
                    B6 = 11.0 / 84;
static const double E1 = 71.0 / 57600, E3 = -71.0 / 16695, E4 = 71.0 / 1920,
                    E5 = -17253.0 / 339200, E6 = 22.0 / 525, E7 = -1.0 / 40;

/* Both integrators step the network group by group (els_ctx: consecutive leaders' subtrees, a
 * contiguous range of y; a small network is one group): every stage of a group before the next
 * group, with the group's intermediate stage vectors in a small scratch of its own, so that per
 * step the state streams through memory once (y and k1 read, ynew and k7 written) instead of
 * once per stage (groups do not depend on each other within a step: a leader reads the
 * reference signal r, not node 0's state). The arithmetic of every entry is the one of a
 * whole-network stage (same expressions, same order), and the error norm is summed in index
 * order (the groups are consecutive ranges), so the grouping changes no bit. The reference
 * signal at the stage times is computed once per step for all groups. Each stage's input is
 * formed in one pass that ORs its entries' non-finite bits (the fast-path gate of agents_rhs).
 * An accepted step swaps pointers (els_run): no copy of the state. */

/* The stage sums over one group (n entries), each returning the OR of its entries'
 * nonfinite_bit (NONFINITE_ANY tests it). Separate functions so that restrict on their
 * parameters tells the compiler the buffers are distinct (no run-time alias checks around each
 * short loop). */
static uint64_t dp_s2(double *restrict yt, const double *restrict y, const double *restrict k1,
                      double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i) bad |= nonfinite_bit(yt[i] = y[i] + h * A21 * k1[i]);
  return bad;
}
static uint64_t dp_s3(double *restrict yt, const double *restrict y, const double *restrict k1,
                      const double *restrict k2, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i) bad |= nonfinite_bit(yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]));
  return bad;
}
static uint64_t dp_s4(double *restrict yt, const double *restrict y, const double *restrict k1,
                      const double *restrict k2, const double *restrict k3, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i)
    bad |= nonfinite_bit(yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]));
  return bad;
}
static uint64_t dp_s5(double *restrict yt, const double *restrict y, const double *restrict k1,
                      const double *restrict k2, const double *restrict k3,
                      const double *restrict k4, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i)
    bad |= nonfinite_bit(yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] +
                                             A54 * k4[i]));
  return bad;
}
static uint64_t dp_s6(double *restrict yt, const double *restrict y, const double *restrict k1,
                      const double *restrict k2, const double *restrict k3,
                      const double *restrict k4, const double *restrict k5, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i)
    bad |= nonfinite_bit(yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] +
                                             A64 * k4[i] + A65 * k5[i]));
  return bad;
}
static uint64_t dp_s7(double *restrict yn, const double *restrict y, const double *restrict k1,
                      const double *restrict k3, const double *restrict k4,
                      const double *restrict k5, const double *restrict k6, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i)
    bad |= nonfinite_bit(yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] +
                                             B5 * k5[i] + B6 * k6[i]));
  return bad;
}
/* err + the squared scaled error of the group's entries, in index order. */
static double dp_err(double err, const double *restrict y, const double *restrict yn,
                     const double *restrict k1, const double *restrict k3,
                     const double *restrict k4, const double *restrict k5,
                     const double *restrict k6, const double *restrict k7, double h,
                     double atol, double rtol, int n) {
  int i;
  for (i = 0; i < n; ++i) {
    double e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
    double sc = atol + rtol * fmax3(fabs(y[i]), fabs(yn[i]));
    double q = e / sc;
    err += q * q;
  }
  return err;
}
static uint64_t rk_s(double *restrict yt, const double *restrict y, const double *restrict k,
                     double a, int n) { /* yt = y + a k, a = 0.5 h or h as the caller forms it */
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i) bad |= nonfinite_bit(yt[i] = y[i] + a * k[i]);
  return bad;
}
static uint64_t rk_new(double *restrict yn, const double *restrict y, const double *restrict k1,
                       const double *restrict k2, const double *restrict k3,
                       const double *restrict k4, double h, int n) {
  uint64_t bad = 0;
  int i;
  for (i = 0; i < n; ++i)
    bad |= nonfinite_bit(yn[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
  return bad;
}

/* Reference signal at the stage times ts[s] (a time equal to the previous one, as DOPRI5's
 * last two and RK4's pairs are, reuses its values); rfin[s]: r finite there. */
static void stage_refs(els_ctx *c, int ns, const double *ts, double (*qdes)[NQ],
                       real_t (*r)[NQ], int *rfin) {
  const gains_t *g0 = &c->g[c->order[0]];
  int s;
  for (s = 0; s < ns; ++s) {
    if (s > 0 && ts[s] == ts[s - 1]) {
      memcpy(qdes[s], qdes[s - 1], sizeof qdes[s]);
      memcpy(r[s], r[s - 1], sizeof r[s]);
      rfin[s] = rfin[s - 1];
      continue;
    }
    reference(c, ts[s], g0->k_p, g0->k_v, qdes[s], r[s]);
    rfin[s] = finite_all(r[s], NQ);
  }
}

/* Group g's rates at its stage input yv into kout; both hold the group's range only (index
 * grp_lo[g] at [0]). Group 0 begins with node 0. */
static int group_rhs(els_ctx *c, int g, const double *yv, double *kout, const double *qdes,
                     const real_t *r, int fast) {
  if (g == 0) {
    node0_rhs(c, yv, kout, qdes, r);
  }
  return agents_rhs(c, c->grp_seq + c->grp_start[g], c->grp_start[g + 1] - c->grp_start[g], r,
                    yv, kout, c->grp_lo[g], fast);
}

#define STAGE(j, yv, kout) \
  (group_rhs(c, g, (yv), (kout), qdes[j], r[j], c->lib_ok && !NONFINITE_ANY(bad) && rfin[j]))

/* One DOPRI5 attempt from (t, y) with step h; k1 holds f(t, y). Writes ynew, k7 = f(ynew),
 * the scaled RMS error in *err (+inf when a stage failed); always ELS_OK. */
static int dopri_step(els_ctx *c, double t, const double *y0, double h, double *errp) {
  int D = c->D, g, s = 0, stages = 0, L = c->Lmax;
  double err = 0, ts[6], qdes[6][NQ];
  real_t r[6][NQ];
  int rfin[6];
  uint64_t bad;
  ts[0] = t + C2 * h;
  ts[1] = t + C3 * h;
  ts[2] = t + C4 * h;
  ts[3] = t + C5 * h;
  ts[4] = t + h;
  ts[5] = t + h;
  stage_refs(c, 6, ts, qdes, r, rfin);
  for (g = 0; g <= c->G && s == 0; ++g) {
    const int lo = c->grp_lo[g], n = c->grp_hi[g] - lo;
    const double *y = y0 + lo, *k1 = c->k1 + lo;
    double *k2 = c->scratch, *k3 = k2 + L, *k4 = k3 + L, *k5 = k4 + L, *k6 = k5 + L,
           *yt = k6 + L, *k7 = c->k7 + lo, *yn = c->ynew + lo;
    int done = 0;
    bad = dp_s2(yt, y, k1, h, n);
    s = STAGE(0, yt, k2);
    done += s == 0;
    if (s == 0) {
      bad = dp_s3(yt, y, k1, k2, h, n);
      s = STAGE(1, yt, k3);
      done += s == 0;
    }
    if (s == 0) {
      bad = dp_s4(yt, y, k1, k2, k3, h, n);
      s = STAGE(2, yt, k4);
      done += s == 0;
    }
    if (s == 0) {
      bad = dp_s5(yt, y, k1, k2, k3, k4, h, n);
      s = STAGE(3, yt, k5);
      done += s == 0;
    }
    if (s == 0) {
      bad = dp_s6(yt, y, k1, k2, k3, k4, k5, h, n);
      s = STAGE(4, yt, k6);
      done += s == 0;
    }
    if (s == 0) {
      bad = dp_s7(yn, y, k1, k3, k4, k5, k6, h, n);
      s = STAGE(5, yn, k7);
      done += s == 0;
    }
    if (s == 0) { /* the running sum continues in index order across groups */
      err = dp_err(err, y, yn, k1, k3, k4, k5, k6, k7, h, c->atol, c->rtol, n);
    }
    /* evaluations of the network: a stage counts once however many groups it has */
    if (done + (s != 0) > stages) stages = done + (s != 0);
  }
  c->n_rhs += stages;
  if (s != 0) {
    *errp = HUGE_VAL;
    return ELS_OK;
  }
  err = sqrt(err / D);
  *errp = isfinite(err) ? err : HUGE_VAL;
  return ELS_OK;
}

/* First same as last: f(ynew) of the accepted step is the next step's k1 (a pointer swap). */
static void dopri_fsal(els_ctx *c) {
  double *k = c->k1;
  c->k1 = c->k7;
  c->k7 = k;
}

/* One RK4 step from (t, y) with step h; k1 holds f(t, y). Writes ynew and k1 = f(ynew). */
static int rk4_step(els_ctx *c, double t, const double *y0, double h, double *err) {
  int g, s = 0, stages = 0, L = c->Lmax;
  double ts[4], qdes[4][NQ];
  real_t r[4][NQ];
  int rfin[4];
  uint64_t bad;
  *err = 0.0;
  ts[0] = t + 0.5 * h;
  ts[1] = t + 0.5 * h;
  ts[2] = t + h;
  ts[3] = t + h;
  stage_refs(c, 4, ts, qdes, r, rfin);
  for (g = 0; g <= c->G && s == 0; ++g) {
    const int lo = c->grp_lo[g], n = c->grp_hi[g] - lo;
    const double *y = y0 + lo;
    double *k1 = c->k1 + lo, *k2 = c->scratch, *k3 = k2 + L, *k4 = k3 + L, *yt = k4 + L,
           *yn = c->ynew + lo;
    int done = 0;
    bad = rk_s(yt, y, k1, 0.5 * h, n);
    s = STAGE(0, yt, k2);
    done += s == 0;
    if (s == 0) {
      bad = rk_s(yt, y, k2, 0.5 * h, n);
      s = STAGE(1, yt, k3);
      done += s == 0;
    }
    if (s == 0) {
      bad = rk_s(yt, y, k3, h, n);
      s = STAGE(2, yt, k4);
      done += s == 0;
    }
    if (s == 0) {
      bad = rk_new(yn, y, k1, k2, k3, k4, h, n);
      if (NONFINITE_ANY(bad)) {
        s = ELS_E_NONFINITE;
      } else {
        s = STAGE(3, yn, k1); /* k1 of this group is read above, then replaced */
        done += s == 0;
      }
    }
    if (done + (s == ELS_E_LIB) > stages) stages = done + (s == ELS_E_LIB);
  }
  c->n_rhs += stages;
  return s;
}
#undef STAGE

#define ELS_INTEGRATOR(name, adaptive, step, accepted) {#name, adaptive, step, accepted},
static const els_integrator_t ELS_INTEGRATORS[] = {ELS_INTEGRATOR_TABLE};
#undef ELS_INTEGRATOR
#define ELS_N_INTEGRATORS ((int)(sizeof(ELS_INTEGRATORS) / sizeof(ELS_INTEGRATORS[0])))

/* The table as the library was built (runtime/integrators.py checks it against its own reading
 * of ELS_INTEGRATOR_TABLE). */
int els_integrator_count(void) { return ELS_N_INTEGRATORS; }
const char *els_integrator_name(int i) {
  return i >= 0 && i < ELS_N_INTEGRATORS ? ELS_INTEGRATORS[i].name : 0;
}
int els_integrator_adaptive(int i) {
  return i >= 0 && i < ELS_N_INTEGRATORS ? ELS_INTEGRATORS[i].adaptive : -1;
}
