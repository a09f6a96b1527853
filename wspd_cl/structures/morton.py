"""Morton (Z-order) codes: 21 bits per axis interleaved into 63-bit unsigned integers."""
from __future__ import annotations

import numpy as np

BITS = 21


def _spread(x: np.ndarray) -> np.ndarray:
    """Insert two zero bits after each of the low 21 bits of uint64 x."""
    x = x & np.uint64(0x1FFFFF)
    for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                        (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def quantise(points: np.ndarray, bits: int = BITS) -> np.ndarray:
    """(n, 3) points -> (n, 3) uint64 cell coordinates in [0, 2^bits) of their bounding cube."""
    p = np.asarray(points, dtype=np.float64)
    lo = p.min(axis=0)
    size = float((p.max(axis=0) - lo).max())
    scale = (1 << bits) / size if size > 0 else 0.0
    q = np.floor((p - lo) * scale).astype(np.int64)
    return np.clip(q, 0, (1 << bits) - 1).astype(np.uint64)


def morton_codes(points: np.ndarray, bits: int = BITS) -> np.ndarray:
    """(n,) uint64 codes of (n, 3) points at bits (<= 21) per axis; x takes the highest bit of
    each octal digit."""
    q = quantise(points, bits)
    return (_spread(q[:, 0]) << np.uint64(2)) | (_spread(q[:, 1]) << np.uint64(1)) | _spread(q[:, 2])


def highest_bit(x: np.ndarray) -> np.ndarray:
    """(n,) int64 index of the highest set bit of nonzero uint64 values (exact)."""
    y = x.astype(np.uint64).copy()
    h = np.zeros(len(y), dtype=np.int64)
    for s in (32, 16, 8, 4, 2, 1):
        big = (y >> np.uint64(s)) != 0
        h += s * big
        y = np.where(big, y >> np.uint64(s), y)
    return h


def common_levels(codes: np.ndarray) -> np.ndarray:
    """(n - 1,) octree levels (0 = root cell, 21 = finest cell) shared by sorted neighbours."""
    x = codes[1:] ^ codes[:-1]
    out = np.full(len(x), BITS, dtype=np.int64)
    nz = x != 0
    out[nz] = (3 * BITS - 1 - highest_bit(x[nz])) // 3
    return out
