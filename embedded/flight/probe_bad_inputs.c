/* The bad-input matrix under the cost probe (issue 22): tests/c/harness_bad_inputs.c, compiled
 * for a board with -Dmain=harness_main -Dprintf=harness_printf -DHARNESS_PROBE, runs on QEMU;
 * the linker's --wrap=<sys>_<entry> sends each of its calls of a public entry point through the
 * __wrap_ functions below, which read the board's probe counter (probe_<counter>.c) around the
 * __real_ call and keep, per entry point and per bad-input class (harness_class(), named by
 * the harness before each group of cases) and per returned status: calls, min, max, sum of
 * ticks. Reported through semihosting at the end (embedded/tools/bad_input_probe.py converts
 * ticks to guest instructions with the calibration line, as for the closed loop). The
 * library's internal calls are not wrapped (--wrap acts on undefined references only). */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "semihost.h"

#define XCAT(a, b) a##b
#define CAT(a, b) XCAT(a, b)
#define STR2(x) #x
#define STR(x) STR2(x)
#define FN(name) CAT(CAT(SYS, _), name)
#define WRAP(name) CAT(__wrap_, FN(name))
#define REAL(name) CAT(__real_, FN(name))
#define ST(name) CAT(CAT(SYSU, _), name)
#include STR(SYS.h)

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

uint32_t flight_probe_now(void);
uint32_t flight_probe_elapsed(uint32_t from, uint32_t to);
uint32_t flight_probe_spin(uint32_t n);
void flight_probe_counter_start(void);
void harness_class(const char *name);
int harness_printf(const char *fmt, ...);
int harness_main(void);
int main(void);

#define N_ENTRY 14
#define N_CLASS 24
#define N_STATUS 16
static const char *const ENTRY[N_ENTRY] = {
    "leader_step", "follower_step", "leader_control", "follower_control", "leader_rates",
    "follower_rates", "leader_control_rates", "follower_control_rates", "plant", "mass_matrix",
    "ideal_leader", "ideal_follower", "leader_dt_max", "follower_dt_max"};
static const char *class_name[N_CLASS];
static int n_class = 0, cur = 0;

typedef struct {
  uint32_t calls, min, max;
  uint64_t sum;
} stat_t;
static stat_t by_class[N_ENTRY][N_CLASS];
static stat_t by_status[N_ENTRY][N_STATUS];
static uint32_t overhead;

void harness_class(const char *name) {
  int i;
  for (i = 0; i < n_class; ++i) {
    if (strcmp(class_name[i], name) == 0) {
      cur = i;
      return;
    }
  }
  if (n_class < N_CLASS) {
    class_name[n_class] = name;
    cur = n_class++;
  }
}

static void add(stat_t *s, uint32_t d) {
  if (s->calls == 0u || d < s->min) {
    s->min = d;
  }
  if (d > s->max) {
    s->max = d;
  }
  s->sum += d;
  s->calls += 1u;
}

static status_t record(int e, uint32_t t0, status_t st) {
  uint32_t d = flight_probe_elapsed(t0, flight_probe_now());
  int s = (int)st;
  add(&by_class[e][cur], d);
  add(&by_status[e][s >= 0 && s < N_STATUS ? s : N_STATUS - 1], d);
  return st;
}

#define PROBED(e, call)                     \
  do {                                      \
    uint32_t t0_ = flight_probe_now();      \
    return record((e), t0_, (call));        \
  } while (0)

status_t REAL(leader_step)(const state_t *, const real *, const gains_t *, const limits_t *,
                           const leader_mask_t *, real, leader_t *, output_t *);
status_t WRAP(leader_step)(const state_t *, const real *, const gains_t *, const limits_t *,
                           const leader_mask_t *, real, leader_t *, output_t *);
status_t WRAP(leader_step)(const state_t *x, const real *r, const gains_t *g,
                           const limits_t *lim, const leader_mask_t *m, real dt, leader_t *est,
                           output_t *o) {
  PROBED(0, REAL(leader_step)(x, r, g, lim, m, dt, est, o));
}

status_t REAL(follower_step)(const state_t *, const state_t *, const real *, const gains_t *,
                             const limits_t *, const follower_mask_t *, real, follower_t *,
                             output_t *);
status_t WRAP(follower_step)(const state_t *, const state_t *, const real *, const gains_t *,
                             const limits_t *, const follower_mask_t *, real, follower_t *,
                             output_t *);
