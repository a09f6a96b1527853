"""The pixel trees of wspd-tiles built on the device that shades them (kernels/pixel_tree.cl),
from the G-buffer already there: the tree pixel_tree.build_pixel_tree gives a range of tiles
(the numpy reference), in the layout of pixel_tree_arrays, written straight into the arrays the
shading kernel reads.

Each tile's first slot and root node within the launch are prefix sums of per-tile counts,
taken here on the host from the G-buffer's hit mask (`launch_tiles`: a reshape and a sum over
the launch's rows of pixels): the host needs the launch's node count anyway before it enqueues
anything, to size the arrays and for the statistics, and a count on the device would have to be
read back (a wait) before the build could be sized. Only that table (16 bytes per tile) is
uploaded per launch."""
from __future__ import annotations

import numpy as np
import pyopencl as cl

from ..base.arrays import CONE_MARGIN
from ..device.opencl import Device, DeviceArray

NORMAL_BUCKETS = 6     # wspd_lit_tree.normal_buckets: the pixel tree splits them first

# The arrays of a launch's pixel tree (pixel_tree_arrays, plus the G-buffer in slot order), by
# kernel argument name: (what a row is, dtype, row shape).
TREE_ARRAYS = {"pix_nodes": ("node", np.float32, (4, 4)), "pix_corners": ("node", np.int32, (8,)),
               "tiles": ("tile", np.int32, (4,)), "order": ("slot", np.int32, ()),
               "s_pos": ("slot", np.float32, (4,)), "s_normal": ("slot", np.float32, (4,)),
               "s_albedo": ("slot", np.float32, (4,))}


def depth_bound(tile: int) -> int:
    """The greatest depth of a tile's pixel tree (tile x tile pixels): a root holding k normal
    buckets splits off one at a time, the i-th (from 0) at depth i + 1 and the last at depth
    k - 1, and median splits take a bucket of b pixels down ceil(log2 b) more levels, so at most
    NORMAL_BUCKETS - 1 + ceil(log2(tile^2))."""
    return NORMAL_BUCKETS - 1 + (tile * tile - 1).bit_length()


def launch_tiles(hit: np.ndarray, width: int, height: int, tile: int, first: int,
                 count: int) -> np.ndarray:
    """(count, 4) int32 per tile of [first, first + count): (root node or -1, first slot, hit
    pixels, pixels), nodes and slots numbered from the first tile's: pixel_tree_arrays' "tiles"
    of build_pixel_tree(..., tiles=(first, count)), from the (n,) bool hit pixels (row-major)
    alone."""
    tiles_x = -(-width // tile)
    row0 = first // tiles_x * tile
    row1 = min(((first + count - 1) // tiles_x + 1) * tile, height)
    grid = np.zeros((-(-(row1 - row0) // tile) * tile, tiles_x * tile), bool)
    grid[:row1 - row0, :width] = hit[row0 * width:row1 * width].reshape(-1, width)
    per_tile = grid.reshape(-1, tile, tiles_x, tile).sum(axis=(1, 3), dtype=np.int64).ravel()
    skip = first - row0 // tile * tiles_x
    hits = per_tile[skip:skip + count]
    t = np.arange(first, first + count)
    pixels = (np.minimum(tile, width - t % tiles_x * tile)
              * np.minimum(tile, height - t // tiles_x * tile))
    nodes = np.where(hits > 0, 2 * hits - 1, 0)
    root = np.where(hits > 0, np.cumsum(nodes) - nodes, -1)
    return np.stack([root, np.cumsum(pixels) - pixels, hits, pixels], axis=1).astype(np.int32)


def tree_rows(table: np.ndarray) -> dict[str, int]:
    """The rows of each kind of a launch's tree arrays ("node", "slot", "tile"), from its
    launch_tiles table."""
    hits, pixels = table[:, 2].astype(np.int64), table[:, 3].astype(np.int64)
    return {"node": int(np.where(hits > 0, 2 * hits - 1, 0).sum()), "slot": int(pixels.sum()),
            "tile": len(table)}


def enqueue_pixel_trees(device: Device, g_arrays: dict[str, DeviceArray], width: int,
                        height: int, tile: int, first: int, count: int,
                        arrays: dict[str, DeviceArray]) -> cl.Event:
    """Build the trees of tiles [first, first + count) of the width x height G-buffer g_arrays
    (g_pos, g_normal, g_albedo on device) into arrays (TREE_ARRAYS by name, "tiles" holding the
    launch_tiles table, the others at least tree_rows rows); the kernel's event."""
    kernel = device.programs.kernel("pixel_tree.cl", "build_pixel_trees")
    return kernel(device.queue, (count,), first_tile=first, n_tiles=count, width=width,
                  height=height, tile=tile, g_pos=g_arrays["g_pos"],
                  g_normal=g_arrays["g_normal"], g_albedo=g_arrays["g_albedo"],
                  margin=double_floats(np.cos(CONE_MARGIN), np.sin(CONE_MARGIN)),
                  **arrays)


def double_floats(*values: float) -> np.ndarray:
    """float64 values as double-floats (the nearest float32 and the float32 of the rest), for
    the kernel: (2 x len(values),) float32."""
    hi = np.asarray(values, np.float64).astype(np.float32)
    lo = (np.asarray(values, np.float64) - hi).astype(np.float32)
    return np.stack([hi, lo], axis=1).ravel()
