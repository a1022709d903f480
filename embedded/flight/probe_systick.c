/* Cost-probe counter of the ARMv7-M boards (probe_stats.c holds the statistics): the SysTick
 * down-counter on the CPU clock. Under QEMU's -icount the clock follows the guest's instruction
 * count, so ticks convert to instructions through the calibration loop. QEMU has no DWT cycle
 * counter; touching it would fault, so nothing here reads it. */
#include <stdint.h>

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define MASK24 0xFFFFFFu

uint32_t flight_probe_now(void);
uint32_t flight_probe_elapsed(uint32_t from, uint32_t to);
uint32_t flight_probe_spin(uint32_t n);
void flight_probe_counter_start(void);

uint32_t flight_probe_now(void) { return SYST_CVR; }

uint32_t flight_probe_elapsed(uint32_t from, uint32_t to) { return (from - to) & MASK24; }

uint32_t flight_probe_spin(uint32_t n) {
  uint32_t a = SYST_CVR, b;
  __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
  b = SYST_CVR;
  return flight_probe_elapsed(a, b);
}

void flight_probe_counter_start(void) {
  SYST_RVR = MASK24;
  SYST_CVR = 0u;
  SYST_CSR = 5u; /* enable, processor clock, no interrupt */
}