status_t WRAP(follower_step)(const state_t *xj, const state_t *xi, const real *t,
                             const gains_t *g, const limits_t *lim, const follower_mask_t *m,
                             real dt, follower_t *est, output_t *o) {
  PROBED(1, REAL(follower_step)(xj, xi, t, g, lim, m, dt, est, o));
}

status_t REAL(leader_control)(const state_t *, const real *, const gains_t *, const limits_t *,
                              const leader_mask_t *, const leader_t *, output_t *);
status_t WRAP(leader_control)(const state_t *, const real *, const gains_t *, const limits_t *,
                              const leader_mask_t *, const leader_t *, output_t *);
status_t WRAP(leader_control)(const state_t *x, const real *r, const gains_t *g,
                              const limits_t *lim, const leader_mask_t *m, const leader_t *est,
                              output_t *o) {
  PROBED(2, REAL(leader_control)(x, r, g, lim, m, est, o));
}

status_t REAL(follower_control)(const state_t *, const state_t *, const real *,
                                const gains_t *, const limits_t *, const follower_mask_t *,
                                const follower_t *, output_t *);
status_t WRAP(follower_control)(const state_t *, const state_t *, const real *,
                                const gains_t *, const limits_t *, const follower_mask_t *,
                                const follower_t *, output_t *);
status_t WRAP(follower_control)(const state_t *xj, const state_t *xi, const real *t,
                                const gains_t *g, const limits_t *lim,
                                const follower_mask_t *m, const follower_t *est, output_t *o) {
  PROBED(3, REAL(follower_control)(xj, xi, t, g, lim, m, est, o));
}

status_t REAL(leader_rates)(const state_t *, const real *, const gains_t *, const limits_t *,
                            const leader_mask_t *, const leader_t *, leader_t *);
status_t WRAP(leader_rates)(const state_t *, const real *, const gains_t *, const limits_t *,
                            const leader_mask_t *, const leader_t *, leader_t *);
status_t WRAP(leader_rates)(const state_t *x, const real *r, const gains_t *g,
                            const limits_t *lim, const leader_mask_t *m, const leader_t *est,
                            leader_t *rates) {
  PROBED(4, REAL(leader_rates)(x, r, g, lim, m, est, rates));
}

status_t REAL(follower_rates)(const state_t *, const state_t *, const real *, const gains_t *,
                              const limits_t *, const follower_mask_t *, const follower_t *,
                              follower_t *);
status_t WRAP(follower_rates)(const state_t *, const state_t *, const real *, const gains_t *,
                              const limits_t *, const follower_mask_t *, const follower_t *,
                              follower_t *);
status_t WRAP(follower_rates)(const state_t *xj, const state_t *xi, const real *t,
                              const gains_t *g, const limits_t *lim, const follower_mask_t *m,
                              const follower_t *est, follower_t *rates) {
  PROBED(5, REAL(follower_rates)(xj, xi, t, g, lim, m, est, rates));
}

status_t REAL(leader_control_rates)(const state_t *, const real *, const gains_t *,
                                    const limits_t *, const leader_mask_t *, const leader_t *,
                                    output_t *, leader_t *);
status_t WRAP(leader_control_rates)(const state_t *, const real *, const gains_t *,
                                    const limits_t *, const leader_mask_t *, const leader_t *,
                                    output_t *, leader_t *);
status_t WRAP(leader_control_rates)(const state_t *x, const real *r, const gains_t *g,
                                    const limits_t *lim, const leader_mask_t *m,
                                    const leader_t *est, output_t *o, leader_t *rates) {
  PROBED(6, REAL(leader_control_rates)(x, r, g, lim, m, est, o, rates));
}

status_t REAL(follower_control_rates)(const state_t *, const state_t *, const real *,
                                      const gains_t *, const limits_t *,
                                      const follower_mask_t *, const follower_t *, output_t *,
                                      follower_t *);
status_t WRAP(follower_control_rates)(const state_t *, const state_t *, const real *,
                                      const gains_t *, const limits_t *,
                                      const follower_mask_t *, const follower_t *, output_t *,
                                      follower_t *);
status_t WRAP(follower_control_rates)(const state_t *xj, const state_t *xi, const real *t,
                                      const gains_t *g, const limits_t *lim,
                                      const follower_mask_t *m, const follower_t *est,
                                      output_t *o, follower_t *rates) {
  PROBED(7, REAL(follower_control_rates)(xj, xi, t, g, lim, m, est, o, rates));
}

