"""wspd-lit: lighting-aware clusters per shading point, cut from a normal-separated light tree by
a radiometric error bound relative to the pixel's estimate (kernels/wspd_lit.cl)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..device.kernel_constants import LIT_ENTRY_BYTES
from ..structures.light_trees_on_device import lit_tree_of, prepare_tree_build
from .params import Param
from .base import (ERROR, TREE_BUILD, Output, ShadeInputs, ShadingMethod, Structure, arrays_bytes,
                   tree_build_device)

COARSE_CAPACITY = 256      # coarse-cut entries kept per pixel, in a scratch array
RAYS_PER_PIXEL_CAP = 500   # the batch-sizing guess of rays per pixel, at most
NO_ENTRY = -2**31          # cut_nodes past a pixel's recorded entries


@dataclass(frozen=True, eq=False)
class WspdLit(ShadingMethod):
    """Per pixel: an estimate L from a coarse shadow-tested cut, then the cut whose every node's
    unoccluded error bound is at most error x L (nodes that cannot reach the point dropped
    without a ray). record_cuts: entries of each pixel's cut kept as a diagnostic;
    given_estimate: (n_pixels,) luminance used as every pixel's estimate instead of the coarse
    cut's (e.g. brute force's, to measure what the estimate's error costs); tree_build: where
    the lit tree is built (base.TREE_BUILDS).

    Diagnostics: "estimate" (n_pixels,) float32 each pixel's L (luminance), "pixel_bounds"
    (n_pixels,) float32 its cut's summed bounds; with record_cuts = K > 0 also "cut_nodes"
    (n_pixels, K) int32, the first K entries of each pixel's cut in preorder (accepted node x as
    x, dropped x as -x - 1; NO_ENTRY past the end) and "cut_entries" (n_pixels,) int32 their
    number. Node ids are those of the structure's tree."""
    error: float = ERROR.field()
    seed: int = 0
    record_cuts: int = Param("record_cuts", 0, "entries of each pixel's cut kept as a diagnostic",
                             lo=0).field()
    given_estimate: np.ndarray | None = Param("given_estimate", None, "each pixel's estimate, "
                                              "given instead of the coarse cut's").field()
    tree_build: str = TREE_BUILD.field()
    name = "wspd-lit"
    kernel_files = ("wspd_lit.cl",)

    def __post_init__(self):
        super().__post_init__()
        if self.given_estimate is not None:
            object.__setattr__(self, "given_estimate",
                               np.ascontiguousarray(self.given_estimate, np.float32).ravel())

    def build(self, vpls, device=None) -> Structure:
        tree, arrays, stats = lit_tree_of(vpls, self.seed,
                                          tree_build_device(self.tree_build, device))
        nbytes = arrays_bytes(arrays)
        return Structure(arrays, {"top_size": len(tree.top)},
                         {"error": self.error, **stats, "lit_tree_nodes": len(tree),
                          "lit_tree_bytes": int(nbytes), "top_cut": len(tree.top)},
                         tree, "the lit tree")

    def prepare(self, device) -> None:
        if self.tree_build == "device":
            prepare_tree_build(device)

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        return float(min(n_vpls, RAYS_PER_PIXEL_CAP))

    def outputs(self, n_pixels: int) -> dict[str, Output]:
        given = self.given_estimate
        if given is not None and len(given) != n_pixels:
            raise ValueError(f"given_estimate has {len(given)} pixels, the image {n_pixels}")
        return {"estimate": Output(np.float32, initial=given), "bound_sum": Output(np.float32),
                "cut_nodes": Output(np.int32, (self.record_cuts,)),
                "cut_entries": Output(np.int32)}

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch, offset: int, count: int):
        scratch = inputs.scratch("coarse", np.uint8, count * COARSE_CAPACITY, (LIT_ENTRY_BYTES,))
        kernel = inputs.device.programs.kernel("wspd_lit.cl", "shade_wspd_lit")
        return kernel(inputs.device.queue, (count,), **inputs.kernel_args(offset),
                      **inputs.structure, **structure.params, error=self.error,
                      given_estimate=int(self.given_estimate is not None), **inputs.outputs,
                      cut_capacity=self.record_cuts, scratch=scratch,
                      coarse_capacity=COARSE_CAPACITY)

    def read_rows(self, rows, structure, batch, offset, count):
        diagnostics = {"estimate": rows["estimate"], "pixel_bounds": rows["bound_sum"]}
        if self.record_cuts:
            entries = rows["cut_entries"]
            k = np.arange(self.record_cuts)
            diagnostics["cut_nodes"] = np.where(k[None, :] < entries[:, None], rows["cut_nodes"],
                                                NO_ENTRY)
            diagnostics["cut_entries"] = entries
        return diagnostics, {}, {}
