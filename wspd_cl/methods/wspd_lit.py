"""wspd-lit: lighting-aware clusters per shading point, cut from a normal-separated light tree by
a radiometric error bound relative to the pixel's estimate (kernels/wspd_lit.cl)."""
from __future__ import annotations

import time

import numpy as np
import pyopencl as cl

from ..arrays import cone_cosines, float4, int_bits
from ..device import Device
from ..errors import UserError
from ..lit_tree import LitTree, build_lit_tree
from . import ShadeInputs, ShadingMethod
from .lightcuts import DEFAULT_ERROR       # the same meaning: a fraction of the pixel's estimate

COARSE_CAPACITY = 256     # coarse-cut entries kept per pixel, in a scratch buffer
ENTRY_BYTES = 16          # an Entry (int4)


def lit_tree_of(vpls, seed: int) -> tuple[LitTree, dict[str, np.ndarray], float]:
    """The lit tree of a VPL set, its kernel arrays (lit_tree_arrays, and the VPLs' positions and
    normals in slot order: vpl_pos, vpl_normal) and the seconds its build took."""
    t0 = time.perf_counter()
    tree = build_lit_tree(vpls.position[:, :3], vpls.intensity[:, :3], vpls.normal[:, :3],
                          seed=seed)
    seconds = time.perf_counter() - t0
    o = tree.vpl_order
    arrays = {**lit_tree_arrays(tree), "vpl_pos": vpls.position[o], "vpl_normal": vpls.normal[o]}
    return tree, arrays, seconds


def lit_tree_arrays(tree: LitTree) -> dict[str, np.ndarray]:
    """The kernel's arrays: lit_nodes (m, 4, 4) float32, per node (lo, skip bits), (hi, exact
    bits), (cone axis, arrays.cone_cosines of the half-angle), (RGB intensity, representative
    slot bits); top (k,) int32 the coarse cut."""
    nodes = np.stack([float4(tree.lo, int_bits(tree.skip)), float4(tree.hi, int_bits(tree.exact)),
                      float4(tree.cone_axis, cone_cosines(tree.cone_angle, tree.exact)),
                      float4(tree.intensity, int_bits(tree.rep))], axis=1)
    return {"lit_nodes": nodes, "top": tree.top.astype(np.int32)}


class WspdLit(ShadingMethod):
    """Per pixel: an estimate L from a coarse shadow-tested cut, then the cut whose every node's
    unoccluded error bound is at most error x L (nodes that cannot reach the point dropped
    without a ray). Diagnostics (after a render): "estimate" (n_pixels,) float32 each pixel's
    L (luminance), "pixel_bounds" (n_pixels,) float32 its cut's summed bounds; with
    record_cuts = K > 0 also "cut_nodes" (n_pixels, K) int32, the first K entries of each
    pixel's cut in preorder (accepted node x as x, dropped x as -x - 1; -2^31 past the end) and
    "cut_entries" (n_pixels,) int32 their number. Node ids are those of self.tree."""
    name = "wspd-lit"
    kernel_files = ("wspd_lit.cl",)

    def __init__(self, error: float = DEFAULT_ERROR, seed: int = 0, record_cuts: int = 0,
                 given_estimate: np.ndarray | None = None):
        """record_cuts: entries of each pixel's cut kept for diagnostics(); given_estimate:
        (n_pixels,) luminance used as every pixel's estimate instead of the coarse cut's (e.g.
        brute force's, to measure what the estimate's error costs)."""
        if not (np.isfinite(error) and error >= 0):
            raise UserError(f"--error must be a finite number >= 0, got {error}")
        self.error, self.seed, self.record_cuts = float(error), seed, int(record_cuts)
        self.given_estimate = (None if given_estimate is None
                               else np.ascontiguousarray(given_estimate, np.float32).ravel())
        self.tree = self._vpls = None
        self.state: dict = {}          # per device
        self._diagnostics: dict[str, np.ndarray] = {}

    def build(self, device: Device, vpls) -> dict:
        """The lit tree once per VPL set, then this device's copy of it and of the VPLs in
        slot order."""
        if self.tree is None or self._vpls is not vpls:
            self.tree, self.arrays, self._build_s = lit_tree_of(vpls, self.seed)
            self._vpls = vpls
        nbytes = sum(a.nbytes for a in self.arrays.values())
        device.check_fits(nbytes, max(a.nbytes for a in self.arrays.values()), "the lit tree")
        self.state[device] = {"buffers": {k: device.to_device(a) for k, a in self.arrays.items()},
                              "outputs": None, "scratch": None}
        self._diagnostics = {}
        t = self.tree
        return {"error": self.error, "host_build_s": self._build_s,
                "lit_tree_build_s": self._build_s, "lit_tree_nodes": len(t),
                "lit_tree_bytes": int(nbytes), "top_cut": len(t.top)}

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(min(n_vpls, 500))

    def _outputs(self, device: Device, n: int) -> dict:
        st = self.state[device]
        if st["outputs"] is None:
            given = self.given_estimate
            if given is not None and len(given) != n:
                raise ValueError(f"given_estimate has {len(given)} pixels, the image {n}")
            st["outputs"] = {"estimate": device.empty(n * 4), "bound_sum": device.empty(n * 4),
                             "cut_nodes": device.empty(n * 4 * self.record_cuts),
                             "cut_entries": device.empty(n * 4)}
            if given is not None:
                cl.enqueue_copy(device.queue, st["outputs"]["estimate"], given)
        return st["outputs"]

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        st = self.state[device]
        need = count * COARSE_CAPACITY * ENTRY_BYTES
        if st["scratch"] is None or st["scratch"].size < need:
            st["scratch"] = device.empty(need)
        kernel = device.programs.kernel("wspd_lit.cl", "shade_wspd_lit")
        return kernel(device.queue, (count,), **inputs.kernel_args(offset),
                      **self.state[device]["buffers"], top_size=len(self.tree.top),
                      error=self.error, given_estimate=int(self.given_estimate is not None),
                      **self._outputs(device, inputs.n_pixels),
                      cut_capacity=self.record_cuts, scratch=st["scratch"],
                      coarse_capacity=COARSE_CAPACITY)

    def finish(self, device: Device, n_pixels: int, owned: np.ndarray) -> dict:
        out, d = self._outputs(device, n_pixels), self._diagnostics
        if len(d.get("estimate", ())) != n_pixels:
            d["estimate"] = np.zeros(n_pixels, np.float32)
            d["pixel_bounds"] = np.zeros(n_pixels, np.float32)
            if self.record_cuts:
                d["cut_nodes"] = np.full((n_pixels, self.record_cuts), -2**31, np.int32)
                d["cut_entries"] = np.zeros(n_pixels, np.int32)
        d["estimate"][owned] = device.from_device(out["estimate"], np.float32, n_pixels)[owned]
        d["pixel_bounds"][owned] = device.from_device(out["bound_sum"], np.float32,
                                                      n_pixels)[owned]
        if self.record_cuts:
            entries = device.from_device(out["cut_entries"], np.int32, n_pixels)
            nodes = device.from_device(out["cut_nodes"], np.int32, (n_pixels, self.record_cuts))
            k = np.arange(self.record_cuts)
            nodes = np.where(k[None, :] < entries[:, None], nodes, -2**31)
            d["cut_nodes"][owned] = nodes[owned]
            d["cut_entries"][owned] = entries[owned]
        return {}

    def diagnostics(self) -> dict[str, np.ndarray]:
        return dict(self._diagnostics)
