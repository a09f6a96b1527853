"""The scene on a device: BVH, triangles and materials in BVH order, emitter sampling table, and
the surfaces beyond Lambertian (kernels/include/surface.h) where the scene has any."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..base.arrays import LUMINANCE, int_bits, padded4
from ..structures.bvh import BVH, device_nodes, device_triangles
from ..device.opencl import Device, DeviceArray
from ..device.kernel_constants import SURFACE_ROWS
from ..scene.loader import Scene, triangle_areas
from ..scene.surface import SRGB_TABLE, Surface

RAY_EPSILON = 2e-5    # ray-origin offset, as a fraction of the scene diagonal ...
ULP_EPSILON = 1e-6    # ... and at least ~8 float32 ulps of the largest coordinate


@dataclass
class DeviceScene:
    """Buffers every kernel shares. nodes: the BVH in the traversal layout (bvh.device_nodes, its
    leaves' triangles included); tris: 3 float4 each (v0, e1, e2), for normals and sampling;
    albedo, emission: float4 per triangle; all in BVH order. emitter_cdf: (k,) float32
    inclusive CDF over the emitter triangles ∝ luminance power, emitter_tri: (k,) int32 their
    BVH-order indices, total_power: sum of luminance(Le) * area (scene units^2).
    surface: the kernels' surface arguments (kernels/include/surface.h: has_surface, surface, tex_info,
    texels, srgb), one-element buffers and has_surface 0 for a scene without Scene.surface;
    texel_bytes, surface_bytes: their sizes, upload_seconds: the time to pack and upload them.
    cutouts: whether nodes holds alpha cut-outs (kernels/include/bvh.h), the build variant its
    kernels need: a kernel that reads these buffers comes from device_for(device)."""
    nodes: DeviceArray
    tris: DeviceArray
    albedo: DeviceArray
    emission: DeviceArray
    emitter_cdf: DeviceArray
    emitter_tri: DeviceArray
    n_emitters: int
    total_power: float
    eps: float
    diagonal: float
    surface: dict
    texel_bytes: int = 0
    surface_bytes: int = 0
    upload_seconds: float = 0.0
    cutouts: bool = False

    @staticmethod
    def variant_of(scene: Scene) -> dict:
        """The build-variant flags (device/variants.py) the kernels of scene's buffers need."""
        return {"cutouts": scene.surface is not None and scene.surface.has_cutouts}

    @classmethod
    def device_for_scene(cls, device: Device, scene: Scene) -> Device:
        """device's twin whose kernels read the buffers of scene (for builds before the upload)."""
        return device.with_variant(**cls.variant_of(scene))

    def device_for(self, device: Device) -> Device:
        """device's twin (the same context and queue) whose kernels read these buffers: its
        own variant with this scene's flags."""
        return device.with_variant(cutouts=self.cutouts)

    @classmethod
    def upload(cls, device: Device, scene: Scene, bvh: BVH) -> "DeviceScene":
        tris = scene.triangles[bvh.order]
        emission = scene.emission[bvh.order]
        lum = emission.astype(np.float64) @ LUMINANCE
        power = lum * triangle_areas(tris)
        emitters = np.flatnonzero(power > 0).astype(np.int32)
        cdf = np.cumsum(power[emitters])
        total = float(cdf[-1])
        cdf = (cdf / total).astype(np.float32)
        cdf[-1] = 1.0
        diag = scene.diagonal
        eps = max(RAY_EPSILON * diag, ULP_EPSILON * float(np.abs(scene.triangles).max()))
        t0 = time.perf_counter()
        rows, tex_info, texels = surface_records(scene.surface, bvh.order)
        surface = {"has_surface": int(scene.surface is not None),
                   "surface": device.upload(rows), "tex_info": device.upload(tex_info),
                   "texels": device.upload(texels), "srgb": device.upload(SRGB_TABLE)}
        device.queue.finish()
        upload_seconds = time.perf_counter() - t0
        cutouts = cls.variant_of(scene)["cutouts"]
        nodes = device_nodes(bvh, scene.triangles, header_rows=int(cutouts))
        if cutouts:
            nodes = cutout_rows(nodes, scene.surface.take(bvh.order))
        return cls(
            nodes=device.upload(nodes),
            tris=device.upload(device_triangles(scene.triangles, bvh)),
            albedo=device.upload(padded4(scene.albedo[bvh.order])),
            emission=device.upload(padded4(emission)),
            emitter_cdf=device.upload(cdf),
            emitter_tri=device.upload(emitters),
            n_emitters=len(emitters), total_power=total,
            eps=eps, diagonal=diag, surface=surface,
            texel_bytes=texels.nbytes if scene.surface is not None else 0,
            surface_bytes=rows.nbytes if scene.surface is not None else 0,
            upload_seconds=upload_seconds, cutouts=cutouts)


