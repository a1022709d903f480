/* Target side of the processor-in-the-loop harness: console output through semihosting. */
#include "semihost.h"

void pil_puts(const char *text);

void pil_puts(const char *text) {
  semihost_write0(text);
}
