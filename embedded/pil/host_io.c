/* Host side of the processor-in-the-loop harness: console output through stdio. */
#include <stdio.h>

void pil_puts(const char *text);

void pil_puts(const char *text) {
  fputs(text, stdout);
}
