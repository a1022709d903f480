/* Cost probe of the RISC-V boards (PIL with -DFLIGHT_PROBE): the minstret counter (instructions
 * retired) read around each agent's step. Under QEMU's -icount it counts guest instructions
 * exactly; the calibration loop (two instructions per iteration) checks that it does. */
#include <stdint.h>
#include "flight_ctl.h"
#include "semihost.h"

void flight_probe(int position, int begin);
void flight_probe_start(void);
void flight_probe_report(void);

static uint32_t t_begin[FLIGHT_MAX_AGENTS];
static uint32_t t_min[FLIGHT_MAX_AGENTS];
static uint32_t t_max[FLIGHT_MAX_AGENTS];
static uint32_t t_first[FLIGHT_MAX_AGENTS];
static uint64_t t_sum[FLIGHT_MAX_AGENTS];
static uint32_t calls[FLIGHT_MAX_AGENTS];
static uint32_t overhead;

static uint32_t now(void) {
  uint32_t v;
  __asm__ volatile("csrr %0, minstret" : "=r"(v));
  return v;
}

static uint32_t elapsed(uint32_t from, uint32_t to) { return to - from; }

static uint32_t spin(uint32_t n) {
  uint32_t a = now(), b;
  __asm__ volatile("1: addi %0, %0, -1\n\tbnez %0, 1b" : "+r"(n));
  b = now();
  return elapsed(a, b);
}

void flight_probe_start(void) {
  int a;
  for (a = 0; a < FLIGHT_MAX_AGENTS; ++a) {
    t_min[a] = 0xFFFFFFFFu;
  }
  flight_probe(0, 1);
  flight_probe(0, 0);
  overhead = t_min[0];
  t_min[0] = 0xFFFFFFFFu;
  t_max[0] = 0u;
  t_sum[0] = 0u;
  calls[0] = 0u;
}

void flight_probe(int position, int begin) {
  uint32_t t = now();
  if (begin) {
    t_begin[position] = t;
  } else {
    uint32_t d = elapsed(t_begin[position], t);
    if (calls[position] == 0u) {
      t_first[position] = d;
    }
    t_min[position] = d < t_min[position] ? d : t_min[position];
    t_max[position] = d > t_max[position] ? d : t_max[position];
    t_sum[position] += d;
    calls[position] += 1u;
  }
}

static char *put_dec(char *p, uint64_t v) {
  char tmp[24];
  int n = 0;
  do {
    tmp[n++] = (char)('0' + (int)(v % 10u));
    v /= 10u;
  } while (v != 0u);
  while (n > 0) {
    *p++ = tmp[--n];
  }
  return p;
}

static char *put_str(char *p, const char *s) {
  while (*s != '\0') {
    *p++ = *s++;
  }
  return p;
}

void flight_probe_report(void) {
  char line[200];
  char *p;
  int a;
  uint32_t c1 = spin(10000u), c2 = spin(20000u);
  p = put_str(line, "probe calib 10000 ");
  p = put_dec(p, c1);
  p = put_str(p, " 20000 ");
  p = put_dec(p, c2);
  p = put_str(p, " overhead ");
  p = put_dec(p, overhead);
  p = put_str(p, "\n");
  *p = '\0';
  semihost_write0(line);
  for (a = 0; a < flight_agents(); ++a) {
    p = put_str(line, "probe agent ");
    p = put_dec(p, (uint64_t)a);
    p = put_str(p, flight_is_leader(a) ? " leader calls " : " follower calls ");
    p = put_dec(p, calls[a]);
    p = put_str(p, " first ");
    p = put_dec(p, t_first[a]);
    p = put_str(p, " min ");
    p = put_dec(p, t_min[a]);
    p = put_str(p, " max ");
    p = put_dec(p, t_max[a]);
    p = put_str(p, " sum ");
    p = put_dec(p, t_sum[a]);
    p = put_str(p, "\n");
    *p = '\0';
    semihost_write0(line);
  }
}
