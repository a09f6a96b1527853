"""Host-side array conventions shared by the structures and the kernels.

The kernels read every per-item record as float4 (xyz + w); integers that ride in a float4's w
(child indices, representative VPLs) are stored as their int32 bit pattern, read back in OpenCL
with `as_int`. Colours are linear RGB; LUMINANCE weighs them into one number wherever the code
needs a scalar intensity (representatives drawn ∝ luminance, error bounds, image metrics)."""
from __future__ import annotations

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])   # Rec. 709 weights, used throughout
CONE_MARGIN = 2e-3     # radians a normal cone is widened by for the kernels' float32 bounds


def float4(xyz: np.ndarray, w: np.ndarray | float = 0.0) -> np.ndarray:
    """(n, 3) and (n,) (or a scalar) -> (n, 4) float32, xyz + w."""
    out = np.zeros((len(xyz), 4), dtype=np.float32)
    out[:, :3] = xyz
    out[:, 3] = w
    return out


def padded4(a: np.ndarray) -> np.ndarray:
    """(n, 3) -> (n, 4) float32 with w = 0."""
    return float4(a)


def int_bits(ints: np.ndarray) -> np.ndarray:
    """(n,) integers -> (n,) float32 holding their int32 bit patterns (for a float4's w)."""
    return np.asarray(ints).astype(np.int32).view(np.float32)


def cone_cosines(angle: np.ndarray, exact: np.ndarray) -> np.ndarray:
    """(m,) normal-cone half-angles (radians, >= pi: no bound) -> the cosines the kernels' bounds
    read (kernels/include/bounds.h): of the angle widened by CONE_MARGIN, -1 from pi on, and exactly 1
    where exact (nodes of one position and one normal, which need no bound)."""
    a = np.asarray(angle, dtype=np.float64)
    out = np.where(a >= np.pi, -1.0, np.cos(np.minimum(a + CONE_MARGIN, np.pi)))
    return np.where(exact, 1.0, out)
