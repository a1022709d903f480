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

/* Each stage's input is formed in one pass that also ORs its entries' non-finite bits (the
 * fast-path gate of rhs: no second pass over the state). FIN(v) ORs v's bit into `bad`. */
#define FIN(v) (bad |= nonfinite_bit(v))
#define STAGE_RHS(tt, yv, kout) rhs(c, (tt), (yv), (kout), c->lib_ok && bad == 0)

/* One DOPRI5 attempt from (t, y) with step h; k[0] holds f(t, y). Writes ynew, k[6] = f(ynew),
 * the scaled RMS error in *err (+inf when a stage failed); always ELS_OK. */
static int dopri_step(els_ctx *c, double t, const double *y, double h, double *errp) {
  int D = c->D, i, s;
  double *k1 = c->k, *k2 = c->k + D, *k3 = c->k + 2 * D, *k4 = c->k + 3 * D,
         *k5 = c->k + 4 * D, *k6 = c->k + 5 * D, *k7 = c->k + 6 * D, *yt = c->ytmp;
  double err = 0;
  uint64_t bad = 0;
  for (i = 0; i < D; ++i) FIN(yt[i] = y[i] + h * A21 * k1[i]);
  s = STAGE_RHS(t + C2 * h, yt, k2);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i) FIN(yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]));
  if (s == 0) s = STAGE_RHS(t + C3 * h, yt, k3);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i)
    FIN(yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]));
  if (s == 0) s = STAGE_RHS(t + C4 * h, yt, k4);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i)
    FIN(yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]));
  if (s == 0) s = STAGE_RHS(t + C5 * h, yt, k5);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i)
    FIN(yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] +
                            A65 * k5[i]));
  if (s == 0) s = STAGE_RHS(t + h, yt, k6);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i)
    FIN(c->ynew[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] +
                                 B6 * k6[i]));
  if (s == 0) s = STAGE_RHS(t + h, c->ynew, k7);
  if (s != 0) {
    *errp = HUGE_VAL;
    return ELS_OK;
  }
  for (i = 0; i < D; ++i) {
    double e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
    double sc = c->atol + c->rtol * fmax3(fabs(y[i]), fabs(c->ynew[i]));
    double q = e / sc;
    err += q * q;
  }
  err = sqrt(err / D);
  *errp = isfinite(err) ? err : HUGE_VAL;
  return ELS_OK;
}

/* First same as last: f(ynew) of the accepted step is the next step's k[0]. */
static void dopri_fsal(els_ctx *c) {
  memcpy(c->k, c->k + 6 * (size_t)c->D, (size_t)c->D * sizeof(double));
}

/* One RK4 step from (t, y) with step h; k[0] holds f(t, y). Writes ynew and k[0] = f(ynew). */
static int rk4_step(els_ctx *c, double t, const double *y, double h, double *err) {
  int D = c->D, i, s;
  double *k1 = c->k, *k2 = c->k + D, *k3 = c->k + 2 * D, *k4 = c->k + 3 * D, *yt = c->ytmp;
  uint64_t bad = 0;
  *err = 0.0;
  for (i = 0; i < D; ++i) FIN(yt[i] = y[i] + 0.5 * h * k1[i]);
  s = STAGE_RHS(t + 0.5 * h, yt, k2);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i) FIN(yt[i] = y[i] + 0.5 * h * k2[i]);
  if (s == 0) s = STAGE_RHS(t + 0.5 * h, yt, k3);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i) FIN(yt[i] = y[i] + h * k3[i]);
  if (s == 0) s = STAGE_RHS(t + h, yt, k4);
  bad = 0;
  for (i = 0; s == 0 && i < D; ++i)
    FIN(c->ynew[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
  if (s == 0 && bad != 0) return ELS_E_NONFINITE;
  return s == 0 ? STAGE_RHS(t + h, c->ynew, k1) : s;
}
#undef STAGE_RHS
#undef FIN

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