def cutout_rows(nodes: np.ndarray, surface: Surface) -> np.ndarray:
    """The nodes of a device_nodes(..., header_rows=1) layout with kernels/include/bvh.h's cut-out
    header, records and masks: surface in BVH order; each texture of a cut-out triangle becomes
    a mask of its alpha bytes."""
    n = len(surface)
    used = sorted(set(surface.texture[surface.alpha_cutoff > 0].tolist()))
    mask_of = {t: k for k, t in enumerate(used)}
    records = np.zeros((n, 2, 4), np.float32)
    records[:, 0] = surface.uv[:, :2].reshape(n, 4)
    records[:, 1, :2] = surface.uv[:, 2]
    cut = (surface.alpha_cutoff > 0) & (surface.texture >= 0)
    records[:, 1, 2] = int_bits(np.array([mask_of.get(t, 0) for t in surface.texture]))
    records[:, 1, 3] = np.where(cut, surface.alpha_cutoff, 0)
    first_record = len(nodes)
    first_mask = first_record + 2 * n
    first_bytes = first_mask + len(used)
    table, chunks, row = [], [], first_bytes
    for t in used:
        tex = surface.textures[t]
        alpha = tex.texels[..., 3].ravel()
        alpha = np.concatenate([alpha, np.zeros(-len(alpha) % 16, np.uint8)])
        table.append([row, tex.width, tex.height, tex.wrap])
        chunks.append(alpha.view(np.float32).reshape(-1, 4))
        row += len(chunks[-1])
    out = np.concatenate([nodes, records.reshape(-1, 4),
                          np.asarray(table, np.int32).reshape(-1, 4).view(np.float32),
                          *chunks])
    out[0, :2] = int_bits(np.array([first_record, first_mask]))
    return out


def surface_records(surface: Surface | None, order: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface in kernels/include/surface.h's layout, triangles in BVH order (order): rows
    (n * SURFACE_ROWS, 4) float32, tex_info (k, 4) int32, texels (m, 4) uint8 (all textures,
    one after the other); one-element arrays for None."""
    if surface is None:
        return (np.zeros((1, 4), np.float32), np.zeros((1, 4), np.int32),
                np.zeros((1, 4), np.uint8))
    s = surface.take(order)
    n = len(s)
    rows = np.zeros((n, SURFACE_ROWS, 4), np.float32)
    rows[:, :3, :3] = s.normals
    rows[:, 0, 3] = s.single_sided
    rows[:, 3] = s.uv[:, :2].reshape(n, 4)
    rows[:, 4, :2] = s.uv[:, 2]
    rows[:, 4, 2] = int_bits(s.texture)
    rows[:, 4, 3] = int_bits(s.kind)
    rows[:, 5, :3] = s.tint
    rows[:, 5, 3] = s.ior
    sizes = [t.width * t.height for t in s.textures]
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if sizes else []
    tex_info = np.array([[f, t.width, t.height, t.wrap] for f, t in zip(first, s.textures)],
                        dtype=np.int32).reshape(-1, 4)
    texels = (np.concatenate([t.texels.reshape(-1, 4) for t in s.textures])
              if s.textures else np.zeros((1, 4), np.uint8))
    return (rows.reshape(-1, 4), tex_info if len(tex_info) else np.zeros((1, 4), np.int32),
            texels)
