/* ARM and RISC-V semihosting (QEMU: -semihosting-config enable=on,target=native): console
 * output, exit, and the host files of the closed-loop exchange: SYS_OPEN (0x01), SYS_WRITE (0x05), SYS_READ (0x06),
 * SYS_WRITE0 (0x04), SYS_EXIT (0x18). */
#include <stdint.h>
#include "semihost.h"

static int semihost_call(int op, const void *arg) {
#if defined(__riscv)
  /* RISC-V semihosting: the ebreak between the two marker instructions, uncompressed. */
  register int a0 __asm__("a0") = op;
  register const void *a1 __asm__("a1") = arg;
  __asm__ volatile(".option push\n\t.option norvc\n\t"
                   "slli x0, x0, 0x1f\n\tebreak\n\tsrai x0, x0, 7\n\t.option pop"
                   : "+r"(a0) : "r"(a1) : "memory");
  return a0;
#else
  register int r0 __asm__("r0") = op;
  register const void *r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
#endif
}

int semihost_open(const char *name, int mode) {
  unsigned len = 0;
  uint32_t block[3];
  while (name[len] != '\0') {
    ++len;
  }
  block[0] = (uint32_t)(uintptr_t)name;
  block[1] = (uint32_t)mode;
  block[2] = (uint32_t)len;
  return semihost_call(0x01, block);
}

int semihost_read(int fd, void *dst, unsigned bytes) {
  unsigned char *p = (unsigned char *)dst;
  unsigned left = bytes;
  while (left > 0u) {
    uint32_t block[3];
    int missing;
    block[0] = (uint32_t)fd;
    block[1] = (uint32_t)(uintptr_t)p;
    block[2] = (uint32_t)left;
    missing = semihost_call(0x06, block);
    if (missing < 0 || (unsigned)missing > left) {
      return -1;
    }
    if ((unsigned)missing == left) {
      return left == bytes ? 1 : -1; /* end of file: clean only before a frame */
    }
    p += left - (unsigned)missing;
    left = (unsigned)missing;
  }
  return 0;
}

int semihost_write(int fd, const void *src, unsigned bytes) {
  uint32_t block[3];
  block[0] = (uint32_t)fd;
  block[1] = (uint32_t)(uintptr_t)src;
  block[2] = (uint32_t)bytes;
  return semihost_call(0x05, block) == 0 ? 0 : -1;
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
