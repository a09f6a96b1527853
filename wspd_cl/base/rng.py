"""The kernels' counter-based random numbers (kernels/include/rng.h: Philox4x32-10 of Random123) in
numpy, for the host sides that must draw what a kernel draws (the gather points' jitter)."""
from __future__ import annotations

import numpy as np

_M = (np.uint64(0xD2511F53), np.uint64(0xCD9E8D57))     # Random123's Philox4x32 multipliers
_W = (0x9E3779B9, 0xBB67AE85)                            # and key increments
_LOW = np.uint64(0xFFFFFFFF)


def philox4x32(counter: np.ndarray, key: tuple[int, int]) -> np.ndarray:
    """Philox4x32-10 of (n, 4) uint32 counters under the 2-word key: (n, 4) uint32."""
    c = [np.asarray(counter[:, i], np.uint64) for i in range(4)]
    k0, k1 = int(key[0]) & 0xFFFFFFFF, int(key[1]) & 0xFFFFFFFF
    for r in range(10):
        if r:
            k0, k1 = (k0 + _W[0]) & 0xFFFFFFFF, (k1 + _W[1]) & 0xFFFFFFFF
        p0, p1 = _M[0] * c[0], _M[1] * c[2]
        c = [(p1 >> np.uint64(32)) ^ c[1] ^ np.uint64(k0), p1 & _LOW,
             (p0 >> np.uint64(32)) ^ c[3] ^ np.uint64(k1), p0 & _LOW]
    return np.stack(c, axis=1).astype(np.uint32)


def uniform4(seed: int, stream: int, index: np.ndarray, step: int = 0, dim: int = 0) -> np.ndarray:
    """kernels/include/rng.h's uniform4 for each of index ((n,) uint32): (n, 4) float32 in [0, 1)."""
    index = np.asarray(index, np.uint32)
    counter = np.stack([index, np.full_like(index, step), np.full_like(index, dim),
                        np.full_like(index, 0x9E3779B9)], axis=1)
    return ((philox4x32(counter, (seed, stream)) >> 8).astype(np.float32)
            * np.float32(1.0 / 16777216.0))
