"""Lightcuts (Walter et al. 2005): error-bounded cuts through an agglomerative light tree."""
from __future__ import annotations

import time

import numpy as np

from ..device import Device
from ..lighttree import LightTree, build_light_tree
from . import ShadeInputs

DEFAULT_ERROR = 0.02
DEFAULT_MAX_CUT = 1000


def light_tree_arrays(tree: LightTree) -> dict[str, np.ndarray]:
    """The kernel's float4 node arrays: lt_lo (lo, left bits), lt_hi (hi, right bits), lt_cone
    (axis, half-angle), lt_power (RGB intensity, representative VPL bits)."""
    m = len(tree)

    def f4(xyz, w):
        a = np.zeros((m, 4), np.float32)
        a[:, :3] = xyz
        a[:, 3] = w
        return a
    as_f = lambda ints: ints.astype(np.int32).view(np.float32)  # noqa: E731
    return {"lt_lo": f4(tree.lo, as_f(tree.left)), "lt_hi": f4(tree.hi, as_f(tree.right)),
            "lt_cone": f4(tree.cone_axis, tree.cone_angle),
            "lt_power": f4(tree.intensity, as_f(tree.rep))}


class Lightcuts:
    name = "lightcuts"
    kernel_files = ("lightcuts.cl",)
    HEAP_ENTRY_BYTES = 32      # CutEntry in kernels/lightcuts.cl
    HEAP_BUDGET = 256 << 20    # bytes of cut heaps per batch of pixels

    def __init__(self, error: float = DEFAULT_ERROR, max_cut: int = DEFAULT_MAX_CUT, seed: int = 0,
                 tree_builder=build_light_tree):
        """tree_builder(positions, intensity, normals, seed=...) -> LightTree builds the tree
        (the default heuristic, or e.g. lighttree.build_light_tree_greedy)."""
        if not (np.isfinite(error) and error >= 0):
            raise ValueError(f"error must be a finite number >= 0, got {error}")
        if max_cut < 1:
            raise ValueError(f"max_cut must be >= 1, got {max_cut}")
        self.error, self.max_cut, self.seed = float(error), int(max_cut), seed
        self.tree_builder = tree_builder
        self.tree = self._vpls = None
        self.state: dict = {}          # per device
        self.cut_nodes = None          # set to (buffer, capacity) to record the cuts (tests, one device)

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
                              "no_cut_nodes": device.empty(4)}
        return {"error": self.error, "max_cut": self.max_cut, "light_tree_build_s": self._build_s,
                "light_tree_nodes": len(self.tree), "light_tree_bytes": int(nbytes)}

    def rays_per_batch(self, n_vpls: int) -> float:
        # batches also hold one heap of max_cut + 1 entries per pixel: keep them in the budget
        from ..render import RAYS_PER_BATCH
        per_pixel = (min(self.max_cut, n_vpls) + 1) * self.HEAP_ENTRY_BYTES
        return max(float(min(n_vpls, 500)), RAYS_PER_BATCH * per_pixel / self.HEAP_BUDGET)

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        st = self.state[device]
        if st["truncated"] is None:
            st["truncated"] = device.empty(inputs.n_pixels * 4)
            st["bound_sum"] = device.empty(inputs.n_pixels * 4)
        heap_bytes = count * (self.cut_limit + 1) * self.HEAP_ENTRY_BYTES
        if st["heaps"] is None or st["heaps"].size < heap_bytes:
            device.check_fits(heap_bytes, heap_bytes, f"--max-cut {self.max_cut}")
            st["heaps"] = device.empty(heap_bytes)
        cut_buf, capacity = self.cut_nodes if self.cut_nodes else (st["no_cut_nodes"], 0)
        b, s = st["buffers"], inputs.scene
        kernel = device.programs.kernel("lightcuts.cl", "shade_lightcuts")
        return kernel(device.queue, (count,), None, np.int32(offset),
                      np.int32(inputs.n_pixels), inputs.g_pos, inputs.g_normal,
                      inputs.g_albedo, inputs.g_emission, inputs.vpl_pos, inputs.vpl_normal,
                      b["lt_lo"], b["lt_hi"], b["lt_cone"], b["lt_power"],
                      np.int32(self.tree.root), np.float32(self.error),
                      np.int32(self.cut_limit), np.float32(inputs.dmin2), np.float32(s.eps),
                      s.nodes, s.tris, inputs.out, inputs.rays, inputs.clusters,
                      st["truncated"], st["bound_sum"], st["heaps"], cut_buf, np.int32(capacity))

    def finish(self, device: Device, n_pixels: int, owned: np.ndarray) -> dict:
        """After shading, for the pixels this device shaded (owned: (n_pixels,) bool): how many
        stopped at max_cut; fills `self.pixel_bounds`, (n_pixels,) float32, each pixel's summed
        error bound (luminance)."""
        st = self.state[device]
        if getattr(self, "pixel_bounds", None) is None or len(self.pixel_bounds) != n_pixels:
            self.pixel_bounds = np.zeros(n_pixels, np.float32)
        t = device.from_device(st["truncated"], np.uint32, n_pixels)
        self.pixel_bounds[owned] = device.from_device(st["bound_sum"], np.float32, n_pixels)[owned]
        return {"cut_truncated_pixels": int(t[owned].sum())}
