"""wspd-tiles: pairs of pixel nodes and light nodes, one decision and shared shadow rays for a
whole pixel node (kernels/wspd_tiles.cl): the pixel tree of each image tile against the lit
tree of wspd-lit."""
from __future__ import annotations

import time

import numpy as np

from ..arrays import cone_cosines, float4, int_bits
from ..device import Device
from ..errors import UserError
from ..pixel_tree import TILE, PixelTree, build_pixel_tree
from . import ShadeInputs, ShadingMethod
from .lightcuts import DEFAULT_ERROR
from .wspd_lit import lit_tree_of

VSTACK = 32               # kernels/wspd_tiles.cl: pixel nodes pending in a visibility decision
MAX_TILE = 16             # kernels/wspd_tiles.cl: TILE_PIXELS = MAX_TILE^2


def pixel_tree_arrays(tree: PixelTree) -> dict[str, np.ndarray]:
    """The kernel's arrays: pix_nodes (m, 4, 4) float32 per node (lo, skip bits), (hi, start
    bits), (cone axis, arrays.cone_cosines of the half-angle; 1 for one pixel), (largest albedo,
    end bits); pix_corners (m, 8) int32 the extreme slots; tiles (k, 4) int32 (root, first slot,
    hit pixels, pixels); order (n,) int32."""
    leaf = tree.is_leaf
    nodes = np.stack([float4(tree.lo, int_bits(tree.skip)), float4(tree.hi, int_bits(tree.start)),
                      float4(tree.cone_axis, cone_cosines(tree.cone_angle, leaf)),
                      float4(tree.albedo, int_bits(tree.end))], axis=1)
    tiles = np.stack([tree.tile_root, tree.tile_start[:-1], tree.tile_hits,
                      np.diff(tree.tile_start)], axis=1).astype(np.int32)
    return {"pix_nodes": nodes, "pix_corners": tree.corners.astype(np.int32), "tiles": tiles,
            "order": tree.order.astype(np.int32)}


