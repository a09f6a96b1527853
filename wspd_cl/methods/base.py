"""The interface of a shading method, and what a render hands it (see the package docstring)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pyopencl as cl

from ..device.opencl import Device, DeviceArray, array_bytes
from ..tracing.packed_scene import DeviceScene
from ..tracing.gbuffer import GBuffer
from .params import DeclaredParams, Param


# Where the light and lit trees are built: by OpenCL kernels on the render's first device
# (structures/light_trees_on_device.py), or by the numpy reference (lightcuts_tree.py, wspd_lit_tree.py).
TREE_BUILDS = ("device", "numpy")


# The parameters several methods take, declared once. ERROR: the error of the error-bounded
# methods (lightcuts, wspd-lit, wspd-tiles): refine until every cluster's bound is below this
# fraction of the pixel's estimate (the literature's 2 %).
ERROR = Param("error", 0.02, "refine until every cluster's error bound is below X times "
              "the pixel's estimate (default: {default})", lo=0.0, metavar="X",
              bench="knob", sweep=(0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2),
              quick_sweep=(0.005, 0.1), bench_label="error values")
TREE_BUILD = Param("tree_build", "device", "where the light tree is built: device (OpenCL kernels "
                   "on the render's first device) or numpy (the host reference, several times "
                   "slower; default: {default})", choices=TREE_BUILDS)


def tree_build_device(tree_build: str, device: Device | None) -> Device | None:
    """The device a tree is built on, by --tree-build: device for "device" (a ValueError where
    there is none), None for "numpy"."""
    if tree_build == "numpy":
        return None
    if device is None:
        raise ValueError("tree_build='device' needs the device to build on (build(vpls, device))")
    return device


def arrays_bytes(arrays: dict[str, np.ndarray]) -> int:
    """The bytes of a dict of host arrays (a Structure's or a Batch's)."""
    return int(sum(a.nbytes for a in arrays.values()))


@dataclass(frozen=True, eq=False)
class Structure:
    """A method's structure of one VPL set, built once and never changed: arrays,
    what its kernel reads by argument name (uploaded read-only); params, the kernel's scalar
    arguments that follow from the structure; stats, build statistics (JSON-ready, among them
    "structure_build_s", the wall-clock seconds of its build, and "structure_build", where it was
    built: "device" or "numpy"); tree, the host tree whose node ids the
    method's diagnostics name (None where there is none); label, what it is, for messages;
    method and n_vpls: what it was built for (set by pipeline.render.prepare_render, which refuses a
    structure reused for another method or VPL set)."""
    arrays: dict[str, np.ndarray]
    params: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    tree: object = None
    label: str = "the method's structure"
    method: str = ""
    n_vpls: int = 0

    @property
    def nbytes(self) -> int:
        return arrays_bytes(self.arrays)

    def to_device(self, device: Device) -> dict[str, DeviceArray]:
        """The arrays on device, by kernel argument name (refused first if they do not fit)."""
        if self.arrays:
            device.check_fits(self.nbytes, max(a.nbytes for a in self.arrays.values()),
                              self.label)
        return {k: device.upload(a) for k, a in self.arrays.items()}


@dataclass(frozen=True, eq=False)
class Batch:
    """Host arrays of one launch: arrays and params as in Structure (uploaded for that launch
    only); stats, counts summed over the launches into the render's statistics; info, what
    read_rows needs of it."""
    arrays: dict[str, np.ndarray]
    params: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Output:
    """An array a method's kernel writes beside the image: rows of dtype and shape row, one per
    pixel (per="pixel", indexed by pixel id, over the whole image) or one per group of the
    launch (per="group", rows 0 .. count - 1 for the launch's groups offset .. offset + count -
    1); initial: (n_pixels, *row) values written before the first launch (None: none)."""
    dtype: type
    row: tuple[int, ...] = ()
    per: str = "pixel"
    initial: np.ndarray | None = None

    def __post_init__(self):
        if self.per not in ("pixel", "group") or (self.initial is not None and self.per != "pixel"):
            raise ValueError(f"an Output per pixel or per group (initial values per pixel only), "
                             f"not per {self.per!r}")


@dataclass
class ShadeInputs:
    """One device's side of a render, shared by every method: the device and its scene
    (DeviceScene), the G-buffer (host arrays, gbuf; device arrays by kernel argument name,
    g_arrays), the VPLs (host), the squared clamp distance dmin2 (scene units^2), the method's
    structure on the device (structure: arrays by argument name), the outputs: out (n, 4)
    float32 radiance, rays and clusters (n,) uint32 shadow rays and lights or clusters per
    pixel, and the method's own (outputs, by argument name, see Output). Scratch arrays are
    made on first use and grown as launches need (`scratch`)."""
    device: Device
    scene: DeviceScene
    gbuf: GBuffer
    g_arrays: dict[str, DeviceArray]
    vpls: object
    dmin2: float
    structure: dict[str, DeviceArray]
    out: DeviceArray
    rays: DeviceArray
    clusters: DeviceArray
    outputs: dict[str, DeviceArray]
    _scratch: dict = field(default_factory=dict, repr=False)
    _vpls: dict | None = field(default=None, repr=False)

    @property
    def n_pixels(self) -> int:
        return self.gbuf.n_pixels

    @property
    def n_vpls(self) -> int:
        return len(self.vpls)

    def vpl_arrays(self) -> dict[str, DeviceArray]:
        """The VPLs in their own order on this device (uploaded on first use): vpl_pos,
        vpl_normal, vpl_intensity."""
        if self._vpls is None:
            v = self.vpls
            self._vpls = {"vpl_pos": self.device.upload(v.position),
                          "vpl_normal": self.device.upload(v.normal),
                          "vpl_intensity": self.device.upload(v.intensity)}
        return self._vpls

    def scratch(self, name: str, dtype, rows: int, row: tuple[int, ...] = (),
                what: str | None = None) -> DeviceArray:
        """A scratch array of at least rows rows (kept for the next launch, grown when one needs
        more); what: the parameter to name when it does not fit the device."""
        have = self._scratch.get(name)
        if (have is None or have.rows < rows or have.row != tuple(row)
                or have.dtype != np.dtype(dtype)):
            if what is not None:
                nbytes = array_bytes(dtype, rows, row)
                self.device.check_fits(nbytes, nbytes, what)
            self._scratch[name] = have = self.device.array(dtype, rows, row)
        return have

    def kernel_args(self, offset: int) -> dict:
        """The arguments every shading kernel takes, by name (kernels/include/shading.h's convention):
        the pixel range start, the G-buffer, the clamp, the BVH and the three outputs."""
        return {"offset": offset, "n_pixels": self.n_pixels, **self.g_arrays,
                "dmin2": self.dmin2, "ray_eps": self.scene.eps, "nodes": self.scene.nodes,
                "out": self.out, "rays": self.rays, "clusters": self.clusters}


class ShadingMethod:
    """The interface every method implements (the base holds the optional parts' defaults).
    Methods are frozen dataclasses whose fields but seed are declared parameters
    (`error: float = ERROR.field()`): each cast and checked by its declaration in __post_init__,
    never changed after.

    name: its registry name; kernel_files: the .cl files it uses, built before timing; params:
    its parameters (methods/params.py), read from its fields."""
    name: ClassVar[str]
    kernel_files: ClassVar[tuple[str, ...]]
    params: ClassVar[tuple[Param, ...]] = DeclaredParams()

    def __post_init__(self):
        """Every declared field cast and checked by its Param (a UserError naming the option);
        a method that needs more extends it."""
        for p in self.params:
            object.__setattr__(self, p.name, p.checked(getattr(self, p.name)))

    def build(self, vpls, device: Device | None = None) -> Structure:
        """The structure of a VPL set (vpl.VPLs), with its build statistics, as host arrays;
        device: where a method that builds on a device builds (the render's first device),
        None where the caller has none (such a method then refuses, naming --tree-build)."""
        raise NotImplementedError

    def prepare(self, device: Device) -> None:
        """Build what build(vpls, device) runs on device, so that it is not timed with the
        structure (the default: nothing)."""

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        """A guess of the shadow rays per pixel (or of the per-pixel memory in the same
        currency, where a method's scratch memory binds first), to size pixel batches so that
        one launch traces about ray_budget rays."""
        raise NotImplementedError

    def groups(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray] | None:
        """None (the default): the method shades pixel by pixel and a launch's offset and count
        are pixels. Otherwise (order, bounds): (n,) int64 pixel ids and (k + 1,) int64
        boundaries, group g being the pixels order[bounds[g]:bounds[g + 1]]; then offset and
        count are groups, and every group is shaded whole by one launch."""
        return None

    def outputs(self, n_pixels: int) -> dict[str, Output]:
        """The arrays the kernel writes beside the image, by kernel argument name."""
        return {}

    def batch(self, structure: Structure, gbuf: GBuffer, offset: int, count: int) -> Batch | None:
        """Host arrays of the launch of groups [offset, offset + count); None (the default):
        the launch needs none."""
        return None

    def enqueue(self, inputs: ShadeInputs, structure: Structure, batch: Batch | None,
                offset: int, count: int) -> cl.Event:
        """Shade pixels [offset, offset + count) (or those groups, see groups) into inputs.out,
        .rays, .clusters and .outputs."""
        raise NotImplementedError

    def read_rows(self, rows: dict[str, np.ndarray], structure: Structure, batch: Batch | None,
                  offset: int, count: int) -> tuple[dict, dict, dict]:
        """(pixel rows, group rows, counts) of a launch: its diagnostics by name, one row per
        pixel of the launch and one per group, and its counts (summed over the launches), from
        its outputs' rows read back (by argument name). The default: no diagnostics."""
        return {}, {}, {}
