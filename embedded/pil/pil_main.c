/* Processor-in-the-loop harness: runs every committed golden vector through the generated CasADi
 * kernels and prints an FNV-1a 64-bit hash of every output bit (and of every return code).
 *
 * The same source is built for the host (gcc, host_io.c) and for the target (arm-none-eabi-gcc,
 * startup.S + semihost.c, QEMU mps2-an386); both hashes must be equal, for the double and for the
 * float build (-D<SYSTEM>_FLOAT32). The table (pil_table.h/.c) is generated from golden/ (*.txt) by
 * embedded/tools/pil_table.py: inputs as hex-float literals (float builds: the inputs rounded to
 * float by the generator), golden outputs (double builds only) for a 0-ULP count on the target.
 *
 * Output lines (parsed by embedded/tools/embedded_gates.py):
 *   kernel <name> vectors <n> hash <16 hex> mismatches <m>
 *   pil <system> <double|float> hash <16 hex> outputs <n> mismatches <m> stack <bytes|-> */
#include <stdint.h>
#include <string.h>
#include "pil_table.h"

void pil_puts(const char *text);

static uint64_t fnv_bytes(uint64_t h, uint64_t bits, int nbytes) {
  int i;
  for (i = 0; i < nbytes; ++i) {
    h ^= (uint64_t)(bits & 0xFFu);
    h *= UINT64_C(0x100000001B3);
    bits >>= 8;
  }
  return h;
}

static uint64_t real_bits(pil_real v) {
  if (sizeof(pil_real) == 8) {
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    return u;
  } else {
    uint32_t u;
    memcpy(&u, &v, sizeof u);
    return (uint64_t)u;
  }
}

static char *put_hex(char *p, uint64_t v, int digits) {
  static const char HEX[] = "0123456789abcdef";
  int i;
  for (i = digits - 1; i >= 0; --i) {
    *p++ = HEX[(v >> (4 * i)) & 0xFu];
  }
  return p;
}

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

static char *put_str(char *p, const char *s) {
  while (*s != '\0') {
    *p++ = *s++;
  }
  return p;
}

static pil_int iw[PIL_MAX_IW + 1];
static pil_real w[PIL_MAX_W + 1];
static pil_real out[PIL_MAX_OUT + 1];

#ifdef PIL_TARGET
extern uint32_t __stack_limit;
static unsigned long stack_used(void) {
  const uint32_t *p = &__stack_limit;
  extern uint32_t __stack_top;
  while (p < &__stack_top && *p == 0xDEADBEEFu) {
    ++p;
  }
  return (unsigned long)((const char *)&__stack_top - (const char *)p);
}
#endif

int main(void) {
  uint64_t total = UINT64_C(0xCBF29CE484222325);
  unsigned long outputs = 0, mismatches = 0;
  char line[160];
  char *p;
  int k;
  for (k = 0; k < PIL_N_KERNELS; ++k) {
    const pil_kernel_t *kern = &pil_kernels[k];
    uint64_t h = UINT64_C(0xCBF29CE484222325);
    unsigned long bad = 0;
    int v;
    for (v = 0; v < kern->vectors; ++v) {
      const pil_real *arg[PIL_MAX_ARG + 1];
      pil_real *res[PIL_MAX_RES + 1];
      const pil_real *in = kern->inputs + (long)v * kern->in_len;
      int i, off = 0, rc;
      for (i = 0; i < kern->n_in; ++i) {
        arg[i] = in + off;
        off += kern->in_sizes[i];
      }
      off = 0;
      for (i = 0; i < kern->n_out; ++i) {
        res[i] = out + off;
        off += kern->out_sizes[i];
      }
      for (i = 0; i < kern->out_len; ++i) {
        out[i] = (pil_real)-1;
      }
      rc = kern->fn(arg, res, iw, w, 0);
      h = fnv_bytes(h, (uint64_t)(uint32_t)rc, 4);
      total = fnv_bytes(total, (uint64_t)(uint32_t)rc, 4);
      for (i = 0; i < kern->out_len; ++i) {
        uint64_t b = real_bits(out[i]);
        h = fnv_bytes(h, b, (int)sizeof(pil_real));
        total = fnv_bytes(total, b, (int)sizeof(pil_real));
        if (kern->golden != 0 && b != real_bits(kern->golden[(long)v * kern->out_len + i])) {
          ++bad;
        }
      }
      outputs += (unsigned long)kern->out_len;
    }
    mismatches += bad;
    p = put_str(line, "kernel ");
    p = put_str(p, kern->name);
    p = put_str(p, " vectors ");
    p = put_dec(p, (unsigned long)kern->vectors);
    p = put_str(p, " hash ");
    p = put_hex(p, h, 16);
    p = put_str(p, " mismatches ");
    p = put_dec(p, bad);
    p = put_str(p, "\n");
    *p = '\0';
    pil_puts(line);
  }
  p = put_str(line, "pil ");
  p = put_str(p, PIL_SYSTEM);
  p = put_str(p, sizeof(pil_real) == 8 ? " double hash " : " float hash ");
  p = put_hex(p, total, 16);
  p = put_str(p, " outputs ");
  p = put_dec(p, outputs);
  p = put_str(p, " mismatches ");
  p = put_dec(p, mismatches);
  p = put_str(p, " stack ");
#ifdef PIL_TARGET
  p = put_dec(p, stack_used());
#else
  p = put_str(p, "-");
#endif
  p = put_str(p, "\n");
  *p = '\0';
  pil_puts(line);
  return mismatches == 0 ? 0 : 1;
}
