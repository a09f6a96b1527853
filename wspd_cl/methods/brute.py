"""Brute force: every VPL with one shadow ray. The reference for every other method."""
from __future__ import annotations

from ..device import Device
from . import ShadeInputs, ShadingMethod


class BruteForce(ShadingMethod):
    name = "brute"
    kernel_files = ("brute.cl",)

    def __init__(self, seed: int = 0):
        """seed: unused (brute force draws nothing), taken like every method's."""

    def build(self, device: Device, vpls) -> dict:
        return {"host_build_s": 0.0}

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(n_vpls)

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int):
        kernel = device.programs.kernel("brute.cl", "shade_brute")
        return kernel(device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.vpl_buffers(), n_vpls=inputs.n_vpls)