status_t REAL(plant)(const state_t *, const real *, const real *, state_t *);
status_t WRAP(plant)(const state_t *, const real *, const real *, state_t *);
status_t WRAP(plant)(const state_t *x, const real *tau, const real *p, state_t *dx) {
  PROBED(8, REAL(plant)(x, tau, p, dx));
}

status_t REAL(mass_matrix)(const real *, const real *, real *);
status_t WRAP(mass_matrix)(const real *, const real *, real *);
status_t WRAP(mass_matrix)(const real *p, const real *q, real *M) {
  PROBED(9, REAL(mass_matrix)(p, q, M));
}

status_t REAL(ideal_leader)(const real *, const real *, leader_t *);
status_t WRAP(ideal_leader)(const real *, const real *, leader_t *);
status_t WRAP(ideal_leader)(const real *p, const real *q, leader_t *est) {
  PROBED(10, REAL(ideal_leader)(p, q, est));
}

status_t REAL(ideal_follower)(const real *, const real *, const real *, const real *,
                              follower_t *);
status_t WRAP(ideal_follower)(const real *, const real *, const real *, const real *,
                              follower_t *);
status_t WRAP(ideal_follower)(const real *pj, const real *pi, const real *qj, const real *qi,
                              follower_t *est) {
  PROBED(11, REAL(ideal_follower)(pj, pi, qj, qi, est));
}

status_t REAL(leader_dt_max)(const gains_t *, const limits_t *, real, real, real *);
status_t WRAP(leader_dt_max)(const gains_t *, const limits_t *, real, real, real *);
status_t WRAP(leader_dt_max)(const gains_t *g, const limits_t *lim, real w2, real d2, real *h) {
  PROBED(12, REAL(leader_dt_max)(g, lim, w2, d2, h));
}

status_t REAL(follower_dt_max)(const gains_t *, const limits_t *, real, real, real *);
status_t WRAP(follower_dt_max)(const gains_t *, const limits_t *, real, real, real *);
status_t WRAP(follower_dt_max)(const gains_t *g, const limits_t *lim, real w2, real d2,
                               real *h) {
  PROBED(13, REAL(follower_dt_max)(g, lim, w2, d2, h));
}

#if defined(__arm__)
/* newlib-nano's sprintf family links its reentrant malloc; the harness formats into stack
 * buffers only, so a small static arena is enough (the library itself never allocates). */
void *_sbrk(int incr);
void *_sbrk(int incr) {
  static unsigned char arena[4096];
  static unsigned used = 0u;
  void *p = &arena[used];
  if (incr < 0 || used + (unsigned)incr > sizeof arena) {
    return (void *)-1;
  }
  used += (unsigned)incr;
  return p;
}
#endif

int harness_printf(const char *fmt, ...) {
  char line[256];
  int n;
  va_list ap;
  va_start(ap, fmt);
  n = vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  semihost_write0(line);
  return n;
}

static void put_stat(const char *kind, int e, const char *what, const stat_t *s) {
  harness_printf("%s %s %s calls %lu min %lu max %lu sum %lu %lu\n", kind, ENTRY[e], what,
                 (unsigned long)s->calls, (unsigned long)s->min, (unsigned long)s->max,
                 (unsigned long)(s->sum >> 32), (unsigned long)(s->sum & 0xFFFFFFFFu));
}

int main(void) {
  int e, c, failures;
  uint32_t c1, c2, t0, t1;
  flight_probe_counter_start();
  overhead = 0xFFFFFFFFu;
  for (c = 0; c < 8; ++c) {
    t0 = flight_probe_now();
    t1 = flight_probe_elapsed(t0, flight_probe_now());
    overhead = t1 < overhead ? t1 : overhead;
  }
  harness_class("start");
  failures = harness_main();
  c1 = flight_probe_spin(10000u);
  c2 = flight_probe_spin(20000u);
  harness_printf("probe calib 10000 %lu 20000 %lu overhead %lu\n", (unsigned long)c1,
                 (unsigned long)c2, (unsigned long)overhead);
  for (e = 0; e < N_ENTRY; ++e) {
    for (c = 0; c < n_class; ++c) {
      if (by_class[e][c].calls > 0u) {
        put_stat("bad", e, class_name[c], &by_class[e][c]);
      }
    }
    for (c = 0; c < N_STATUS; ++c) {
      if (by_status[e][c].calls > 0u) {
        char st[8];
        snprintf(st, sizeof st, "%d", c);
        put_stat("badst", e, st, &by_status[e][c]);
      }
    }
  }
  return failures;
}