class WspdTiles(ShadingMethod):
    """Per image tile, a dual traversal of its pixel tree and the lit tree: pairs (P, L) whose
    bound holds for every pixel of P are accepted at error x the least estimate of P's pixels;
    the pixels of P share L's shadow rays (shared_visibility). Diagnostics (after a render):
    "estimate" (n_pixels,) float32 each pixel's estimate (luminance); with record_pairs = K > 0
    also "pairs" (n_tiles, K, 4) int32, each tile's first K final pairs (pixel node, light node,
    1 accepted / 0 dropped, bound as float32 bits; -1 past the end) and "pair_count" (n_tiles,)
    int32 their number (more than K: the record is partial). Node ids are those of self.tree and
    self.pixel_tree."""
    name = "wspd-tiles"
    kernel_files = ("wspd_tiles.cl",)

    def __init__(self, error: float = DEFAULT_ERROR, seed: int = 0, tile: int = TILE,
                 shared_visibility: bool = True, record_pairs: int = 0):
        """tile: pixels along a tile's side; shared_visibility: False traces every pixel's own
        ray for every accepted pair; record_pairs: pairs of each tile kept for diagnostics()."""
        if not (np.isfinite(error) and error >= 0):
            raise UserError(f"--error must be a finite number >= 0, got {error}")
        if not 1 <= int(tile) <= MAX_TILE:
            raise UserError(f"--tile must be between 1 and {MAX_TILE} pixels, got {tile}")
        self.error, self.seed, self.tile = float(error), seed, int(tile)
        self.shared_visibility, self.record_pairs = bool(shared_visibility), int(record_pairs)
        self.tree = self._vpls = self.pixel_tree = None
        self.state: dict = {}          # per device
        self._diagnostics: dict[str, np.ndarray] = {}

    def pixel_groups(self, gbuf):
        """The pixel tree of this G-buffer; the groups are its tiles."""
        t0 = time.perf_counter()
        self.pixel_tree = build_pixel_tree(gbuf.pos, gbuf.normal, gbuf.albedo, gbuf.width,
                                           gbuf.height, self.tile)
        self._pixel_build_s = time.perf_counter() - t0
        o = self.pixel_tree.order
        self.pixel_arrays = {**pixel_tree_arrays(self.pixel_tree), "s_pos": gbuf.pos[o],
                             "s_normal": gbuf.normal[o], "s_albedo": gbuf.albedo[o]}
        self.state, self._diagnostics = {}, {}
        return self.pixel_tree.order, self.pixel_tree.tile_start

    def build(self, device: Device, vpls) -> dict:
        """The lit tree once per VPL set; this device's copies of it, of the VPLs in slot order
        and of the pixel tree."""
        if self.pixel_tree is None:
            raise RuntimeError("wspd-tiles builds its pixel tree from the G-buffer first "
                               "(pixel_groups)")
        if self.tree is None or self._vpls is not vpls:
            self.tree, self.lit_arrays, self._build_s = lit_tree_of(vpls, self.seed)
            self._vpls = vpls
        pt = self.pixel_tree
        if pt.depth.max(initial=0) + 1 >= VSTACK:
            raise ValueError(f"pixel tree of depth {pt.depth.max()} for a visibility stack of "
                             f"{VSTACK}")
        arrays = {**self.lit_arrays, **self.pixel_arrays}
        n = len(pt.order)
        nbytes = sum(a.nbytes for a in arrays.values()) + 4 * len(pt) + 28 * n
        device.check_fits(nbytes, max(a.nbytes for a in arrays.values()), "the wspd-tiles trees")
        self.state[device] = {"buffers": {k: device.to_device(a) for k, a in arrays.items()},
                              "tau": device.empty(4 * len(pt)), "stack": None,
                              "slot_sums": device.empty(16 * n), "slot_u": device.empty(4 * n),
                              "slot_counts": device.empty(8 * n),
                              "estimate": device.empty(4 * len(pt.order)),
                              "record": device.empty(16 * pt.n_tiles * self.record_pairs),
                              "pair_count": device.empty(4 * pt.n_tiles)}
        self.stack_size = int(pt.depth.max(initial=0) + self.tree.depth.max() + 2)
        return {"error": self.error, "tile": self.tile,
                "shared_visibility": self.shared_visibility,
                "host_build_s": self._build_s + self._pixel_build_s,
                "lit_tree_build_s": self._build_s, "pixel_tree_build_s": self._pixel_build_s,
                "lit_tree_nodes": len(self.tree), "pixel_tree_nodes": len(pt),
                "tiles": pt.n_tiles, "trees_bytes": int(nbytes)}

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(min(n_vpls, 200))

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        st = self.state[device]
        need = count * self.stack_size * 8
        if st["stack"] is None or st["stack"].size < need:
            st["stack"] = device.empty(need)
        args = {k: v for k, v in inputs.kernel_args(offset).items()
                if k not in ("n_pixels", "g_pos", "g_normal", "g_albedo")}
        slots = {k: st[k] for k in ("tau", "estimate", "slot_sums", "slot_u", "slot_counts",
                                    "stack")}
        kernel = device.programs.kernel("wspd_tiles.cl", "shade_wspd_tiles")
        return kernel(device.queue, (count,), **args, n_tiles=self.pixel_tree.n_tiles,
                      **st["buffers"], top_size=len(self.tree.top), error=self.error,
                      shared_visibility=int(self.shared_visibility), **slots,
                      stack_size=self.stack_size,
                      record=st["record"], pair_count=st["pair_count"],
                      record_capacity=self.record_pairs)

    def finish(self, device: Device, n_pixels: int, owned: np.ndarray) -> dict:
        st, d, pt = self.state[device], self._diagnostics, self.pixel_tree
        if len(d.get("estimate", ())) != n_pixels:
            d["estimate"] = np.zeros(n_pixels, np.float32)
            if self.record_pairs:
                d["pairs"] = np.full((pt.n_tiles, self.record_pairs, 4), -1, np.int32)
                d["pair_count"] = np.zeros(pt.n_tiles, np.int32)
        d["estimate"][owned] = device.from_device(st["estimate"], np.float32, n_pixels)[owned]
        if self.record_pairs:
            mine = owned[pt.order[pt.tile_start[:-1]]]      # a tile's pixels share one device
            count = device.from_device(st["pair_count"], np.int32, pt.n_tiles)
            pairs = device.from_device(st["record"], np.int32,
                                       (pt.n_tiles, self.record_pairs, 4))
            k = np.arange(self.record_pairs)
            pairs[k[None, :] >= count[:, None]] = -1
            d["pairs"][mine], d["pair_count"][mine] = pairs[mine], count[mine]
        return {}

    def diagnostics(self) -> dict[str, np.ndarray]:
        return dict(self._diagnostics)
