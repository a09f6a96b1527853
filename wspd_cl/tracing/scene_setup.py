"""The setup every render, bench and tool starts from, written once: the scene's BVH, the scene
packed (PackedScene) and uploaded to each device (whose build variant the packed scene
knows), the kernels built there, and one VPL set traced on the first device, with the
settings they were made at."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from ..base.settings import RenderSettings
from ..device.opencl import Device
from ..scene.loader import Scene
from ..structures.bvh import BVH, build_bvh
from .packed_scene import DeviceScene, PackedScene
from .vpls import VPLs, generate_vpls


@dataclass(eq=False)
class SceneSetup:
    """A scene ready to shade: scene, its bvh, packed (the host arrays every device uploads),
    dscenes (packed on each device of the setup, in order), vpls (one set for every method
    that shades from it), settings (what they were made at) and stats: bvh_build_s,
    bvh_nodes, bvh_depth, scene_pack_s, scene_upload_s, kernel_build_s, vpl_generation_s,
    vpl_generation_kernel_s, vpls, light_paths (and, for a scene with surfaces, textures,
    texture_bytes, surface_bytes, surface_upload_s)."""
    scene: Scene
    bvh: BVH
    packed: PackedScene
    dscenes: list[DeviceScene]
    vpls: VPLs
    settings: RenderSettings
    stats: dict = field(default_factory=dict)

    @property
    def dscene(self) -> DeviceScene:
        """The scene on the first device (where the VPLs were traced)."""
        return self.dscenes[0]

    def render_args(self, **settings) -> dict:
        """The keywords of pipeline.render.render that make a render shade from this setup
        (settings, vpls, bvh, packed), its settings with the given fields changed."""
        return {"settings": replace(self.settings, **settings), "vpls": self.vpls,
                "bvh": self.bvh, "packed": self.packed}


def set_up_scene(scene: Scene, devices: Device | list[Device],
                 settings: RenderSettings | None = None, *, vpls: VPLs | None = None,
                 bvh: BVH | None = None, packed: PackedScene | None = None,
                 kernel_files: tuple[str, ...] = ()) -> SceneSetup:
    """scene set up on devices (one or a list) at settings (default: the scene's): the BVH
    (unless given), the scene packed (unless given: a PackedScene of that BVH) and uploaded to
    every device, primary.cl and kernel_files built on every device (and vpl.cl on the first
    where the VPLs are traced; builds are timed apart from the rest), and settings' VPL set
    traced on the first device (unless vpls is given)."""
    devices = list(devices) if isinstance(devices, (list, tuple)) else [devices]
    settings = scene.settings if settings is None else settings
    stats: dict = {}
    t0 = time.perf_counter()
    if bvh is None:
        bvh = build_bvh(scene.triangles)
    stats["bvh_build_s"] = time.perf_counter() - t0
    stats["bvh_nodes"], stats["bvh_depth"] = int(len(bvh.nodes)), int(bvh.depth)
    packed_here = packed is None
    if packed_here:
        packed = PackedScene.pack(scene, bvh)
    dscenes = [packed.to_device(d) for d in devices]
    stats["scene_pack_s"] = packed.pack_s if packed_here else 0.0
    stats["scene_upload_s"] = sum(d.upload_s for d in dscenes)
    if packed.has_surface:      # textures, shading normals, mirrors, glass
        stats["textures"] = len(scene.surface.textures)
        stats["texture_bytes"], stats["surface_bytes"] = packed.texel_bytes, packed.surface_bytes
        stats["surface_upload_s"] = stats["scene_pack_s"] + dscenes[0].upload_s
    t0 = time.perf_counter()
    for k, d in enumerate(dscenes):
        first = (("vpl.cl",) if vpls is None else ()) + ("primary.cl",) if k == 0 else ()
        for filename in first + tuple(kernel_files):
            d.device.programs.program(filename)
    stats["kernel_build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    vpl_kernel_s = 0.0
    if vpls is None:
        vpls, vpl_kernel_s = generate_vpls(dscenes[0], settings)
        vpls.scene = scene.fingerprint()
    stats["vpl_generation_s"] = time.perf_counter() - t0
    stats["vpl_generation_kernel_s"] = vpl_kernel_s
    stats["vpls"], stats["light_paths"] = len(vpls), int(vpls.n_paths)
    return SceneSetup(scene, bvh, packed, dscenes, vpls, settings, stats)
