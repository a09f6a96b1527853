"""Ways of answering "which lights does this shading point see, and how": one interface.

A method turns a VPL set into whatever structure it needs (`build`) and then shades pixel
ranges of a G-buffer (`enqueue`), tracing one shadow ray per light or cluster it evaluates.
Every method receives the same ShadeInputs: G-buffer, VPLs, BVH and clamp. Methods are found by
name in METHODS (`make_method`); a new method is one module here and one entry there, and runs
the consistency tests every method runs (tests/test_methods.py)."""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pyopencl as cl

from ..device import Device
from ..device_scene import DeviceScene
from ..errors import UserError


@dataclass
class ShadeInputs:
    """Device buffers shared by every method. G-buffer: float4 per pixel (position with w = 1 on
    a hit, normal facing the camera, albedo, emission); VPLs: float4 per VPL (position, normal,
    intensity), uploaded on first use (`vpl_buffers`), since methods that reorder the VPLs keep
    their own copy; out: float4 radiance per pixel; rays: uint32 shadow rays per pixel; clusters:
    uint32 lights or clusters evaluated per pixel."""
    device: Device
    scene: DeviceScene
    n_pixels: int
    g_pos: cl.Buffer
    g_normal: cl.Buffer
    g_albedo: cl.Buffer
    g_emission: cl.Buffer
    vpls: object                 # VPLs, on the host
    dmin2: float                 # squared clamp distance (scene units^2)
    out: cl.Buffer
    rays: cl.Buffer
    clusters: cl.Buffer
    _vpl_buffers: dict | None = None

    @property
    def n_vpls(self) -> int:
        return len(self.vpls)

    def vpl_buffers(self) -> dict[str, cl.Buffer]:
        """The VPLs in their own order on this device: vpl_pos, vpl_normal, vpl_intensity."""
        if self._vpl_buffers is None:
            v = self.vpls
            self._vpl_buffers = {"vpl_pos": self.device.to_device(v.position),
                                 "vpl_normal": self.device.to_device(v.normal),
                                 "vpl_intensity": self.device.to_device(v.intensity)}
        return self._vpl_buffers

    def kernel_args(self, offset: int) -> dict:
        """The arguments every shading kernel takes, by name (kernels/shading.h's convention):
        the pixel range start, the G-buffer, the clamp, the BVH and the three outputs."""
        s = self.scene
        return {"offset": offset, "n_pixels": self.n_pixels, "g_pos": self.g_pos,
                "g_normal": self.g_normal, "g_albedo": self.g_albedo,
                "g_emission": self.g_emission, "dmin2": self.dmin2, "ray_eps": s.eps,
                "nodes": s.nodes, "out": self.out, "rays": self.rays,
                "clusters": self.clusters}


