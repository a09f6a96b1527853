"""Lightcuts (Walter et al. 2005): error-bounded cuts through an agglomerative light tree."""
from __future__ import annotations

import time

import numpy as np

from ..arrays import cone_cosines, float4, int_bits
from ..device import Device
from ..errors import UserError
from ..lighttree import LightTree, build_light_tree
from . import ShadeInputs, ShadingMethod

DEFAULT_ERROR = 0.02
DEFAULT_MAX_CUT = 1000


def light_tree_arrays(tree: LightTree) -> dict[str, np.ndarray]:
    """The kernel's float4 node arrays: lt_lo (lo, left bits), lt_hi (hi, right bits), lt_cone
    (axis, arrays.cone_cosines of the half-angle: 1 for a node of one point and one normal),
    lt_power (RGB intensity, representative VPL bits)."""
    point_like = (tree.lo == tree.hi).all(axis=1) & (tree.cone_angle == 0)
    return {"lt_lo": float4(tree.lo, int_bits(tree.left)),
            "lt_hi": float4(tree.hi, int_bits(tree.right)),
            "lt_cone": float4(tree.cone_axis, cone_cosines(tree.cone_angle, point_like)),
            "lt_power": float4(tree.intensity, int_bits(tree.rep))}


class Lightcuts(ShadingMethod):
    """Diagnostics (after a render): "pixel_bounds", (n_pixels,) float32, each pixel's summed
    error bound (luminance); with record_cuts = K > 0 also "cut_nodes", (n_pixels, K) int32, the
    first K nodes of each pixel's cut (the cut size is the render's clusters)."""
    name = "lightcuts"
    kernel_files = ("lightcuts.cl",)
    HEAP_ENTRY_BYTES = 32      # CutEntry in kernels/lightcuts.cl
    HEAP_BUDGET = 256 << 20    # bytes of cut heaps per batch of pixels

    def __init__(self, error: float = DEFAULT_ERROR, max_cut: int = DEFAULT_MAX_CUT, seed: int = 0,
                 tree_builder=build_light_tree, record_cuts: int = 0):
        """tree_builder(positions, intensity, normals, seed=...) -> LightTree builds the tree
        (the default heuristic, or e.g. lighttree.build_light_tree_greedy); record_cuts: nodes
        of each pixel's cut kept for diagnostics()."""
        if not (np.isfinite(error) and error >= 0):
            raise UserError(f"--error must be a finite number >= 0, got {error}")
        if max_cut < 1:
            raise UserError(f"--max-cut must be >= 1, got {max_cut}")
        self.error, self.max_cut, self.seed = float(error), int(max_cut), seed
        self.tree_builder, self.record_cuts = tree_builder, int(record_cuts)
        self.tree = self._vpls = None
        self.state: dict = {}          # per device
        self._diagnostics: dict[str, np.ndarray] = {}

    def build(self, device: Device, vpls) -> dict:
        """The light tree once per VPL set, then this device's copy of it."""
        if self.tree is None or self._vpls is not vpls:
            t0 = time.perf_counter()
            self.tree = self.tree_builder(vpls.position[:, :3], vpls.intensity[:, :3],
                                          vpls.normal[:, :3], seed=self.seed)
            self._build_s, self._vpls = time.perf_counter() - t0, vpls
            self.arrays = light_tree_arrays(self.tree)
            self.cut_limit = min(self.max_cut, len(vpls))     # a cut holds at most n clusters
        nbytes = sum(a.nbytes for a in self.arrays.values())
        device.check_fits(nbytes, max(a.nbytes for a in self.arrays.values()), "the light tree")
        self.state[device] = {"buffers": {k: device.to_device(a) for k, a in self.arrays.items()},
                              "heaps": None, "truncated": None, "bound_sum": None,
                              "cut_nodes": None}
        self._diagnostics = {}
        return {"error": self.error, "max_cut": self.max_cut, "host_build_s": self._build_s,
                "light_tree_build_s": self._build_s,
                "light_tree_nodes": len(self.tree), "light_tree_bytes": int(nbytes)}

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        # batches also hold one heap of max_cut + 1 entries per pixel: keep them in the budget
        per_pixel = (min(self.max_cut, n_vpls) + 1) * self.HEAP_ENTRY_BYTES
        return max(float(min(n_vpls, 500)), ray_budget * per_pixel / self.HEAP_BUDGET)

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        st, n = self.state[device], inputs.n_pixels
        if st["truncated"] is None:
            st["truncated"], st["bound_sum"] = device.empty(n * 4), device.empty(n * 4)
            st["cut_nodes"] = device.empty(n * 4 * self.record_cuts)
        heap_bytes = count * (self.cut_limit + 1) * self.HEAP_ENTRY_BYTES
        if st["heaps"] is None or st["heaps"].size < heap_bytes:
            device.check_fits(heap_bytes, heap_bytes, f"--max-cut {self.max_cut}")
            st["heaps"] = device.empty(heap_bytes)
        kernel = device.programs.kernel("lightcuts.cl", "shade_lightcuts")
        vb = inputs.vpl_buffers()
        return kernel(device.queue, (count,), **inputs.kernel_args(offset), **st["buffers"],
                      vpl_pos=vb["vpl_pos"], vpl_normal=vb["vpl_normal"], root=self.tree.root,
                      error=self.error, max_cut=self.cut_limit, truncated=st["truncated"],
                      bound_sum=st["bound_sum"], heaps=st["heaps"], cut_nodes=st["cut_nodes"],
                      cut_capacity=self.record_cuts)

    def finish(self, device: Device, n_pixels: int, owned: np.ndarray) -> dict:
        """How many of the pixels this device shaded stopped at max_cut; their diagnostics."""
        st, d = self.state[device], self._diagnostics
        if len(d.get("pixel_bounds", ())) != n_pixels:
            d["pixel_bounds"] = np.zeros(n_pixels, np.float32)
            if self.record_cuts:
                d["cut_nodes"] = np.zeros((n_pixels, self.record_cuts), np.int32)
        d["pixel_bounds"][owned] = device.from_device(st["bound_sum"], np.float32, n_pixels)[owned]
        if self.record_cuts:
            d["cut_nodes"][owned] = device.from_device(st["cut_nodes"], np.int32,
                                                       (n_pixels, self.record_cuts))[owned]
        t = device.from_device(st["truncated"], np.uint32, n_pixels)
        return {"cut_truncated_pixels": int(t[owned].sum())}

    def diagnostics(self) -> dict[str, np.ndarray]:
        return dict(self._diagnostics)
