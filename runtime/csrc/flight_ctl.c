/* The flight side of the closed loop (issue 22): every agent's controller of one network, run at
 * a fixed control rate, on the host (SIL: this file in a shared object, called by
 * runtime/flight.py) or on a board (PIL: this file with flight_target.c, exchanging one frame per
 * control period with the host). The same source and the same frames in both, so a PIL
 * trajectory equals the SIL one bit for bit when the board computes the library's bits.
 *
 * Build: -DELS_SYS=<system> -DELS_SYS_UP=<SYSTEM> -DELS_HEADER="<system>.h" [-D<SYSTEM>_FLOAT32].
 * No heap, no recursion: the agents' estimates live in this file's static storage (FLIGHT_MAX_AGENTS;
 * the controller is the flight software's one instance, as a rate-group component would hold it).
 *
 * Frames: arrays of the library's real type (float or double), little-endian as the target is.
 *   hello (target -> host, FLIGHT_HELLO reals): magic, version, NQ, sizeof(real), NG, NL, NF,
 *     FLIGHT_MAX_AGENTS.
 *   config (host -> target): N, dt, guard (1: the library's *_step, which refuses a dt above
 *     its forward-Euler bound dt_max; 0: the fused *_control_rates and the same forward-Euler
 *     update without that refusal, to measure what a rate below the bound does), then per agent
 *     in evaluation order (leaders before their
 *     followers): role (1 leader, 0 follower), predecessor position (-1: node 0), structure code,
 *     gain row (NG: gains then limits members, layout.json order), initial estimates (NL or NF).
 *   measurement (host -> target, per period): r (NQ), then per agent q, qd (2 NQ).
 *   response (target -> host, per period): per agent status, dt_max (the step's forward-Euler
 *     bound), tau_ad, tau_c, tau, inject (4 NQ),
 *     estimates after the step (NL or NF).
 * The step refuses (status != 0, zero torque, estimates unchanged) as the library does; the host
 * decides what a refusal means for the run. */
#include <stddef.h>
#include <string.h>
#include ELS_HEADER
#include "flight_ctl.h"
#ifdef FLIGHT_EXEC
/* -DFLIGHT_EXEC: each agent runs through the generated bare-metal executive
 * (`elsync fsw SYSTEM --target baremetal`: CRC-checked table, safe mode after a refusal) instead
 * of calling the library's step directly; ELS_EXEC_HEADER names its header. */
#include ELS_EXEC_HEADER
#endif

#define ELS_CAT2(a, b) a##b
#define ELS_CAT(a, b) ELS_CAT2(a, b)
#define SYM(name) ELS_CAT(ELS_SYS, name)
#define MAC(name) ELS_CAT(ELS_SYS_UP, name)

#define NQ MAC(_NQ)
typedef SYM(_gains_t) gains_t;
typedef SYM(_limits_t) limits_t;
typedef SYM(_state_t) state_t;
typedef SYM(_leader_t) leader_t;
typedef SYM(_output_t) output_t;
typedef SYM(_leader_mask_t) lmask_t;
#define NL ((int)(sizeof(leader_t) / sizeof(flight_real)))
#if MAC(_LEADERS_ONLY)
#define FLIGHT_FOLLOWERS 0
#define NF 0
#else
#define FLIGHT_FOLLOWERS 1
typedef SYM(_follower_t) follower_t;
typedef SYM(_follower_mask_t) fmask_t;
#define NF ((int)(sizeof(follower_t) / sizeof(flight_real)))
#endif
#define NG_GAINS ((int)(sizeof(gains_t) / sizeof(flight_real)))
#define NG (NG_GAINS + (int)(sizeof(limits_t) / sizeof(flight_real)))
#define NEST (NL > NF ? NL : NF)

/* Cost probes (PIL with -DFLIGHT_PROBE): the board's flight_probe(position, 1) before and
 * flight_probe(position, 0) after each agent's step; nothing in SIL. */
#ifdef FLIGHT_PROBE
void flight_probe(int position, int begin);
#define PROBE(a, b) flight_probe((a), (b))
#else
#define PROBE(a, b) ((void)0)
#endif

typedef char flight_real_is_library_real[sizeof(flight_real) == sizeof(SYM(_real)) ? 1 : -1];

typedef struct {
  int leader;
  int pred;
  gains_t g;
  limits_t lim;
  lmask_t lmask;
#if FLIGHT_FOLLOWERS
  fmask_t fmask;
#endif
  flight_real est[NEST];
  output_t out;
#ifdef FLIGHT_EXEC
  SYM(_exec_t) ex;
#endif
} agent_t;

typedef struct {
  int n;
  int guard;
  flight_real dt;
  agent_t agent[FLIGHT_MAX_AGENTS];
} flight_t;

static flight_t flight; /* the one controller instance (written by flight_configure only) */

