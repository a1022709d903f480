/* Cost probes of the closed loop (PIL with -DFLIGHT_PROBE): per agent position, the counter
 * ticks of each step (first, min, max, sum, calls), the probe's own cost and a calibration loop of
 * known length, reported through semihosting at the end of the run. The board's counter is a
 * probe_<counter>.c file named by the board (flight_probe_now, flight_probe_elapsed,
 * flight_probe_spin, flight_probe_counter_start); embedded/tools/pil_loop.py converts ticks to
 * guest instructions. */
#include <stdint.h>
#include "flight_ctl.h"
#include "semihost.h"

uint32_t flight_probe_now(void);
uint32_t flight_probe_elapsed(uint32_t from, uint32_t to);
uint32_t flight_probe_spin(uint32_t n); /* ticks of n iterations of a 2-instruction loop */
void flight_probe_counter_start(void);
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

void flight_probe_start(void) {
  int a;
  flight_probe_counter_start();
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
  uint32_t t = flight_probe_now();
  if (begin) {
    t_begin[position] = t;
  } else {
    uint32_t d = flight_probe_elapsed(t_begin[position], t);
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
  uint32_t c1 = flight_probe_spin(10000u), c2 = flight_probe_spin(20000u);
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
