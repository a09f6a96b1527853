"""Lightcuts (Walter et al. 2005): error-bounded cuts through an agglomerative light tree."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..device.kernel_constants import CUT_ENTRY_BYTES
from ..structures.light_trees_on_device import build_light_tree_on_device, prepare_tree_build
from ..structures.lightcuts_tree import build_light_tree, light_tree_arrays
from .params import Param
from .base import (ERROR, TREE_BUILD, Output, ShadeInputs, ShadingMethod, Structure, arrays_bytes,
                   tree_build_device)

HEAP_BUDGET = 256 << 20    # bytes of cut heaps per batch of pixels
RAYS_PER_PIXEL_CAP = 500   # the batch-sizing guess of rays per pixel, at most


def light_tree_structure(vpls, device, tree_build: str, seed: int,
                         tree_builder: Callable | None = None):
    """(tree, arrays, stats) of the light tree of vpls, shared by the methods that cut it: built
    by tree_builder on the host where one is given, else where tree_build says (on device, or by
    numpy); arrays: lightcuts_tree.light_tree_arrays; stats: where and how long it was built, its
    nodes and bytes."""
    t0 = time.perf_counter()
    on = None if tree_builder else tree_build_device(tree_build, device)
    if on is None:
        tree = (tree_builder or build_light_tree)(
            vpls.position[:, :3], vpls.intensity[:, :3], vpls.normal[:, :3], seed=seed)
        stats = {"structure_build": "numpy"}
    else:
        tree, times = build_light_tree_on_device(on, vpls.position, vpls.intensity,
                                                 vpls.normal, seed=seed)
        stats = times.stats()
    arrays = light_tree_arrays(tree)
    stats["structure_build_s"] = time.perf_counter() - t0
    return tree, arrays, {**stats, "light_tree_nodes": len(tree),
                          "light_tree_bytes": int(arrays_bytes(arrays))}


@dataclass(frozen=True)
class Lightcuts(ShadingMethod):
    """error: refine until every cluster's bound is below error x the pixel's estimate;
    max_cut: at most this many clusters per pixel; tree_build: where the light tree is built
    (base.TREE_BUILDS); tree_builder(positions, intensity, normals, seed=...) -> LightTree, a
    host builder used instead (e.g. lightcuts_tree.build_light_tree_greedy); record_cuts: nodes of each pixel's cut kept as a
    diagnostic.

    Diagnostics: "pixel_bounds", (n_pixels,) float32, each pixel's summed error bound
    (luminance); with record_cuts = K > 0 also "cut_nodes", (n_pixels, K) int32, the first K
    nodes of each pixel's cut (the cut size is the render's clusters; -1 past it). Node ids are
    those of the structure's tree."""
    error: float = ERROR.field()
    max_cut: int = Param("max_cut", 1000, "at most K clusters per pixel (default: {default})",
                         lo=1, must="must be >= {lo}", metavar="K", bench="fixed",
                         bench_label="max cut").field()
    seed: int = 0
    tree_build: str = TREE_BUILD.field()
    tree_builder: Callable | None = Param("tree_builder", None,
                                          "a host light-tree builder used instead").field()
    record_cuts: int = Param("record_cuts", 0, "nodes of each pixel's cut kept as a diagnostic",
                             lo=0).field()
    name = "lightcuts"
    kernel_files = ("lightcuts.cl",)

    def build(self, vpls, device=None) -> Structure:
        tree, arrays, stats = light_tree_structure(vpls, device, self.tree_build, self.seed,
                                                   self.tree_builder)
        return Structure(arrays, {"root": tree.root, "max_cut": min(self.max_cut, len(vpls))},
                         {"error": self.error, "max_cut": self.max_cut, **stats}, tree,
                         "the light tree")

    def prepare(self, device) -> None:
        if self.tree_build == "device" and self.tree_builder is None:
            prepare_tree_build(device)

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        # batches also hold one heap of max_cut + 1 entries per pixel: keep them in the budget
        per_pixel = (min(self.max_cut, n_vpls) + 1) * CUT_ENTRY_BYTES
        return max(float(min(n_vpls, RAYS_PER_PIXEL_CAP)), ray_budget * per_pixel / HEAP_BUDGET)

    def outputs(self, n_pixels: int) -> dict[str, Output]:
        return {"truncated": Output(np.uint32), "bound_sum": Output(np.float32),
                "cut_nodes": Output(np.int32, (self.record_cuts,))}

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch, offset: int, count: int):
        max_cut = structure.params["max_cut"]       # a cut holds at most n clusters
        heaps = inputs.scratch("heaps", np.uint8, count * (max_cut + 1), (CUT_ENTRY_BYTES,),
                               f"--max-cut {self.max_cut}")
        kernel = inputs.device.programs.kernel("lightcuts.cl", "shade_lightcuts")
        vpl = inputs.vpl_arrays()
        return kernel(inputs.device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.structure, vpl_pos=vpl["vpl_pos"], vpl_normal=vpl["vpl_normal"],
                      **structure.params, error=self.error, heaps=heaps, **inputs.outputs,
                      cut_capacity=self.record_cuts)

    def read_rows(self, rows, structure, batch, offset, count):
        """How many of the launch's pixels stopped at max_cut; their bounds and cuts."""
        diagnostics = {"pixel_bounds": rows["bound_sum"]}
        if self.record_cuts:
            diagnostics["cut_nodes"] = rows["cut_nodes"]
        return diagnostics, {}, {"cut_truncated_pixels": int(rows["truncated"].sum())}