int flight_hello(flight_real *hello) {
  hello[0] = (flight_real)FLIGHT_MAGIC;
  hello[1] = (flight_real)FLIGHT_VERSION;
  hello[2] = (flight_real)NQ;
  hello[3] = (flight_real)sizeof(flight_real);
  hello[4] = (flight_real)NG;
  hello[5] = (flight_real)NL;
  hello[6] = (flight_real)NF;
  hello[7] = (flight_real)FLIGHT_MAX_AGENTS;
  return FLIGHT_HELLO;
}

int flight_config_size(int n_agents, const flight_real *roles) {
  /* roles: one per agent, 1 leader, 0 follower */
  int a, size = 3;
  for (a = 0; a < n_agents; ++a) {
    size += 3 + NG + (roles[a] != 0 ? NL : NF);
  }
  return size;
}

int flight_configure(const flight_real *cfg, int size) {
  int a, pos = 3, n;
  if (cfg == 0 || size < 3) {
    return FLIGHT_E_CONFIG;
  }
  n = (int)cfg[0];
  if (n < 1 || n > FLIGHT_MAX_AGENTS || !(cfg[1] > 0)) {
    return FLIGHT_E_CONFIG;
  }
  flight.n = n;
  flight.dt = cfg[1];
  flight.guard = cfg[2] != 0;
  for (a = 0; a < n; ++a) {
    agent_t *ag = &flight.agent[a];
    int len, st;
    if (pos + 3 > size) {
      return FLIGHT_E_CONFIG;
    }
    ag->leader = cfg[pos] != 0;
    ag->pred = (int)cfg[pos + 1];
    st = (int)cfg[pos + 2];
    pos += 3;
    len = ag->leader ? NL : NF;
    if (pos + NG + len > size || (!ag->leader && (ag->pred < 0 || ag->pred >= a))) {
      return FLIGHT_E_CONFIG;
    }
    if (!ag->leader && !FLIGHT_FOLLOWERS) {
      return FLIGHT_E_CONFIG;
    }
    memcpy(&ag->g, cfg + pos, sizeof(gains_t));
    memcpy(&ag->lim, cfg + pos + NG_GAINS, sizeof(limits_t));
    pos += NG;
    memset(ag->est, 0, sizeof ag->est);
    memcpy(ag->est, cfg + pos, (size_t)len * sizeof(flight_real));
    pos += len;
    if (ag->leader) {
      if (SYM(_leader_mask_init)((SYM(_structure_t))st, &ag->lmask) != 0) {
        return FLIGHT_E_CONFIG;
      }
    } else {
#if FLIGHT_FOLLOWERS
      if (SYM(_follower_mask_init)((SYM(_structure_t))st, &ag->fmask) != 0) {
        return FLIGHT_E_CONFIG;
      }
#endif
    }
#ifdef FLIGHT_EXEC
    {
      SYM(_fsw_params_t) table;
      SYM(_fsw_events_t) ev;
      memcpy(table.value, cfg + pos - len - NG, sizeof table.value);
      SYM(_fsw_params_seal)(&table);
      if (SYM(_exec_init)(&ag->ex, ag->leader ? MAC(_FSW_LEADER) : 1, st, &table, flight.dt, &ev) !=
          0) {
        return FLIGHT_E_CONFIG;
      }
      if (ag->leader) {
        memcpy(&ag->ex.agent.lest, ag->est, sizeof ag->ex.agent.lest);
      } else {
#if FLIGHT_FOLLOWERS
        memcpy(&ag->ex.agent.fest, ag->est, sizeof ag->ex.agent.fest);
#endif
      }
    }
#endif
  }
  return pos == size ? 0 : FLIGHT_E_CONFIG;
}

int flight_agents(void) { return flight.n; }

#ifdef FLIGHT_EXEC
void flight_timer_tick(void) {
  int a;
  for (a = 0; a < flight.n; ++a) {
    SYM(_exec_isr)(&flight.agent[a].ex);
  }
}

unsigned long flight_overruns(void) {
  int a;
  unsigned long n = 0;
  for (a = 0; a < flight.n; ++a) {
    n += flight.agent[a].ex.overruns;
  }
  return n;
}
#endif

int flight_is_leader(int position) { return flight.agent[position].leader; }

int flight_measurement_size(void) { return NQ + flight.n * 2 * NQ; }

int flight_response_size(void) {
  int a, size = 0;
  for (a = 0; a < flight.n; ++a) {
    size += 2 + 4 * NQ + (flight.agent[a].leader ? NL : NF);
  }
  return size;
}

#ifndef FLIGHT_EXEC
/* est += dt rates where the rate is not zero (a masked-out entry has rate 0 and stays as it is):
 * the library's forward-Euler update, without its step-size refusal. */
static void euler(flight_real *est, const flight_real *rates, flight_real dt, int len) {
  int i;
  for (i = 0; i < len; ++i) {
    if (rates[i] != 0) {
      est[i] = est[i] + dt * rates[i];
    }
  }
}
#endif

