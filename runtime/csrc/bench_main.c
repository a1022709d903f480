/* Bare C driver of elsnet.c for the benchmark: reads a network dump written by
 * benchmarks/bench_sim.py, integrates the whole horizon in one els_run call, prints the wall
 * time in seconds. The dump (native endianness) is the els_config fields in config.def order
 * -- a scalar as its bytes, an array as an int64 count then its elements -- then the sample
 * times and the initial state, each as an int64 count then float64 values. */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef struct {
#define ELS_SCALAR(type, name) type name;
#define ELS_ARRAY(type, name) const type *name;
#include "config.def"
#undef ELS_SCALAR
#undef ELS_ARRAY
} els_config;

size_t els_config_size(void);
void *els_create(const els_config *cfg);
int els_state_size(const void *ctx);
int els_signal_size(const void *ctx);
int els_run(void *ctx, double *y, double *t, int ns, const double *t_s, double *y_out,
            double *sig_out);
void els_destroy(void *ctx);

static void fail(const char *what) {
  fprintf(stderr, "bench_main: %s\n", what);
  exit(2);
}

static void *array(FILE *f, size_t size, int64_t *count) {
  void *p;
  if (fread(count, sizeof(*count), 1, f) != 1 || *count < 0) fail("short read");
  p = malloc(size * (size_t)(*count ? *count : 1));
  if (p == 0 || fread(p, size, (size_t)*count, f) != (size_t)*count) fail("short read");
  return p;
}

#define SCALAR(f, x) \
  if (fread(&(x), sizeof(x), 1, f) != 1) fail("short read")

int main(int argc, char **argv) {
  FILE *f;
  els_config cfg;
  int64_t n, K, nd;
  int D, S, st;
  double *t_s, *y, *y_out, *sig_out, t = 0.0;
  struct timespec a, b;
  void *ctx;
  if (argc != 2 || (f = fopen(argv[1], "rb")) == 0) {
    fprintf(stderr, "usage: bench_main DUMP\n");
    return 2;
  }
  if (els_config_size() != sizeof(cfg)) fail("els_config differs from the library's");
#define ELS_SCALAR(type, name) SCALAR(f, cfg.name);
#define ELS_ARRAY(type, name) cfg.name = (const type *)array(f, sizeof(type), &n);
#include "config.def"
#undef ELS_SCALAR
#undef ELS_ARRAY
  t_s = (double *)array(f, sizeof(double), &K);
  y = (double *)array(f, sizeof(double), &nd);
  fclose(f);
  ctx = els_create(&cfg);
  if (ctx == 0) return 3;
  D = els_state_size(ctx);
  S = els_signal_size(ctx);
  if (nd != D || K < 2) fail("initial state or sample times of the wrong size");
  y_out = (double *)malloc(sizeof(double) * (size_t)D * (size_t)K);
  sig_out = (double *)malloc(sizeof(double) * (size_t)S * (size_t)K);
  if (y_out == 0 || sig_out == 0) return 4;
  clock_gettime(CLOCK_MONOTONIC, &a);
  st = els_run(ctx, y, &t, (int)K - 1, t_s + 1, y_out, sig_out);
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.6f %d %.6f\n", (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec),
         st, y[0]);
  els_destroy(ctx);
  return st;
}
