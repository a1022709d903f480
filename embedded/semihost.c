/* ARM semihosting (QEMU: -semihosting-config enable=on,target=native): console output and exit.
 * Only two operations: SYS_WRITE0 (0x04) and SYS_EXIT (0x18). */
#include "semihost.h"

static int semihost_call(int op, const void *arg) {
  register int r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void semihost_write0(const char *text) {
  (void)semihost_call(0x04, text);
}

void semihost_exit(int status) {
  /* 32-bit ARM SYS_EXIT takes the reason code itself: ApplicationExit (0x20026) makes QEMU exit
   * with 0, RunTimeErrorUnknown (0x20023) with 1. */
  (void)semihost_call(0x18, (const void *)(status == 0 ? 0x20026 : 0x20023));
  for (;;) {
  }
}
