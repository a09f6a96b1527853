"""Stochastic Lightcuts (Yuksel 2019): a cut of the light tree per shading point, one VPL drawn
through each cut node, weighted by the inverse of its probability (kernels/slc.cl)."""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..device.kernel_constants import SLC_ENTRY_BYTES
from ..structures.light_trees_on_device import prepare_tree_build
from .base import TREE_BUILD, ShadeInputs, ShadingMethod, Structure
from .lightcuts import HEAP_BUDGET, light_tree_structure
from .params import Param


@dataclass(frozen=True)
class StochasticLightcuts(ShadingMethod):
    """cut_size: the nodes of each shading point's cut (each one VPL drawn and one shadow ray);
    above the VPL count it is clamped to it, with a warning (every VPL, each with probability 1:
    brute force); seed: the draws' (with the gather point and the cut node); tree_build: where
    the light tree is built (base.TREE_BUILDS).

    The cut is refined greedily by importance (kernels/slc.cl) to exactly cut_size nodes where
    the tree has that many inner nodes to split, rather than by Lightcuts' error bound: choosing
    a cut by the bound needs each node's estimate, and so its shadow ray, while this cut needs
    none and costs every point the same cut_size rays."""
    # The default was chosen on the bench's fronts (docs/results.md): at 100k VPLs and one
    # gather point per pixel it matches the default method's error at its default on the
    # Cornell box (rel. RMSE 0.0010) and is within 1.4x of it on the other scenes (which need
    # 330-400 to match it). A whole float (the bench's knob 16.0) is taken as its int.
    cut_size: int = Param("cut_size", 256, "nodes of each pixel's cut, one VPL drawn and one "
                          "shadow ray each; above the VPL count it is clamped to it, with a "
                          "warning (default: {default})", lo=1, metavar="K", bench="knob",
                          sweep=(8, 16, 32, 64, 128, 256, 512, 1024), quick_sweep=(4, 32),
                          bench_label="cut sizes").field()
    seed: int = 0
    tree_build: str = TREE_BUILD.field()
    name = "slc"
    kernel_files = ("slc.cl",)

    def build(self, vpls, device=None) -> Structure:
        if self.cut_size > len(vpls):
            warnings.warn(f"--cut-size {self.cut_size} is above the {len(vpls)} VPLs: every "
                          "cut holds all of them (brute force)", stacklevel=2)
        tree, arrays, stats = light_tree_structure(vpls, device, self.tree_build, self.seed)
        return Structure(arrays, {"root": tree.root, "cut_size": min(self.cut_size, len(vpls))},
                         {"cut_size": self.cut_size, **stats}, tree, "the light tree")

    def prepare(self, device) -> None:
        if self.tree_build == "device":
            prepare_tree_build(device)

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        # batches also hold one cut of cut_size entries per point: keep them in the budget
        cut = min(self.cut_size, n_vpls)
        return max(float(cut), ray_budget * cut * SLC_ENTRY_BYTES / HEAP_BUDGET)

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch, offset: int, count: int):
        cut_size = structure.params["cut_size"]
        heaps = inputs.scratch("cuts", np.uint8, count * cut_size, (SLC_ENTRY_BYTES,),
                               f"--cut-size {self.cut_size}")
        kernel = inputs.device.programs.kernel("slc.cl", "shade_slc")
        return kernel(inputs.device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.vpl_arrays(), **inputs.structure, **structure.params,
                      seed=np.uint32(self.seed & 0xFFFFFFFF), heaps=heaps)
