/* The board side of processor-in-the-loop (issue 22): flight_ctl.c driven by frames exchanged
 * with the host through semihosting files (FIFOs the host created in QEMU's working folder):
 * hello, config, then one measurement -> response exchange per control period, in lockstep,
 * until the host closes its end. Exit status 0 after a clean end, 1 on a protocol error. */
#include <stdint.h>
#include "flight_ctl.h"
#include "semihost.h"

#define FLIGHT_BUF 4096 /* reals: the largest frame (config of FLIGHT_MAX_AGENTS agents) */

#ifdef FLIGHT_PROBE
void flight_probe_start(void);
void flight_probe_report(void);
#define PROBE_START() flight_probe_start()
#define PROBE_REPORT() flight_probe_report()
#else
#define PROBE_START() ((void)0)
#define PROBE_REPORT() ((void)0)
#endif

#ifdef FLIGHT_TIMER
int flight_timer_start(flight_real dt);
void flight_timer_wait(void);
unsigned long flight_timer_ticks(void);
#endif

static flight_real buf_in[FLIGHT_BUF];
static flight_real buf_out[FLIGHT_BUF];

static int read_all(int fd, flight_real *dst, int count) {
  return semihost_read(fd, dst, (unsigned)count * (unsigned)sizeof(flight_real));
}

static int write_all(int fd, const flight_real *src, int count) {
  return semihost_write(fd, src, (unsigned)count * (unsigned)sizeof(flight_real));
}

int main(void);

#ifdef FLIGHT_TIMER
static char *put_dec(char *p, unsigned long v) {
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

static void report_timer(void) {
  static const char a[] = "timer ticks ", b[] = " overruns ";
  char line[80];
  char *p = line;
  const char *s;
  for (s = a; *s != '\0'; ++s) {
    *p++ = *s;
  }
  p = put_dec(p, flight_timer_ticks());
  for (s = b; *s != '\0'; ++s) {
    *p++ = *s;
  }
  p = put_dec(p, flight_overruns());
  *p++ = '\n';
  *p = '\0';
  semihost_write0(line);
}
#endif

int main(void) {
  int down = semihost_open("flight_down.fifo", 1); /* "rb" */
  int up = semihost_open("flight_up.fifo", 5);     /* "wb" */
  int n, size;
  if (down < 0 || up < 0) {
    semihost_write0("flight: cannot open the exchange files\n");
    semihost_exit(1);
  }
  if (write_all(up, buf_out, flight_hello(buf_out)) != 0 || read_all(down, buf_in, 2) != 0) {
    semihost_exit(1);
  }
  n = (int)buf_in[0];
  size = (int)buf_in[1];
  if (n < 1 || n > FLIGHT_MAX_AGENTS || size < 2 || size > FLIGHT_BUF ||
      read_all(down, buf_in, size) != 0 || flight_configure(buf_in, size) != 0) {
    semihost_write0("flight: bad configuration\n");
    semihost_exit(1);
  }
  PROBE_START();
#ifdef FLIGHT_TIMER
  if (flight_timer_start(buf_in[1]) != 0) {
    semihost_write0("flight: the control period does not fit the timer\n");
    semihost_exit(1);
  }
#endif
  for (;;) {
    int m = flight_measurement_size();
    int st;
#ifdef FLIGHT_TIMER
    flight_timer_wait(); /* the rate timer says a period is due */
#endif
    st = read_all(down, buf_in, m);
    if (st == 1) {
      PROBE_REPORT();
#ifdef FLIGHT_TIMER
      report_timer();
#endif
      semihost_exit(0); /* the host closed its end: the run is over */
    }
    if (st != 0) {
      semihost_exit(1);
    }
    (void)flight_period(buf_in, buf_out);
    if (write_all(up, buf_out, flight_response_size()) != 0) {
      semihost_exit(1);
    }
  }
}
