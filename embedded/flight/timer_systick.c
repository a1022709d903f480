/* Rate timer of the ARMv7-M boards for the bare-metal executive in the closed loop (PIL with
 * -DFLIGHT_TIMER): SysTick interrupts at the control rate; each interrupt makes a period due for
 * every agent's executive (flight_timer_tick), which counts an overrun when the previous one has
 * not run yet. Under QEMU's -icount the guest's time is its instruction count (2^shift ns each)
 * and stands still while the host answers a semihosting call, so an overrun means the
 * controllers' own instructions did not fit in a period. FLIGHT_TIMER_HZ: the SysTick clock. */
#include <stdint.h>
#include "flight_ctl.h"

#ifndef FLIGHT_TIMER_HZ
#define FLIGHT_TIMER_HZ 25000000u /* QEMU's MPS2 images: SYSCLK 25 MHz */
#endif
#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

void SysTick_Handler(void);
int flight_timer_start(flight_real dt);
void flight_timer_wait(void);
unsigned long flight_timer_ticks(void);

static volatile uint32_t ticks;
static uint32_t served;

void SysTick_Handler(void) {
  ticks += 1u;
  flight_timer_tick();
}

int flight_timer_start(flight_real dt) {
  double reload = (double)dt * (double)FLIGHT_TIMER_HZ;
  if (!(reload >= 2.0) || reload > 16777216.0) {
    return 1; /* the period does not fit the 24-bit counter */
  }
  SYST_RVR = (uint32_t)(reload + 0.5) - 1u;
  SYST_CVR = 0u;
  SYST_CSR = 7u; /* enable, interrupt, processor clock */
  return 0;
}

/* Sleep until the next period is due (served counts the periods the main loop took). */
void flight_timer_wait(void) {
  while (ticks == served) {
    __asm__ volatile("wfi");
  }
  served += 1u;
}

unsigned long flight_timer_ticks(void) { return ticks; }
