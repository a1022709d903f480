/* elsync runtime: one pass over a run's sampled states (digest, column extremes, gather), and the
 * XXH64 digest of a byte buffer (trajectory identity of a run).
 *
 * Hand-written C99 (not generated), linked into every runtime library (runtime/build.py).
 * XXH64 with seed 0, as specified by the xxHash project (github.com/Cyan4973/xxHash,
 * doc/xxhash_spec.md): the value `xxhsum -H1` prints for the same bytes. It is not a
 * cryptographic hash: it identifies a trajectory bit for bit (rerun checks), it does not
 * authenticate it. Used instead of SHA-256 because it reads the 21 MB of samples of a paper run
 * at memory speed (about 3 ms here, against 17-19 ms for hashlib's SHA-256).
 *
 * No heap, no recursion, no mutable static state; the caller owns the buffer. Reads bytes one by
 * one (any alignment) and assembles words little-endian, so the value does not depend on the
 * host's byte order (compilers fuse the byte loads into one load on little-endian hosts).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define P1 0x9E3779B185EBCA87ULL
#define P2 0xC2B2AE3D27D4EB4FULL
#define P3 0x165667B19E3779F9ULL
#define P4 0x85EBCA77C2B2AE63ULL
#define P5 0x27D4EB2F165667C5ULL

static uint64_t rotl(uint64_t x, int r) { return (x << r) | (x >> (64 - r)); }

static uint64_t read64(const unsigned char *p) {
    uint64_t v = 0;
    int i;
    for (i = 7; i >= 0; --i) v = (v << 8) | p[i];
    return v;
}

static uint64_t read32(const unsigned char *p) {
    return (uint64_t)p[0] | ((uint64_t)p[1] << 8) | ((uint64_t)p[2] << 16) | ((uint64_t)p[3] << 24);
}

static uint64_t round64(uint64_t acc, uint64_t input) {
    acc += input * P2;
    acc = rotl(acc, 31);
    return acc * P1;
}

static uint64_t merge(uint64_t acc, uint64_t v) {
    acc ^= round64(0, v);
    return acc * P1 + P4;
}

/* Lanes of the 32-byte stripes of a long input (len >= 32), in stream order. */
static void lanes_init(uint64_t v[4]) {
    v[0] = P1 + P2;
    v[1] = P2;
    v[2] = 0;
    v[3] = 0 - P1;
}

static void stripes(uint64_t v[4], const unsigned char *p, size_t n) {
    size_t k;
    for (k = 0; k < n; ++k, p += 32) {
        v[0] = round64(v[0], read64(p));
        v[1] = round64(v[1], read64(p + 8));
        v[2] = round64(v[2], read64(p + 16));
        v[3] = round64(v[3], read64(p + 24));
    }
}

/* Convergence (long inputs), length, the tail p..end (< 32 bytes), avalanche. */
static uint64_t finish(const uint64_t v[4], uint64_t len, const unsigned char *p,
                       const unsigned char *end) {
    uint64_t h;
    if (len >= 32) {
        h = rotl(v[0], 1) + rotl(v[1], 7) + rotl(v[2], 12) + rotl(v[3], 18);
        h = merge(h, v[0]);
        h = merge(h, v[1]);
        h = merge(h, v[2]);
        h = merge(h, v[3]);
    } else {
        h = P5;
    }
    h += len;
    while (end - p >= 8) {
        h ^= round64(0, read64(p));
        h = rotl(h, 27) * P1 + P4;
        p += 8;
    }
    if (end - p >= 4) {
        h ^= read32(p) * P1;
        h = rotl(h, 23) * P2 + P3;
        p += 4;
    }
    while (p < end) {
        h ^= (uint64_t)(*p) * P5;
        h = rotl(h, 11) * P1;
        ++p;
    }
    h ^= h >> 33;
    h *= P2;
    h ^= h >> 29;
    h *= P3;
    h ^= h >> 32;
    return h;
}

/* XXH64 (seed 0) of len bytes at data. data may be NULL only when len == 0. */
uint64_t els_xxh64(const void *data, size_t len) {
    const unsigned char *p = (const unsigned char *)data;
    uint64_t v[4];
    size_t n = len / 32;
    lanes_init(v);
    stripes(v, p, n);
    return finish(v, (uint64_t)len, p + 32 * n, p + len);
}

/* Rows per block of els_scan: a multiple of 4, so every block but the last is a whole number of
 * 32-byte stripes whatever cols is; 16 rows of the paper network (357 doubles) are 45 KB. */
#define SCAN_ROWS 16

/* One pass over y (rows x cols doubles, C order), block by block so that each block is read
 * from memory once and is still in cache for the three uses:
 *   returns XXH64 (seed 0) of the rows * cols * 8 bytes of y (= els_xxh64 of the same bytes);
 *   ext (6 * cols), for the rows [0, cut) then the rows [cut, rows), three arrays of cols each:
 *     the column max and the column min of its non-NaN entries (-HUGE_VAL / +HUGE_VAL when
 *     there is none) and the column sum of (x - x): 0 when every entry is finite, NaN when one
 *     is not (an Inf or a NaN);
 *   take[r * ntake + i] = y[r * cols + idx[i]] for every row r (the caller checks
 *     0 <= idx[i] < cols).
 * cut must be <= rows. The loops have no data-dependent branch and vectorize (max/min/add per
 * column across a row). */
uint64_t els_scan(const double *y, size_t rows, size_t cols, size_t cut, const int32_t *idx,
                  size_t ntake, double *ext, double *take) {
    const unsigned char *base = (const unsigned char *)y;
    const unsigned char *p = base;
    size_t total = rows * cols * sizeof(double);
    size_t r0, r, j, i;
    uint64_t v[4];
    lanes_init(v);
    for (j = 0; j < cols; ++j) {
        ext[j] = -HUGE_VAL;
        ext[cols + j] = HUGE_VAL;
        ext[2 * cols + j] = 0;
        ext[3 * cols + j] = -HUGE_VAL;
        ext[4 * cols + j] = HUGE_VAL;
        ext[5 * cols + j] = 0;
    }
    for (r0 = 0; r0 < rows; r0 += SCAN_ROWS) {
        size_t r1 = r0 + SCAN_ROWS < rows ? r0 + SCAN_ROWS : rows;
        const unsigned char *block_end = base + r1 * cols * sizeof(double);
        size_t n = (size_t)(block_end - p) / 32;
        stripes(v, p, n);
        p += 32 * n;
        for (r = r0; r < r1; ++r) {
            const double *row = y + r * cols;
            double *hi = ext + (r < cut ? 0 : 3 * cols);
            double *lo = hi + cols;
            double *fin = lo + cols;
            for (j = 0; j < cols; ++j) {
                double x = row[j];
                hi[j] = x > hi[j] ? x : hi[j];
                lo[j] = x < lo[j] ? x : lo[j];
                fin[j] += x - x;
            }
            for (i = 0; i < ntake; ++i) take[r * ntake + i] = row[idx[i]];
        }
    }
    return finish(v, (uint64_t)total, p, base + total);
}
