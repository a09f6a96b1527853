"""The pixel tree of wspd-tiles: per image tile, a binary tree over the tile's shading points.

The image is cut into square tiles (TILE x TILE pixels); a tile's pixels that see a surface are
split first by normal bucket (the dominant axis of the normal, as wspd_lit_tree.normal_buckets), then
k-d style at the median of the node box's longest axis, down to single pixels. So a node never
mixes a wall and a floor, and a depth jump inside a tile (the box's longest axis then runs along
the view) separates the near and far pixels at the first split below the buckets.

Pixels are stored in `order`: tile by tile, each tile's hit pixels first (in leaf order), then
its pixels that miss every surface. Nodes are stored tile by tile in depth-first preorder: the
subtree of node x is [x, skip[x]), its left child is x + 1 and its right child skip[x + 1], and
node x covers the pixels order[start[x]:end[x]].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.arrays import cone_cosines, float4, int_bits
from .wspd_lit_tree import normal_buckets
from .node_ranges import normal_cones, reduce_ranges

TILE = 8                      # pixels along a tile's side


@dataclass
class PixelTree:
    """k tiles, m nodes over n pixels.

    order: (n,) int64 the pixel (row-major id) of each slot; tile_start: (k + 1,) int64, tile t
           holds slots [tile_start[t], tile_start[t + 1]), its tile_hits[t] hit pixels first
    tile_hits: (k,) int64; tile_root: (k,) int64 the root node of the tile (-1: no hit pixel)
    start, end: (m,) int64 the slots of each node; skip: (m,) int64 the node after x's subtree;
           depth: (m,) int64 (0 at a tile's root)
    lo, hi: (m, 3) float64 box of the positions; albedo: (m, 3) float64 largest albedo per
           channel; cone_axis: (m, 3) unit mean normal; cone_angle: (m,) half-angle (radians)
           about it of the normals
    corners: (m, 8) int64 the slots of the node's pixels of least and greatest x, y, x + y and
           x - y (image coordinates): for a rectangle of pixels its four corners; a straight
           line across the node separates two vertices of the pixels' convex hull, and these are
           the hull's vertices extreme in 8 directions
    """
    order: np.ndarray
    tile_start: np.ndarray
    tile_hits: np.ndarray
    tile_root: np.ndarray
    start: np.ndarray
    end: np.ndarray
    skip: np.ndarray
    depth: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    albedo: np.ndarray
    cone_axis: np.ndarray
    cone_angle: np.ndarray
    corners: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def n_tiles(self) -> int:
        return len(self.tile_hits)

    @property
    def is_leaf(self) -> np.ndarray:
        return self.end - self.start == 1


def tile_count(width: int, height: int, tile: int) -> int:
    """The tiles of an image: tile x tile pixels each, cut by the image's right and bottom edges."""
    return -(-width // tile) * -(-height // tile)


def tile_of_pixels(width: int, height: int, tile: int, ids: np.ndarray | None = None) -> np.ndarray:
    """The tile of each pixel of ids (row-major pixel ids; default: every pixel), tiles numbered
    row-major: int64, ids' shape."""
    ids = np.arange(width * height) if ids is None else ids
    return (ids // width // tile) * -(-width // tile) + (ids % width) // tile


def tile_groups(width: int, height: int, tile: int) -> tuple[np.ndarray, np.ndarray]:
    """The tiles as pixel groups: (n,) int64 pixel ids tile by tile and (k + 1,) int64 the
    boundaries of each tile's ids (the pixel sets of the pixel tree's tiles)."""
    tile_of = tile_of_pixels(width, height, tile)
    k = tile_count(width, height, tile)
    return np.argsort(tile_of, kind="stable"), np.searchsorted(np.sort(tile_of), np.arange(k + 1))


def tile_node_counts(hit: np.ndarray, width: int, height: int, tile: int) -> np.ndarray:
    """(k,) int64 the nodes of each tile's pixel tree, from the (n,) bool hit pixels."""
    k = tile_count(width, height, tile)
    hits = np.bincount(tile_of_pixels(width, height, tile)[hit], minlength=k)
    return np.where(hits > 0, 2 * hits - 1, 0)


def build_pixel_tree(pos: np.ndarray, normal: np.ndarray, albedo: np.ndarray, width: int,
                     height: int, tile: int = TILE,
                     tiles: tuple[int, int] | None = None) -> PixelTree:
    """PixelTree over a G-buffer: (n, 4) float32 position (w = 1 on a hit), normal and albedo per
    pixel, row-major, n = width x height. tiles: (first, count) builds the trees of those tiles
    only (numbered from 0, slots from 0 at the first tile's first pixel): each tile's tree is
    the one the whole image's build gives it, its nodes renumbered by the nodes of the tiles
    before it."""
    n_image = width * height
    if len(pos) != n_image or tile < 1:
        raise ValueError(f"a G-buffer of {width}x{height} pixels and tile >= 1 expected")
    if tiles is None:
        ids, first, k = np.arange(n_image), 0, tile_count(width, height, tile)
    else:                 # the rows of pixels the tiles span, then those of the tiles
        first, k = int(tiles[0]), int(tiles[1])
        tiles_x = -(-width // tile)
        rows = (first // tiles_x * tile, min(((first + k - 1) // tiles_x + 1) * tile, height))
        ids = np.arange(rows[0] * width, rows[1] * width)
        of = tile_of_pixels(width, height, tile, ids)
        ids = ids[(of >= first) & (of < first + k)]
    tile_of = tile_of_pixels(width, height, tile, ids) - first
    n = len(ids)
    p = np.asarray(pos[ids, :3], np.float64)
    nrm = np.asarray(normal[ids, :3], np.float64)
    hit = pos[ids, 3] > 0.5
    # sorted by (tile, bucket), misses last in their tile (bucket 7): the key stays sorted
    key = tile_of * 8 + np.where(hit, normal_buckets(nrm), 7)
    order = np.argsort(key, kind="stable")
    key_sorted = key[order]
    tile_start = np.searchsorted(key_sorted, np.arange(k + 1) * 8)
    tile_hits = np.bincount(tile_of[hit], minlength=k)

    # the nodes level by level: (a, b) slot ranges, their preorder index and depth
    has = tile_hits > 0
    sizes = np.where(has, 2 * tile_hits - 1, 0)
    tile_root = np.where(has, np.cumsum(sizes) - sizes, -1)
    a, b = tile_start[:-1][has], (tile_start[:-1] + tile_hits)[has]
    pre = tile_root[has]
    levels = []
    depth = 0
    while len(a):
        levels.append((a, b, pre, np.full(len(a), depth)))
        inner = b - a >= 2
        a, b, pre = a[inner], b[inner], pre[inner]
        split = np.searchsorted(key_sorted, key_sorted[a], side="right")
        one_bucket = split >= b
        if one_bucket.any():
            _sort_by_longest_axis(order, p, a[one_bucket], b[one_bucket])
            split[one_bucket] = (a[one_bucket] + b[one_bucket]) // 2
        pre = np.r_[pre + 1, pre + 2 * (split - a)]      # the left child has 2 m_left - 1 nodes
        a, b = np.r_[a, split], np.r_[split, b]
        depth += 1
    if not levels:                                          # no tile sees a surface
        none, box = np.zeros(0, np.int64), np.zeros((0, 3))
        return PixelTree(order=ids[order], tile_start=tile_start, tile_hits=tile_hits,
                         tile_root=tile_root, start=none, end=none, skip=none, depth=none,
                         lo=box, hi=box, albedo=box, cone_axis=box, cone_angle=np.zeros(0),
                         corners=np.zeros((0, 8), np.int64))
    start, end, pre_idx, dep = (np.concatenate(c) for c in zip(*levels))
    at = np.argsort(pre_idx)
    start, end, dep = start[at], end[at], dep[at]
    skip = np.arange(len(start)) + 2 * (end - start) - 1

    sp, sn = p[order], nrm[order]
    lo = reduce_ranges(np.minimum, sp, start, end, dep)
    hi = reduce_ranges(np.maximum, sp, start, end, dep)
    order = ids[order]                                      # slots -> pixel ids of the image
    alb = reduce_ranges(np.maximum, np.asarray(albedo[:, :3], np.float64)[order], start, end, dep)
    axis, angle = normal_cones(sn, start, end, dep)
    leaf = end - start == 1
    axis[leaf], angle[leaf] = sn[start[leaf]], 0.0
    # the extreme pixels along the image diagonals: (value, slot) as one key, least value first
    x, y = order % width, order // width
    slot = np.arange(n)
    values = (x, width - x, y, height - y, x + y, width + height - x - y, x - y + height,
              width - x + y)
    corners = np.stack([reduce_ranges(np.minimum, v * n + slot, start, end, dep) % n
                        for v in values], axis=1)
    return PixelTree(order=order, tile_start=tile_start, tile_hits=tile_hits,
                     tile_root=tile_root, start=start, end=end, skip=skip, depth=dep, lo=lo,
                     hi=hi, albedo=alb, cone_axis=axis, cone_angle=angle, corners=corners)


def _sort_by_longest_axis(order: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Sorts each slot range [a, b) of order (in place) by the pixels' coordinate along the
    longest axis of the range's box."""
    lengths = b - a
    node = np.repeat(np.arange(len(a)), lengths)
    slots = np.repeat(a - np.r_[0, np.cumsum(lengths)[:-1]], lengths) + np.arange(lengths.sum())
    pts = p[order[slots]]
    idx = np.r_[0, np.cumsum(lengths)[:-1]]
    extent = np.maximum.reduceat(pts, idx, axis=0) - np.minimum.reduceat(pts, idx, axis=0)
    coord = pts[np.arange(len(slots)), np.argmax(extent, axis=1)[node]]
    arranged = np.lexsort((coord, node))
    order[slots] = order[slots[arranged]]


def pixel_tree_arrays(tree: PixelTree) -> dict[str, np.ndarray]:
    """The kernel's arrays (kernels/wspd_tiles.cl): pix_nodes (m, 4, 4) float32 per node (lo, skip
    bits), (hi, start bits), (cone axis, arrays.cone_cosines of the half-angle; 1 for one pixel),
    (largest albedo, end bits); pix_corners (m, 8) int32 the extreme slots; tiles (k, 4) int32
    (root, first slot, hit pixels, pixels); order (n,) int32."""
    leaf = tree.is_leaf
    nodes = np.stack([float4(tree.lo, int_bits(tree.skip)), float4(tree.hi, int_bits(tree.start)),
                      float4(tree.cone_axis, cone_cosines(tree.cone_angle, leaf)),
                      float4(tree.albedo, int_bits(tree.end))], axis=1)
    tiles = np.stack([tree.tile_root, tree.tile_start[:-1], tree.tile_hits,
                      np.diff(tree.tile_start)], axis=1).astype(np.int32)
    return {"pix_nodes": nodes, "pix_corners": tree.corners.astype(np.int32), "tiles": tiles,
            "order": tree.order.astype(np.int32)}
