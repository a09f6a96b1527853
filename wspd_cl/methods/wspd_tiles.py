"""wspd-tiles: pairs of pixel nodes and light nodes, one decision and shared shadow rays for a
whole pixel node (kernels/wspd_tiles.cl): the pixel tree of each image tile against the lit
tree of wspd-lit. The lit tree is the structure of a VPL set; the pixel trees are built per
launch, of the launch's tiles, from the G-buffer of the device that shades them."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..device.opencl import array_bytes, event_seconds
from ..structures.pixel_tree_kernels import (TREE_ARRAYS, depth_bound, enqueue_pixel_trees,
                                             launch_tiles, tree_rows)
from ..device.kernel_constants import MAX_TILE, VSTACK
from ..structures.light_trees_on_device import lit_tree_of, prepare_tree_build
from ..structures.pixel_tree import (TILE, build_pixel_tree, pixel_tree_arrays, tile_groups,
                                     tile_node_counts)
from .params import Param
from .base import (ERROR, TREE_BUILD, Batch, Output, ShadeInputs, ShadingMethod, Structure,
                   arrays_bytes, tree_build_device)

RAYS_PER_PIXEL_CAP = 200
# The kernel's scratch per slot of a launch's pixels (dtype, row), by argument name; tau: one
# float per pixel node; stack: int2 entries (pixel node, light node) per tile.
SLOT_SCRATCH = {"slot_sums": (np.float32, (4,)), "slot_u": (np.float32, ()),
                "slot_counts": (np.uint32, (2,))}
SLOT_BYTES = sum(np.dtype(d).itemsize * int(np.prod(r)) for d, r in SLOT_SCRATCH.values())


@dataclass(frozen=True)
class WspdTiles(ShadingMethod):
    """Per image tile, a dual traversal of its pixel tree and the lit tree: pairs (P, L) whose
    bound holds for every pixel of P are accepted at error x the least estimate of P's pixels;
    the pixels of P share L's shadow rays (shared_visibility); "pixels" are gather points
    (gbuffer.py: the pixels at spp 1). tile: gather points along a tile's side;
    shared_visibility: False traces every pixel's own ray for every accepted pair;
    check_spacing: with shared visibility, a node of m gather points also traces m // S rays
    from pixels drawn inside it (stratified over its slots) before its pixels share a decision
    (0: its 8 extreme pixels only); corrections: how many times a tile's image pass may run
    again, with the estimates of the pixels that received a pair whose bound exceeds 1.25 x
    error x their value lowered to that value (0: never);
    record_pairs: pairs of each tile kept as a diagnostic; tree_build: where the lit tree is
    built (base.TREE_BUILDS); pixel_tree: where each launch builds its tiles' pixel trees,
    "device" (kernels/pixel_tree.cl, on the device that shades them, from its G-buffer) or
    "numpy" (pixel_tree.build_pixel_tree on the host, uploaded: the reference, the same trees);
    None (the default): as tree_build.

    Diagnostics: "estimate" (n_pixels,) float32 each pixel's estimate (luminance); with
    record_pairs = K > 0 also "pairs" (n_tiles, K, 4) int32, each tile's first K final pairs
    (pixel node, light node, 1 accepted / 0 dropped, bound as float32 bits; -1 past the end)
    and "pair_count" (n_tiles,) int32 their number (more than K: the record is partial). Light
    node ids are those of the structure's tree, pixel node ids those of the whole image's
    pixel tree (pixel_tree.build_pixel_tree of the G-buffer)."""
    error: float = ERROR.field()
    seed: int = 0
    tile: int = Param("tile", TILE, "gather points (pixels at --spp 1) along the side of a tile "
                      "of the image, {lo} to {hi} (default: {default})", lo=1, hi=MAX_TILE,
                      must="must be between {lo} and {hi} pixels", metavar="T").field()
    shared_visibility: bool = Param("shared_visibility", True, "every pixel traces its own "
                                    "shadow ray for every light cluster it receives, instead of "
                                    "sharing a few rays per pixel node",
                                    flag="--no-shared-visibility").field()
    # check_spacing, corrections: docs/wspd-tiles.md measures them
    check_spacing: int = Param("check_spacing", 8, "with shared visibility, one more shadow ray "
                               "per S gather points of a pixel node, drawn inside it, before its "
                               "pixels share the representative's visibility; 0: only its "
                               "extreme pixels (default: {default})", lo=0,
                               must="must be {lo} or more", metavar="S").field()
    corrections: int = Param("corrections", 0, "times a tile's image pass may run again where "
                             "a pixel received a light cluster whose bound exceeds 1.25 x "
                             "--error x the pixel's value, its estimate lowered to that value; "
                             "0: never (default: {default})", lo=0, must="must be {lo} or more",
                             metavar="K").field()
    record_pairs: int = Param("record_pairs", 0, "pairs of each tile kept as a diagnostic",
                              lo=0).field()
    tree_build: str = TREE_BUILD.field()
    pixel_tree: str | None = Param("pixel_tree", None, "where each launch builds its tiles' "
                                   "pixel trees (None: as tree_build)").field()
    name = "wspd-tiles"
    kernel_files = ("wspd_tiles.cl", "pixel_tree.cl")

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "pixel_tree", TREE_BUILD.checked(
            self.tree_build if self.pixel_tree is None else self.pixel_tree))

    def build(self, vpls, device=None) -> Structure:
        tree, arrays, stats = lit_tree_of(vpls, self.seed,
                                          tree_build_device(self.tree_build, device))
        nbytes = arrays_bytes(arrays)
        return Structure(arrays, {"top_size": len(tree.top), "lit_depth": int(tree.depth.max())},
                         {"error": self.error, "tile": self.tile,
                          "shared_visibility": self.shared_visibility,
                          "check_spacing": self.check_spacing,
                          "corrections": self.corrections, **stats,
                          "pixel_tree_build_s": 0.0,
                          "lit_tree_nodes": len(tree), "pixel_tree_nodes": 0, "tiles": 0,
                          "trees_bytes": int(nbytes)}, tree, "the lit tree")

    def prepare(self, device) -> None:
        if self.tree_build == "device":
            prepare_tree_build(device)

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(min(n_vpls, RAYS_PER_PIXEL_CAP))

    def groups(self, width: int, height: int):
        """The image's tiles."""
        return tile_groups(width, height, self.tile)

    def batch(self, structure: Structure, gbuf, offset: int, count: int) -> Batch:
        """The launch of tiles [offset, offset + count). pixel_tree "device": the table of their
        first slots and root nodes (pixel_tree_kernels.launch_tiles, from the hit mask), from
        which enqueue builds their pixel trees on the shading device; "numpy": their pixel trees
        built here and their shading points in slot order, which enqueue uploads. The counts it
        adds to the render's statistics: the pixel trees' nodes, tiles and bytes, and their
        build seconds (numpy: host seconds here; device: the kernel's, which read_rows adds).
        Built while the render shades: the seconds are in render_s, not in structure_build_s
        (the lit tree's, once per VPL set)."""
        stats = {}
        if self.pixel_tree == "numpy":
            t0 = time.perf_counter()
            pt = build_pixel_tree(gbuf.pos, gbuf.normal, gbuf.albedo, gbuf.width, gbuf.height,
                                  self.tile, tiles=(offset, count))
            o = pt.order
            arrays = {**pixel_tree_arrays(pt), "s_pos": gbuf.pos[o], "s_normal": gbuf.normal[o],
                      "s_albedo": gbuf.albedo[o]}
            stats["pixel_tree_build_s"] = time.perf_counter() - t0
            depth = int(pt.depth.max(initial=0))
            rows = {"node": len(pt), "slot": len(o), "tile": count}
        else:
            arrays = {"tiles": launch_tiles(gbuf.hit, gbuf.width, gbuf.height, self.tile, offset,
                                            count)}
            depth = depth_bound(self.tile)
            rows = tree_rows(arrays["tiles"])
        if depth + 1 >= VSTACK:
            raise ValueError(f"pixel tree of depth {depth} for a visibility stack of {VSTACK}")
        info = {"slots": rows["slot"], "nodes": rows["node"]}
        if self.record_pairs:      # pixel node ids of the whole image's tree
            info["node_base"] = int(tile_node_counts(gbuf.hit, gbuf.width, gbuf.height,
                                                     self.tile)[:offset].sum())
        scratch_bytes = 4 * rows["node"] + SLOT_BYTES * rows["slot"]
        tree_bytes = sum(array_bytes(dtype, rows[kind], row)
                         for kind, dtype, row in TREE_ARRAYS.values())
        stack_size = depth + structure.params["lit_depth"] + 2
        return Batch(arrays, {"n_tiles": count, "stack_size": stack_size},
                     {**stats, "pixel_tree_nodes": rows["node"], "tiles": count,
                      "trees_bytes": int(tree_bytes + scratch_bytes)}, info)

    def outputs(self, n_pixels: int) -> dict[str, Output]:
        return {"estimate": Output(np.float32),
                "record": Output(np.int32, (self.record_pairs, 4), per="group"),
                "pair_count": Output(np.int32, per="group")}

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch: Batch, offset: int,
                count: int):
        device, slots, stack_size = inputs.device, batch.info["slots"], batch.params["stack_size"]
        scratch = {k: inputs.scratch(k, dtype, slots, row) for k, (dtype, row) in SLOT_SCRATCH.items()}
        scratch["tau"] = inputs.scratch("tau", np.float32, batch.info["nodes"])
        scratch["stack"] = inputs.scratch("stack", np.int32, count * stack_size, (2,))
        if self.pixel_tree == "device":     # the trees into scratch arrays, then the shading
            rows = {"node": batch.info["nodes"], "slot": slots}
            arrays = {k: inputs.scratch(k, dtype, rows[kind], row)
                      for k, (kind, dtype, row) in TREE_ARRAYS.items() if kind != "tile"}
            arrays["tiles"] = device.upload(batch.arrays["tiles"])
            gbuf = inputs.gbuf
            batch.info["tree_event"] = enqueue_pixel_trees(device, inputs.g_arrays, gbuf.width,
                                                           gbuf.height, self.tile, offset, count,
                                                           arrays)
        else:
            arrays = {k: device.upload(a) for k, a in batch.arrays.items()}
        args = {k: v for k, v in inputs.kernel_args(0).items()
                if k not in ("n_pixels", "g_pos", "g_normal", "g_albedo")}
        kernel = device.programs.kernel("wspd_tiles.cl", "shade_wspd_tiles")
        cols, rows = inputs.gbuf.sample_grid
        return kernel(device.queue, (count,), **args, **arrays, **batch.params,
                      **inputs.structure, top_size=structure.params["top_size"], error=self.error,
                      grid_width=inputs.gbuf.width, gather_cols=cols, gather_rows=rows,
                      shared_visibility=int(self.shared_visibility),
                      check_spacing=self.check_spacing, corrections=self.corrections,
                      **scratch,
                      **inputs.outputs, record_capacity=self.record_pairs)

    def read_rows(self, rows, structure, batch, offset, count):
        per_tile = {}
        if self.record_pairs:
            n_pairs, pairs = rows["pair_count"], rows["record"].copy()
            pairs[:, :, 0] += batch.info["node_base"]
            k = np.arange(self.record_pairs)
            pairs[k[None, :] >= n_pairs[:, None]] = -1
            per_tile = {"pairs": pairs, "pair_count": n_pairs}
        counts = {}
        if "tree_event" in batch.info:        # the device's pixel trees: their kernel seconds
            counts["pixel_tree_build_s"] = event_seconds([batch.info.pop("tree_event")])
        return {"estimate": rows["estimate"]}, per_tile, counts