int flight_period(const flight_real *meas, flight_real *resp) {
  int a, i, pos = 0, worst = 0;
  const flight_real *r = meas;
  for (a = 0; a < flight.n; ++a) {
    agent_t *ag = &flight.agent[a];
    state_t x;
    int st, len;
    memcpy(x.q, meas + NQ + a * 2 * NQ, NQ * sizeof(flight_real));
    memcpy(x.qd, meas + NQ + a * 2 * NQ + NQ, NQ * sizeof(flight_real));
    PROBE(a, 1);
#ifdef FLIGHT_EXEC
    {
      SYM(_fsw_out_t) fo;
      SYM(_fsw_tlm_t) tlm;
      SYM(_fsw_events_t) ev;
      int i2;
#ifndef FLIGHT_TIMER
      SYM(_exec_isr)(&ag->ex);  /* this period is due (on a board, its timer: flight_timer_tick) */
#endif
      if (ag->leader) {
        SYM(_fsw_leader_in_t) in;
        memcpy(in.q, x.q, sizeof in.q);
        memcpy(in.qd, x.qd, sizeof in.qd);
        memcpy(in.r, r, sizeof in.r);
        (void)SYM(_exec_leader_period)(&ag->ex, 0, &in, &fo, &tlm, &ev);
        memcpy(ag->est, &ag->ex.agent.lest, sizeof ag->ex.agent.lest);
        len = NL;
      } else {
#if FLIGHT_FOLLOWERS
        SYM(_fsw_follower_in_t) in;
        const agent_t *lead = &flight.agent[ag->pred];
        memcpy(in.q, x.q, sizeof in.q);
        memcpy(in.qd, x.qd, sizeof in.qd);
        memcpy(in.q_i, meas + NQ + ag->pred * 2 * NQ, sizeof in.q_i);
        memcpy(in.qd_i, meas + NQ + ag->pred * 2 * NQ + NQ, sizeof in.qd_i);
        memcpy(in.tau_i, lead->out.tau, sizeof in.tau_i);
        (void)SYM(_exec_follower_period)(&ag->ex, 0, &in, &fo, &tlm, &ev);
        memcpy(ag->est, &ag->ex.agent.fest, sizeof ag->ex.agent.fest);
#endif
        len = NF;
      }
      for (i2 = 0; i2 < NQ; ++i2) {
        ag->out.tau[i2] = fo.tau[i2];
        ag->out.tau_c[i2] = fo.tau_c[i2];
        ag->out.tau_ad[i2] = fo.tau_ad[i2];
        ag->out.inject[i2] = fo.inject[i2];
      }
      ag->out.dt_max = tlm.dt_max;
      st = (int)tlm.status;
    }
#else
    if (ag->leader) {
      len = NL;
      if (flight.guard) {
        st = (int)SYM(_leader_step)(&x, r, &ag->g, &ag->lim, &ag->lmask, flight.dt,
                                    (leader_t *)(void *)ag->est, &ag->out);
      } else {
        leader_t rates;
        st = (int)SYM(_leader_control_rates)(&x, r, &ag->g, &ag->lim, &ag->lmask,
                                             (const leader_t *)(void *)ag->est, &ag->out, &rates);
        if (st == 0) {
          euler(ag->est, (const flight_real *)(const void *)&rates, flight.dt, len);
        }
      }
    } else {
#if FLIGHT_FOLLOWERS
      state_t xi;
      const agent_t *lead = &flight.agent[ag->pred];
      memcpy(xi.q, meas + NQ + ag->pred * 2 * NQ, NQ * sizeof(flight_real));
      memcpy(xi.qd, meas + NQ + ag->pred * 2 * NQ + NQ, NQ * sizeof(flight_real));
      len = NF;
      if (flight.guard) {
        st = (int)SYM(_follower_step)(&x, &xi, lead->out.tau, &ag->g, &ag->lim, &ag->fmask,
                                      flight.dt, (follower_t *)(void *)ag->est, &ag->out);
      } else {
        follower_t rates;
        st = (int)SYM(_follower_control_rates)(&x, &xi, lead->out.tau, &ag->g, &ag->lim,
                                               &ag->fmask, (const follower_t *)(void *)ag->est,
                                               &ag->out, &rates);
        if (st == 0) {
          euler(ag->est, (const flight_real *)(const void *)&rates, flight.dt, len);
        }
      }
#else
      st = FLIGHT_E_CONFIG;
      len = NF;
#endif
    }
#endif
    PROBE(a, 0);
    if (st != 0) {
      worst = st;
    }
    resp[pos++] = (flight_real)st;
    resp[pos++] = ag->out.dt_max;
    for (i = 0; i < NQ; ++i) {
      resp[pos + i] = ag->out.tau_ad[i];
      resp[pos + NQ + i] = ag->out.tau_c[i];
      resp[pos + 2 * NQ + i] = ag->out.tau[i];
      resp[pos + 3 * NQ + i] = ag->out.inject[i];
    }
    pos += 4 * NQ;
    memcpy(resp + pos, ag->est, (size_t)len * sizeof(flight_real));
    pos += len;
  }
  return worst;
}