class ShadingMethod:
    """The interface every method implements (the base holds the optional parts' defaults).

    name: its registry name; kernel_files: the .cl files it uses, built before timing."""
    name: str
    kernel_files: tuple[str, ...]

    def build(self, device: Device, vpls) -> dict:
        """Build the structures of the VPL set for device (host structures once per VPL set,
        buffers per device); returns build statistics (JSON-ready), among them "host_build_s":
        the seconds of the host (numpy) build of the structure, 0 when there is none."""
        raise NotImplementedError

    def rays_per_pixel(self, n_vpls: int, ray_budget: int) -> float:
        """A guess of the shadow rays per pixel (or of the per-pixel memory in the same
        currency, where a method's scratch memory binds first), to size pixel batches so that
        one launch traces about ray_budget rays."""
        raise NotImplementedError

    def pixel_groups(self, gbuf) -> tuple[np.ndarray, np.ndarray] | None:
        """Called once the G-buffer (render.GBuffer) is traced, before `build`. None (the
        default): the method shades pixel by pixel and enqueue's offset and count are pixels.
        Otherwise (order, bounds): (n,) int64 pixel ids and (k + 1,) int64 boundaries, group g
        being the pixels order[bounds[g]:bounds[g + 1]]; then enqueue's offset and count are
        groups, and every group is shaded whole by one device."""
        return None

    def enqueue(self, device: Device, inputs: ShadeInputs, offset: int, count: int) -> cl.Event:
        """Shade pixels [offset, offset + count) (or those groups, see pixel_groups) into
        inputs.out, .rays and .clusters."""
        raise NotImplementedError

    def finish(self, device: Device, n_pixels: int, owned: np.ndarray) -> dict:
        """After shading on device, which shaded the pixels where owned ((n_pixels,) bool):
        statistics of those pixels, summed over the devices (counts)."""
        return {}

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per-pixel arrays the method records beside the image (after `finish` on every
        device), by name; see each method's docstring."""
        return {}

    def __getstate__(self) -> dict:
        """Pickled (a built method sent to other processes, wspd_cl/distributed.py) with its
        host structures and without its per-device state (dicts keyed by Device, made again by
        `build` there, which finds the host structures built for the same VPL object)."""
        return {k: {} if isinstance(v, dict) and any(isinstance(d, Device) for d in v) else v
                for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class MethodSpec:
    """A method in the registry: make(seed=..., **params) builds it; params: the names of its
    parameters (CLI options --name); knob: the parameter the bench sweeps, and its default;
    map_label: what --cluster-map shows for it."""
    name: str
    summary: str
    make: Callable[..., ShadingMethod]
    knob: str | None = None
    knob_default: float | None = None
    map_label: str = "clusters per pixel"

    @property
    def params(self) -> tuple[str, ...]:
        return tuple(p for p in inspect.signature(self.make).parameters if p != "seed")


def _registry() -> dict[str, MethodSpec]:
    from .brute import BruteForce
    from .lightcuts import DEFAULT_ERROR, Lightcuts
    from .wspd import DEFAULT_EPS, OctreeClusters
    from .wspd_lit import WspdLit
    from .wspd_tiles import WspdTiles
    specs = [
        MethodSpec("brute", "every VPL with a shadow ray (the reference)", BruteForce,
                   map_label="VPLs per pixel"),
        MethodSpec("lightcuts", "error-bounded cuts through a light tree", Lightcuts,
                   "error", DEFAULT_ERROR, "cut size per pixel"),
        MethodSpec("wspd", "clusters from the well-separated pair decomposition of the VPLs' "
                   "octree", OctreeClusters.wspd, "eps", DEFAULT_EPS),
        MethodSpec("octree-cut", "the same octree and test, top-down from the root",
                   OctreeClusters.octree_cut, "eps", DEFAULT_EPS),
        MethodSpec("wspd-lit", "lighting-aware clusters: a normal-separated light tree cut per "
                   "pixel by an error bound relative to the pixel's estimate", WspdLit,
                   "error", DEFAULT_ERROR),
        MethodSpec("wspd-tiles", "pairs of pixel nodes (image tiles) and lit-tree nodes: one "
                   "error-bounded decision and shared shadow rays for a whole pixel node",
                   WspdTiles, "error", DEFAULT_ERROR, "light clusters per pixel"),
    ]
    return {s.name: s for s in specs}


METHODS: dict[str, MethodSpec] = _registry()
METHOD_NAMES = tuple(METHODS)
DEFAULT_METHOD = "wspd-tiles"   # render's default: the fastest at equal error (docs/results.md)


def method_spec(name: str) -> MethodSpec:
    """The registry entry of name; UserError naming the known ones if there is none."""
    if name not in METHODS:
        raise UserError(f"unknown method '{name}' (choose from {', '.join(METHOD_NAMES)})")
    return METHODS[name]


def make_method(name: str, *, seed: int = 0, **params) -> ShadingMethod:
    """A method by name, with its parameters (None: the default); e.g. make_method("wspd",
    eps=0.5), make_method("lightcuts", error=0.02, max_cut=1000). A parameter the method does
    not take is a UserError."""
    spec = method_spec(name)
    given = {k: v for k, v in params.items() if v is not None}
    unknown = [k for k in given if k not in spec.params]
    if unknown:
        takers = {k: [s.name for s in METHODS.values() if k in s.params] for k in unknown}
        raise UserError("; ".join(f"--{k.replace('_', '-')} applies to --method "
                                  f"{' or '.join(takers[k]) or '(none)'}, not {name}"
                                  for k in unknown))
    return spec.make(seed=seed, **given)
