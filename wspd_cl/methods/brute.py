"""Brute force: every VPL with one shadow ray. The reference for every other method."""
from __future__ import annotations

from dataclasses import dataclass

from .base import ShadeInputs, ShadingMethod, Structure


@dataclass(frozen=True)
class BruteForce(ShadingMethod):
    """seed: unused (brute force draws nothing), taken like every method's."""
    seed: int = 0
    name = "brute"
    kernel_files = ("brute.cl",)

    def build(self, vpls, device=None) -> Structure:
        return Structure({}, stats={"structure_build_s": 0.0, "structure_build": "none"})

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(n_vpls)

    def enqueue(self, inputs: ShadeInputs, structure, batch, offset: int, count: int):
        kernel = inputs.device.programs.kernel("brute.cl", "shade_brute")
        return kernel(inputs.device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.vpl_arrays(), n_vpls=inputs.n_vpls)
