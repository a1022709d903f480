/* Bare C driver of elsnet.c for the benchmark: reads a network dump written by
 * benchmarks/bench_sim.py, integrates the whole horizon in one els_run call, prints the wall
 * time in seconds. Layout of the dump (native endianness):
 *   int32 N, n_params, n_gains, n_ref, K, method, inject, structure; float64 rtol, atol, h0, hmin, hmax;
 *   int32 pred[N+1], order[N]; float64 params[(N+1) n_params], gains[(N+1) n_gains],
 *   ref[n_ref], t_s[K], y0[D]. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

void *els_create(int N, const int *pred, const int *order, const double *params,
                 const double *gains, const double *ref, int inject, int method, double rtol,
                 double atol, double h0, double hmin, double hmax, long max_steps,
                 int structure);
int els_state_size(const void *ctx);
int els_signal_size(const void *ctx);
int els_run(void *ctx, double *y, double *t, int ns, const double *t_s, double *y_out,
            double *sig_out);
void els_destroy(void *ctx);

static void *grab(FILE *f, size_t size, size_t count) {
  void *p = malloc(size * (count ? count : 1));
  if (p == 0 || fread(p, size, count, f) != count) {
    fprintf(stderr, "bench_main: short read\n");
    exit(2);
  }
  return p;
}

int main(int argc, char **argv) {
  FILE *f;
  int hdr[8], *pred, *order, D, S, st;
  double tol[5], *params, *gains, *ref, *t_s, *y, *y_out, *sig_out, t = 0.0;
  struct timespec a, b;
  void *ctx;
  if (argc != 2 || (f = fopen(argv[1], "rb")) == 0) {
    fprintf(stderr, "usage: bench_main DUMP\n");
    return 2;
  }
  if (fread(hdr, sizeof(int), 8, f) != 8 || fread(tol, sizeof(double), 5, f) != 5) return 2;
  pred = (int *)grab(f, sizeof(int), (size_t)hdr[0] + 1);
  order = (int *)grab(f, sizeof(int), (size_t)hdr[0]);
  params = (double *)grab(f, sizeof(double), ((size_t)hdr[0] + 1) * hdr[1]);
  gains = (double *)grab(f, sizeof(double), ((size_t)hdr[0] + 1) * hdr[2]);
  ref = (double *)grab(f, sizeof(double), (size_t)hdr[3]);
  t_s = (double *)grab(f, sizeof(double), (size_t)hdr[4]);
  ctx = els_create(hdr[0], pred, order, params, gains, ref, hdr[6], hdr[5], tol[0], tol[1],
                   tol[2], tol[3], tol[4], 100000000L, hdr[7]);
  if (ctx == 0) return 3;
  D = els_state_size(ctx);
  S = els_signal_size(ctx);
  y = (double *)grab(f, sizeof(double), (size_t)D);
  fclose(f);
  y_out = (double *)malloc(sizeof(double) * (size_t)D * hdr[4]);
  sig_out = (double *)malloc(sizeof(double) * (size_t)S * hdr[4]);
  if (y_out == 0 || sig_out == 0) return 4;
  clock_gettime(CLOCK_MONOTONIC, &a);
  st = els_run(ctx, y, &t, hdr[4] - 1, t_s + 1, y_out, sig_out);
  clock_gettime(CLOCK_MONOTONIC, &b);
  printf("%.6f %d %.6f\n", (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec),
         st, y[0]);
  els_destroy(ctx);
  return st;
}
