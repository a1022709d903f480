"""runtime/csrc/scan.c (XXH64, seed 0) against the xxHash reference and a Python oracle.

The reference digests were computed with the `xxhash` package (the xxHash project's own C code),
``xxhash.xxh64(data, seed=0).hexdigest()``; the oracle below is written from the xxHash
specification (doc/xxhash_spec.md), independently of the C.
"""

from __future__ import annotations

import numpy as np
import pytest

from elsync.runtime import native
from elsync.runtime.campaign.evaluate import trajectory_hash
from elsync.runtime.scenario import load
from elsync.runtime.simulate import simulate

M = (1 << 64) - 1
P1, P2, P3, P4, P5 = (0x9E3779B185EBCA87, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9,
                      0x85EBCA77C2B2AE63, 0x27D4EB2F165667C5)


def _rotl(x: int, r: int) -> int:
    return ((x << r) | (x >> (64 - r))) & M


def _round(acc: int, lane: int) -> int:
    return (_rotl((acc + lane * P2) & M, 31) * P1) & M


def oracle(data: bytes) -> int:
    """XXH64 with seed 0 in plain Python (spec order: stripes, convergence, tail, avalanche)."""
    n, i = len(data), 0
    lane = lambda j: int.from_bytes(data[j:j + 8], "little")  # noqa: E731
    if n >= 32:
        v = [(P1 + P2) & M, P2, 0, (-P1) & M]
        while i + 32 <= n:
            v = [_round(v[k], lane(i + 8 * k)) for k in range(4)]
            i += 32
        h = (_rotl(v[0], 1) + _rotl(v[1], 7) + _rotl(v[2], 12) + _rotl(v[3], 18)) & M
        for x in v:
            h = (((h ^ _round(0, x)) * P1) + P4) & M
    else:
        h = P5
    h = (h + n) & M
    while i + 8 <= n:
        h = ((_rotl(h ^ _round(0, lane(i)), 27) * P1) + P4) & M
        i += 8
    if i + 4 <= n:
        h = ((_rotl(h ^ (int.from_bytes(data[i:i + 4], "little") * P1 & M), 23) * P2) + P3) & M
        i += 4
    while i < n:
        h = (_rotl(h ^ (data[i] * P5 & M), 11) * P1) & M
        i += 1
    h ^= h >> 33
    h = (h * P2) & M
    h ^= h >> 29
    h = (h * P3) & M
    return h ^ (h >> 32)


REFERENCE = {b"": 0xEF46DB3751D8E999, b"a": 0xD24EC4F1A98C6E5B, b"abc": 0x44BC2CF5AD770999,
             bytes(range(256)) * 3 + b"xyz": 0xE921A1B45BD779F8}


@pytest.fixture(scope="module")
def lib():
    return native.load("spacecraft")


@pytest.mark.parametrize("data", list(REFERENCE), ids=lambda d: f"{len(d)}B")
def test_digest_equals_the_xxhash_reference(lib, data: bytes) -> None:
    a = np.frombuffer(data, dtype=np.uint8)
    assert native.xxh64(lib, a) == REFERENCE[data]
    assert oracle(data) == REFERENCE[data]


def test_digest_equals_the_oracle_at_every_tail_length_and_alignment(lib) -> None:
    """Lengths 0..100 cover every stripe/8/4/1-byte tail combination; odd offsets read
    unaligned words; one flipped bit anywhere changes the digest."""
    rng = np.random.default_rng(7)
    buf = rng.integers(0, 256, size=140, dtype=np.uint8)
    for n in range(101):
        for off in (0, 1, 3):
            a = buf[off:off + n]
            assert native.xxh64(lib, a) == oracle(a.tobytes()), (n, off)
    x = rng.standard_normal(64)
    base = native.xxh64(lib, x)
    for k in (0, 17, 63):
        y = x.copy()
        y.view(np.uint64)[k] ^= np.uint64(1)      # last mantissa bit of one entry
        assert native.xxh64(lib, y) != base


def test_trajectory_hash_is_the_documented_composition(lib) -> None:
    """traj_xxh64 = XXH64 of the four little-endian digests of t, y, signals, peaks."""
    res = simulate(load("paper_mu1", {"output": {"t_final": 0.5}}))
    digests = [native.xxh64(lib, a) for a in (res.t, res.y, res.sig, res.peaks)]
    assert digests[0] == oracle(res.t.tobytes())      # the oracle on a small real array
    want = oracle(b"".join(d.to_bytes(8, "little") for d in digests))
    assert trajectory_hash(res) == f"{want:016x}"


def test_scan_equals_numpy_on_random_states_with_nonfinite_entries(lib) -> None:
    """els_scan (one blocked pass) against numpy: the digest equals XXH64 of y's bytes; over
    [0, cut) and [cut, K) the column max/min of the non-NaN entries equal numpy's (Inf stays, an
    empty or all-NaN range is -inf/+inf) and the finiteness sum is 0 exactly when the column is
    finite there; the gather equals y[:, idx]; row counts around the 16-row block and column
    counts that do and do not make whole 32-byte stripes."""
    rng = np.random.default_rng(11)
    for trial in range(60):
        K, D = int(rng.integers(0, 70)), int(rng.integers(1, 13))
        y = rng.standard_normal((K, D)) * rng.choice([1e-300, 1.0, 1e300])
        for _ in range(int(rng.integers(0, 3))):
            if K:
                y[rng.integers(K), rng.integers(D)] = rng.choice([np.nan, np.inf, -np.inf, -0.0])
        cut = int(rng.integers(0, K + 1))
        idx = rng.integers(0, D, size=int(rng.integers(0, 6)))
        h, ext, take = native.scan(lib, y, cut, idx)
        assert h == native.xxh64(lib, y) == oracle(y.tobytes()), trial
        for s, part in enumerate((y[:cut], y[cut:])):
            nan = np.isnan(part)
            hi = np.where(nan, -np.inf, part).max(axis=0, initial=-np.inf)
            lo = np.where(nan, np.inf, part).min(axis=0, initial=np.inf)
            np.testing.assert_array_equal(ext[s, 0], hi)
            np.testing.assert_array_equal(ext[s, 1], lo)
            np.testing.assert_array_equal(np.isfinite(ext[s, 2]), np.isfinite(part).all(axis=0))
            assert np.all(ext[s, 2][np.isfinite(ext[s, 2])] == 0)
        np.testing.assert_array_equal(take, y[:, idx])
    with pytest.raises(ValueError, match="columns out of range"):
        native.scan(lib, np.zeros((3, 2)), 1, np.array([2]))
