"""Batch ray queries against a DeviceScene (kernels/trace.cl): closest hits and segment
occlusion for arbitrary rays. Used by the tests and the ray-throughput benchmark.

Each query comes in two steps: `*_query` uploads the rays once and returns a function that runs
the kernel and reads the answer back (what the benchmark times); `closest` and `occluded` do both."""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..base.arrays import padded4
from .packed_scene import DeviceScene


class RayQueries:
    """The ray queries of a scene on a device (dscene's)."""

    def __init__(self, dscene: DeviceScene):
        self.device = device = dscene.device
        self.dscene = dscene
        self._closest = device.programs.kernel("trace.cl", "closest_hit_rays")
        self._occluded = device.programs.kernel("trace.cl", "occluded_segments")
        self._grouped = device.programs.kernel("trace.cl", "occluded_segment_groups")

    def closest_query(self, origins: np.ndarray, dirs: np.ndarray,
                      tmax: float = np.inf) -> Callable[[], tuple[np.ndarray, np.ndarray]]:
        """(R, 3) origins and directions, uploaded now -> a function returning (hit (R,) int64
        scene triangle index or -1, t (R,) float32, inf on a miss)."""
        dev, n = self.device, len(origins)
        hit, t = dev.array(np.int32, n), dev.array(np.float32, n)
        o, d = dev.upload(padded4(origins)), dev.upload(padded4(dirs))

        def run():
            self._closest(dev.queue, (n,), origins=o, dirs=d, tmax=tmax, n=n,
                          nodes=self.dscene.nodes, hit=hit, t_hit=t)
            h = dev.read(hit)
            return np.where(h >= 0, order[np.maximum(h, 0)], -1), dev.read(t)
        order = self.dscene.packed.order
        return run

    def occluded_query(self, origins: np.ndarray, targets: np.ndarray, eps: float,
                       first: np.ndarray | None = None) -> Callable[[], np.ndarray]:
        """(R, 3) segment ends, uploaded now -> a function returning (R,) int32, 1 where a
        triangle crosses the segment shortened by eps at both ends. first: (G + 1,) offsets of
        groups of segments with one origin each, traced one work-item per group as the shading
        kernels do (bvh.h's occluder cache then carries from ray to ray); None: one per ray."""
        dev, n = self.device, len(origins)
        out = dev.array(np.int32, n)
        o, t = dev.upload(padded4(origins)), dev.upload(padded4(targets))
        if first is None:
            def run():
                self._occluded(dev.queue, (n,), origins=o, targets=t, eps=eps, n=n,
                               nodes=self.dscene.nodes, occluded=out)
                return dev.read(out)
            return run
        groups, f = len(first) - 1, dev.upload(np.asarray(first, np.int32))

        def run_groups():
            self._grouped(dev.queue, (groups,), origins=o, targets=t, first=f, eps=eps,
                          n_groups=groups, nodes=self.dscene.nodes, occluded=out)
            return dev.read(out)
        return run_groups

    def closest(self, origins: np.ndarray, dirs: np.ndarray, tmax: float = np.inf):
        """(R, 3) origins and directions -> (hit (R,) int64 scene triangle index or -1,
        t (R,) float32, inf on a miss)."""
        return self.closest_query(origins, dirs, tmax)()

    def occluded(self, origins: np.ndarray, targets: np.ndarray, eps: float) -> np.ndarray:
        """(R, 3) segment ends -> (R,) bool: a triangle crosses the segment shortened by eps at
        both ends."""
        return self.occluded_query(origins, targets, eps)().astype(bool)
