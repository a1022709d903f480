/* elsync runtime: XXH64 digest of a byte buffer (trajectory identity of a run).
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

/* XXH64 (seed 0) of len bytes at data. data may be NULL only when len == 0. */
uint64_t els_xxh64(const void *data, size_t len) {
    const unsigned char *p = (const unsigned char *)data;
    const unsigned char *end = p + len;
    uint64_t h;
    if (len >= 32) {
        uint64_t v1 = P1 + P2, v2 = P2, v3 = 0, v4 = 0 - P1;
        const unsigned char *limit = end - 32;
        do {
            v1 = round64(v1, read64(p));
            v2 = round64(v2, read64(p + 8));
            v3 = round64(v3, read64(p + 16));
            v4 = round64(v4, read64(p + 24));
            p += 32;
        } while (p <= limit);
        h = rotl(v1, 1) + rotl(v2, 7) + rotl(v3, 12) + rotl(v4, 18);
        h = merge(h, v1);
        h = merge(h, v2);
        h = merge(h, v3);
        h = merge(h, v4);
    } else {
        h = P5;
    }
    h += (uint64_t)len;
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
