"""The scene as the kernels read it: packed once on the host (PackedScene: numpy arrays only,
picklable, what a distributed render sends), then uploaded in one step to each device
(PackedScene.to_device -> DeviceScene, which holds the build variant its buffers need).

What is packed: the BVH in the traversal layout (its leaves' triangles included, and the alpha
cut-out rows where the scene has cut-outs), the triangles, albedo and emission in BVH order,
the emitter sampling table, the surfaces beyond Lambertian (kernels/include/surface.h) where
the scene has any, the camera and the ray offset."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..base.arrays import LUMINANCE, padded4
from ..device.opencl import Device, DeviceArray
from ..scene.loader import Camera, Scene, triangle_areas
from ..scene.surface import SRGB_TABLE, surface_records
from ..structures.bvh import BVH, device_nodes, device_triangles

RAY_EPSILON = 2e-5    # ray-origin offset, as a fraction of the scene diagonal ...
ULP_EPSILON = 1e-6    # ... and at least ~8 float32 ulps of the largest coordinate

# The arrays of a PackedScene every kernel that traces the scene reads, by argument name.
TRACED_ARRAYS = ("nodes", "tris", "albedo", "emission")
SURFACE_ARRAYS = ("surface", "tex_info", "texels", "srgb")     # kernels/include/surface.h


@dataclass(frozen=True, eq=False)
class PackedScene:
    """A scene and its BVH in the kernels' layouts, host arrays only. nodes: the BVH in the
    traversal layout (bvh.device_nodes, with kernels/include/bvh.h's cut-out rows where
    cutouts); tris: 3 float4 rows per triangle (v0, e1, e2); albedo, emission: (t, 4) float32;
    all in BVH order (order: (t,) int64 the scene's triangle of each). emitter_cdf: (k,)
    float32 inclusive CDF over the emitter triangles, proportional to luminance power;
    emitter_tri: (k,) int32 their BVH-order indices; total_power: the sum of luminance(Le) x
    area (scene units^2). surface, tex_info, texels: kernels/include/surface.h's records (rows
    (t * SURFACE_ROWS, 4) float32, (m, 4) int32, (b, 4) uint8; one-element arrays and
    has_surface 0 for a scene without Scene.surface), srgb its lookup table. eps: the ray
    offset and diagonal: the bounding box's diagonal (scene units); camera: the scene's;
    variant_flags: the build-variant flags (device/variants.py) of the kernels that read these
    arrays;
    texel_bytes, surface_bytes: the surface's sizes; pack_s: the seconds packing took."""
    nodes: np.ndarray
    tris: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    emitter_cdf: np.ndarray
    emitter_tri: np.ndarray
    total_power: float
    surface: np.ndarray
    tex_info: np.ndarray
    texels: np.ndarray
    has_surface: bool
    order: np.ndarray
    eps: float
    diagonal: float
    camera: Camera
    variant_flags: dict = field(default_factory=dict)
    texel_bytes: int = 0
    surface_bytes: int = 0
    pack_s: float = 0.0

    @classmethod
    def pack(cls, scene: Scene, bvh: BVH) -> "PackedScene":
        """scene's triangles, materials, emitters and surfaces in bvh's order."""
        t0 = time.perf_counter()
        tris = scene.triangles[bvh.order]
        emission = scene.emission[bvh.order]
        power = (emission.astype(np.float64) @ LUMINANCE) * triangle_areas(tris)
        emitters = np.flatnonzero(power > 0).astype(np.int32)
        cdf = np.cumsum(power[emitters])
        total = float(cdf[-1])
        cdf = (cdf / total).astype(np.float32)
        cdf[-1] = 1.0
        diag = scene.diagonal
        eps = max(RAY_EPSILON * diag, ULP_EPSILON * float(np.abs(scene.triangles).max()))
        surface = None if scene.surface is None else scene.surface.take(bvh.order)
        rows, tex_info, texels = surface_records(surface)
        flags = scene_variant_flags(scene)
        nodes = device_nodes(bvh, scene.triangles, cutouts=surface if flags["cutouts"] else None)
        has_surface = surface is not None
        return cls(nodes=nodes, tris=device_triangles(scene.triangles, bvh),
                   albedo=padded4(scene.albedo[bvh.order]), emission=padded4(emission),
                   emitter_cdf=cdf, emitter_tri=emitters, total_power=total,
                   surface=rows, tex_info=tex_info, texels=texels, has_surface=has_surface,
                   order=np.asarray(bvh.order), eps=eps, diagonal=diag, camera=scene.camera,
                   variant_flags=flags,
                   texel_bytes=texels.nbytes if has_surface else 0,
                   surface_bytes=rows.nbytes if has_surface else 0,
                   pack_s=time.perf_counter() - t0)

    def to_device(self, device: Device) -> "DeviceScene":
        """These arrays on device, with the twin of device (the same context and queue) whose
        kernels read them: device's own variant with this scene's flags set as variant_flags
        says."""
        t0 = time.perf_counter()
        names = TRACED_ARRAYS + ("emitter_cdf", "emitter_tri") + SURFACE_ARRAYS
        host = {k: getattr(self, k) for k in names if k != "srgb"} | {"srgb": SRGB_TABLE}
        twin, arrays = device.upload_for_variant(host, self.variant_flags)
        surface = {"has_surface": int(self.has_surface),
                   **{k: arrays.pop(k) for k in SURFACE_ARRAYS}}
        device.queue.finish()
        return DeviceScene(device=twin, packed=self, surface=surface,
                           upload_s=time.perf_counter() - t0, **arrays)


@dataclass(eq=False)
class DeviceScene:
    """A PackedScene on one device: its arrays as DeviceArrays (nodes, tris, albedo, emission,
    emitter_cdf, emitter_tri; surface: the kernels' surface arguments by name, has_surface
    among them), device: the device whose kernels read them (its build variant the scene's),
    packed: the host arrays (their scalars: eps, diagonal, total_power, camera),
    upload_s: the seconds of the upload."""
    device: Device
    packed: PackedScene
    nodes: DeviceArray
    tris: DeviceArray
    albedo: DeviceArray
    emission: DeviceArray
    emitter_cdf: DeviceArray
    emitter_tri: DeviceArray
    surface: dict = field(default_factory=dict)
    upload_s: float = 0.0

    @property
    def eps(self) -> float:
        return self.packed.eps

    @property
    def diagonal(self) -> float:
        return self.packed.diagonal

    @property
    def n_emitters(self) -> int:
        return len(self.packed.emitter_tri)

    @property
    def total_power(self) -> float:
        return self.packed.total_power

    def traced_args(self) -> dict:
        """The kernel arguments of a kernel that traces the scene with its materials, by name:
        nodes, tris, albedo, emission and the surface's."""
        return {"nodes": self.nodes, "tris": self.tris, "albedo": self.albedo,
                "emission": self.emission, **self.surface}


def scene_variant_flags(scene: Scene) -> dict[str, bool]:
    """The build-variant flags (device/variants.py) of the kernels that read scene's packed
    arrays: cut-outs where a surface has any."""
    return {"cutouts": bool(scene.surface is not None and scene.surface.has_cutouts)}


def upload_scene(device: Device, scene: Scene, bvh: BVH) -> DeviceScene:
    """scene packed with bvh and uploaded to device (PackedScene.pack(...).to_device(device))."""
    return PackedScene.pack(scene, bvh).to_device(device)
