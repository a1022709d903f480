/* Cost-probe counter of the RISC-V boards (probe_stats.c holds the statistics): minstret
 * (instructions retired), exact under QEMU's -icount; the calibration loop checks that it is. */
#include <stdint.h>

uint32_t flight_probe_now(void);
uint32_t flight_probe_elapsed(uint32_t from, uint32_t to);
uint32_t flight_probe_spin(uint32_t n);
void flight_probe_counter_start(void);

uint32_t flight_probe_now(void) {
  uint32_t v;
  __asm__ volatile("csrr %0, minstret" : "=r"(v));
  return v;
}

uint32_t flight_probe_elapsed(uint32_t from, uint32_t to) { return to - from; }

uint32_t flight_probe_spin(uint32_t n) {
  uint32_t a = flight_probe_now(), b;
  __asm__ volatile("1: addi %0, %0, -1\n\tbnez %0, 1b" : "+r"(n));
  b = flight_probe_now();
  return flight_probe_elapsed(a, b);
}

void flight_probe_counter_start(void) {}
