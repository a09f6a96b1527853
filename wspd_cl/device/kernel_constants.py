"""Every constant and record layout the host shares with the kernels, defined once.

Each is passed to every kernel build as ``-DNAME=value`` (`build_defines`), and the kernels that
use one refuse to build without it (``#ifndef NAME #error``), so the two sides cannot drift
apart. Record sizes are checked at build time too: a kernel declares its struct and asserts
``sizeof`` against the size given here (a negative array size otherwise), and the host sizes
its scratch buffers from the same number."""
from __future__ import annotations

# kernels/include/bvh.h: the traversal stack. The BVH has at most BVH_MAX_DEPTH binary levels; an
# entry's inner lanes lie at least one binary level below it, so at most BVH_MAX_DEPTH entry
# levels, each leaving at most BVH_WIDTH - 1 children on the stack, plus the root.
BVH_WIDTH = 4                 # children per entry, and triangles per leaf packet
BVH_MAX_DEPTH = 60
BVH_STACK_SIZE = 1 + (BVH_WIDTH - 1) * BVH_MAX_DEPTH

# kernels/lightcuts.cl: one entry of a pixel's cut heap (CutEntry: float4 estimate, int node,
# int visible, padded to the float4's alignment).
CUT_ENTRY_BYTES = 32

# kernels/wspd_lit.cl: one entry of a pixel's coarse cut (Entry: int4).
LIT_ENTRY_BYTES = 16

# kernels/wspd_tiles.cl: the largest tile side (a tile's per-pixel scratch lives in private
# memory, MAX_TILE^2 entries) and the pixel nodes pending in one visibility decision (more than
# the depth of a tile's pixel tree).
MAX_TILE = 16
VSTACK = 32

# kernels/ploc.cl: the neighbours on each side a cluster of the device-built light tree looks
# at for its cheapest partner (lightcuts_tree.build_light_tree's window; its costs array holds
# PLOC_WINDOW floats per cluster).
PLOC_WINDOW = 8

# kernels/primary.cl: the stream of the gather points' jitter (kernels/include/rng.h; gbuffer.py draws the
# same numbers in numpy).
RNG_STREAM_CAMERA = 0x43414D52      # 'CAMR'

# kernels/slc.cl: one entry of a shading point's cut (SlcEntry: float priority, int node), and
# the stream of its draws down the light tree (kernels/include/rng.h).
SLC_ENTRY_BYTES = 8
RNG_STREAM_SLC = 0x534C4331         # 'SLC1'

# kernels/include/surface.h: float4 rows of a triangle's surface record (wspd_cl/tracing/packed_scene.py), the
# specular bounces a camera ray or light path follows at most, and the stream of glass's
# Fresnel choices.
SURFACE_ROWS = 6
MAX_SPECULAR_DEPTH = 8
RNG_STREAM_SPECULAR = 0x53504543    # 'SPEC'

SHARED = {"BVH_STACK_SIZE": BVH_STACK_SIZE, "CUT_ENTRY_BYTES": CUT_ENTRY_BYTES,
          "LIT_ENTRY_BYTES": LIT_ENTRY_BYTES, "MAX_TILE": MAX_TILE, "VSTACK": VSTACK,
          "PLOC_WINDOW": PLOC_WINDOW, "RNG_STREAM_CAMERA": RNG_STREAM_CAMERA,
          "SLC_ENTRY_BYTES": SLC_ENTRY_BYTES, "RNG_STREAM_SLC": RNG_STREAM_SLC,
          "SURFACE_ROWS": SURFACE_ROWS, "MAX_SPECULAR_DEPTH": MAX_SPECULAR_DEPTH,
          "RNG_STREAM_SPECULAR": RNG_STREAM_SPECULAR}


def build_defines() -> list[str]:
    """The -D options of every kernel build."""
    return [f"-D{name}={value}" for name, value in SHARED.items()]
