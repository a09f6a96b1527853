"""Octree light clustering: the WSPD query (the project's method) and the octree-cut ablation."""
from __future__ import annotations

import os
import time

import numpy as np

from ..device import Device
from ..device_octree import DeviceOctree
from ..octree import build_octree
from ..errors import UserError
from ..wspd import wspd_pairs
from . import ShadeInputs, ShadingMethod

DEFAULT_EPS = 0.5
EPS_RANGE = (1e-9, 1e9)          # float32 thresholds stay normal numbers
HOST_BYTES_PER_PAIR = 64         # peak host memory of the WSPD build per pair (measured ~62)


def _available_host_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")


def pair_budget(device: Device) -> int:
    """The most WSPD pairs that fit: half the device memory (int32 partners, both directions),
    the host memory available for the build, and int32 partner offsets."""
    return int(min(device.context.devices[0].global_mem_size // 2 // 8,
                   _available_host_bytes() // HOST_BYTES_PER_PAIR, (2**31 - 1) // 2))


class OctreeClusters(ShadingMethod):
    """`cut=False`: WSPD (clusters borrowed from the nearest VPL's pairs); `cut=True`: the same
    octree and separation test applied top-down from the root."""
    kernel_files = ("wspd.cl",)

    @classmethod
    def wspd(cls, eps: float = DEFAULT_EPS, seed: int = 0) -> "OctreeClusters":
        return cls(eps, cut=False, seed=seed)

    @classmethod
    def octree_cut(cls, eps: float = DEFAULT_EPS, seed: int = 0) -> "OctreeClusters":
        return cls(eps, cut=True, seed=seed)

    def __init__(self, eps: float = DEFAULT_EPS, cut: bool = False, seed: int = 0):
        if not (np.isfinite(eps) and EPS_RANGE[0] <= eps <= EPS_RANGE[1]):
            raise UserError(f"--eps must lie in [{EPS_RANGE[0]:g}, {EPS_RANGE[1]:g}], got {eps}")
        self.eps, self.cut, self.seed = float(eps), cut, seed
        self.name = "octree-cut" if cut else "wspd"
        self.tree = self.wspd = self._vpls = None
        self.dtree: dict = {}          # per device

    def build(self, device: Device, vpls) -> dict:
        """Host structures once per VPL set, then this device's copy of them."""
        if self._vpls is not vpls:
            self._build_host(device, vpls)
        self.dtree[device] = DeviceOctree.upload(device, self.tree, self.wspd, vpls)
        return {**self.host_stats, "device_structure_bytes": self.dtree[device].nbytes}

    def _build_host(self, device: Device, vpls) -> None:
        t0 = time.perf_counter()
        self.tree = build_octree(vpls.position[:, :3], vpls.intensity[:, :3], vpls.normal[:, :3],
                                 seed=self.seed)
        t1 = time.perf_counter()
        if not self.cut:
            budget = pair_budget(device)
            try:
                self.wspd = wspd_pairs(self.tree, self.eps, max_pairs=budget)
            except MemoryError:          # TooManyPairs is one too
                raise UserError(f"the WSPD of {len(vpls)} VPLs at --eps {self.eps} needs more than "
                                f"{budget} pairs (the budget of this machine and device: half the "
                                f"device memory at 8 bytes a pair, {HOST_BYTES_PER_PAIR} bytes a "
                                "pair of available host memory during the build, int32 offsets): "
                                "use a larger --eps or fewer VPLs") from None
        t2 = time.perf_counter()
        self._vpls = vpls
        self.host_stats = {"eps": self.eps, "host_build_s": t2 - t0, "octree_build_s": t1 - t0,
                           "octree_nodes": len(self.tree),
                           "octree_bytes": int(self.tree.nbytes)}
        if not self.cut:
            self.host_stats.update(wspd_build_s=t2 - t1, wspd_pairs=int(len(self.wspd.pairs)),
                                   wspd_bytes=int(self.wspd.nbytes),
                                   wspd_pairs_per_vpl=len(self.wspd.pairs) / len(vpls))

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return min(float(n_vpls), 2000.0)

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        kernel = device.programs.kernel("wspd.cl", "shade_octree")
        return kernel(device.queue, (count,), **inputs.kernel_args(offset),
                      **self.dtree[device].buffers(), cut=int(self.cut), sep_eps=self.eps)
