"""Octree light clustering: the WSPD query (the project's method) and the octree-cut ablation."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

from ..structures.octree_arrays import octree_structure_arrays
from ..base.errors import UserError
from ..structures.octree import build_octree
from ..structures.wspd_pairs import wspd_pairs
from .base import ShadeInputs, ShadingMethod, Structure, arrays_bytes
from .params import Param

# The range keeps the kernel's float32 thresholds normal numbers.
EPS = Param("eps", 0.5, "separation epsilon, larger is coarser and faster (default: {default})",
            lo=1e-9, hi=1e9, metavar="E", bench="knob", sweep=(0.2, 0.35, 0.5, 1.0, 2.0, 4.0),
            quick_sweep=(0.25, 2.0), bench_label="eps values")
DEFAULT_EPS = EPS.default        # its old name, which tests/test_wspd_query.py imports
HOST_BYTES_PER_PAIR = 64         # peak host memory of the WSPD build per pair (measured ~62)
RAYS_PER_PIXEL_CAP = 2000.0      # the batch-sizing guess of rays per pixel, at most


def _available_host_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")


def pair_budget() -> int:
    """The most WSPD pairs the host can build: the host memory available for the build, and
    int32 partner offsets. (Whether the pairs fit a device is checked when they are uploaded.)"""
    return int(min(_available_host_bytes() // HOST_BYTES_PER_PAIR, (2**31 - 1) // 2))


@dataclass(frozen=True)
class OctreeClusters(ShadingMethod):
    """`cut=False`: WSPD (clusters borrowed from the nearest VPL's pairs); `cut=True`: the same
    octree and separation test applied top-down from the root. eps: the separation (larger is
    coarser). The structure's tree is the octree."""
    eps: float = EPS.field()
    cut: bool = False         # not a parameter: which of the two methods (wspd, octree-cut) it is
    seed: int = 0
    kernel_files = ("wspd.cl",)

    @classmethod
    def wspd(cls, eps: float = EPS.default, seed: int = 0) -> "OctreeClusters":
        return cls(eps, cut=False, seed=seed)

    @classmethod
    def octree_cut(cls, eps: float = EPS.default, seed: int = 0) -> "OctreeClusters":
        return cls(eps, cut=True, seed=seed)

    @property
    def name(self) -> str:
        return "octree-cut" if self.cut else "wspd"

    def build(self, vpls, device=None) -> Structure:
        t0 = time.perf_counter()
        tree = build_octree(vpls.position[:, :3], vpls.intensity[:, :3], vpls.normal[:, :3],
                            seed=self.seed)
        t1 = time.perf_counter()
        pairs = None
        if not self.cut:
            budget = pair_budget()
            try:
                pairs = wspd_pairs(tree, self.eps, max_pairs=budget)
            except MemoryError:          # TooManyPairs is one too
                raise UserError(f"the WSPD of {len(vpls)} VPLs at --eps {self.eps} needs more than "
                                f"{budget} pairs (the budget of this machine: "
                                f"{HOST_BYTES_PER_PAIR} bytes a pair of available host memory "
                                "during the build, int32 offsets): use a larger --eps or fewer "
                                "VPLs") from None
        t2 = time.perf_counter()
        stats = {"eps": self.eps, "structure_build_s": t2 - t0, "structure_build": "numpy", "octree_build_s": t1 - t0,
                 "octree_nodes": len(tree), "octree_bytes": int(tree.nbytes)}
        if not self.cut:
            stats.update(wspd_build_s=t2 - t1, wspd_pairs=int(len(pairs.pairs)),
                         wspd_bytes=int(pairs.nbytes),
                         wspd_pairs_per_vpl=len(pairs.pairs) / len(vpls))
        arrays = octree_structure_arrays(tree, pairs, vpls)
        stats["device_structure_bytes"] = arrays_bytes(arrays)
        return Structure(arrays, {}, stats, tree, "the octree and its WSPD")

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return min(float(n_vpls), RAYS_PER_PIXEL_CAP)

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch, offset: int, count: int):
        kernel = inputs.device.programs.kernel("wspd.cl", "shade_octree")
        return kernel(inputs.device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.structure, cut=int(self.cut), sep_eps=self.eps)
