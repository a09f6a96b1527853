"""The rendering pipeline: scene -> BVH -> VPLs -> G-buffer -> a method's shading -> image."""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pyopencl as cl

from .bvh import BVH, build_bvh
from .device import Device, event_seconds, opencl_error
from .device_scene import DeviceScene
from .methods import Method, ShadeInputs
from .scene import Scene
from .vpl import VPLs, generate_vpls

RAYS_PER_BATCH = 1 << 23     # shadow rays per kernel launch: keeps launches ~1 s on a CPU


@dataclass
class GBuffer:
    """float4 per pixel, row-major, y = 0 at the top: position (w = 1 on a hit), normal facing
    the camera, albedo, emitted radiance towards the camera."""
    pos: object
    normal: object
    albedo: object
    emission: object
    width: int
    height: int
    seconds: float


def camera_vectors(scene: Scene, width: int, height: int) -> tuple[np.ndarray, ...]:
    """origin, forward (unit), right and up scaled to the image plane at distance 1 (float4)."""
    cam = scene.camera
    pos, at, up = (np.asarray(v, dtype=np.float64) for v in (cam.position, cam.look_at, cam.up))
    forward = (at - pos) / np.linalg.norm(at - pos)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    tan_half = math.tan(math.radians(cam.fov) / 2)
    vecs = (pos, forward, right * tan_half * width / height, true_up * tan_half)
    return tuple(np.append(v, 0.0).astype(np.float32) for v in vecs)


def primary_gbuffer(device: Device, dscene: DeviceScene, scene: Scene, width: int, height: int) -> GBuffer:
    n = width * height
    bufs = [device.empty(n * 16) for _ in range(4)]
    kernel = device.programs.kernel("primary.cl", "primary_rays")
    origin, forward, right, up = camera_vectors(scene, width, height)
    ev = kernel(device.queue, (n,), None, np.int32(width), np.int32(height),
                origin, forward, right, up, dscene.nodes, dscene.tris, dscene.albedo,
                dscene.emission, *bufs)
    ev.wait()
    return GBuffer(*bufs, width, height, event_seconds([ev]))


@dataclass
class RenderResult:
    """image: (height, width, 3) float32 linear radiance; rays: (height, width) uint32 shadow
    rays traced per pixel; clusters: (height, width) uint32 lights or clusters evaluated per
    pixel; stats: timings (seconds) and counts, JSON-ready (clusters per pixel over the pixels
    that see a surface)."""
    image: np.ndarray
    rays: np.ndarray
    clusters: np.ndarray
    vpls: VPLs
    stats: dict = field(default_factory=dict)


def render(scene: Scene, devices, method: Method, *, resolution: tuple[int, int],
           vpl_count: int, max_bounces: int, seed: int, clamp: float,
           vpls: VPLs | None = None, bvh: BVH | None = None, progress: bool = False) -> RenderResult:
    """Render scene with method on one Device or a list of them. Pass vpls to reuse a VPL set
    (then vpl_count, max_bounces and seed are not used) and bvh to reuse a BVH.

    With several devices the VPLs are drawn on the first one and every device shades batches of
    pixels taken from one shared queue (dynamic load balancing); each pixel is shaded by exactly
    one device, from the same VPLs, BVH and clamp."""
    devices = list(devices) if isinstance(devices, (list, tuple)) else [devices]
    stats: dict = {"scene": scene.name, "method": method.name,
                   "device": " + ".join(d.name for d in devices),
                   "resolution": list(resolution), "triangles": int(len(scene.triangles))}
    t0 = time.perf_counter()
    for k, device in enumerate(devices):          # not timed below; VPLs are drawn on the first
        for filename in (("vpl.cl",) if k == 0 and vpls is None else ()) + ("primary.cl",
                                                                           *method.kernel_files):
            device.programs.program(filename)
    stats["kernel_build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if bvh is None:
        bvh = build_bvh(scene.triangles)
    stats["bvh_build_s"] = time.perf_counter() - t0
    stats["bvh_nodes"], stats["bvh_depth"] = int(len(bvh.nodes)), int(bvh.depth)
    dscenes = [DeviceScene.upload(device, scene, bvh) for device in devices]

    t0 = time.perf_counter()
    vpl_kernel_s = 0.0
    if vpls is None:
        vpls, vpl_kernel_s = generate_vpls(devices[0], dscenes[0], vpl_count, max_bounces, seed)
        vpls.scene = scene.fingerprint()
    stats["vpl_generation_s"] = time.perf_counter() - t0
    stats["vpl_generation_kernel_s"] = vpl_kernel_s
    stats["vpls"], stats["light_paths"] = len(vpls), int(vpls.n_paths)
    stats["clamp"] = clamp

    width, height = resolution
    n = width * height
    t0 = time.perf_counter()
    inputs, gbufs = [], []
    for device, dscene in zip(devices, dscenes):
        device.check_fits(n * (5 * 16 + 4) + 3 * 16 * len(vpls), n * 16,
                          f"--resolution {width}x{height}")
        gbuf = primary_gbuffer(device, dscene, scene, width, height)
        gbufs.append(gbuf)
        inputs.append(ShadeInputs(
            scene=dscene, n_pixels=n, g_pos=gbuf.pos, g_normal=gbuf.normal, g_albedo=gbuf.albedo,
            g_emission=gbuf.emission, vpl_pos=device.to_device(vpls.position),
            vpl_normal=device.to_device(vpls.normal), vpl_intensity=device.to_device(vpls.intensity),
            n_vpls=len(vpls), dmin2=float((clamp * dscene.diagonal) ** 2),
            out=device.empty(n * 16), rays=device.empty(n * 4), clusters=device.empty(n * 4)))
    stats["gbuffer_s"] = time.perf_counter() - t0
    stats["gbuffer_kernel_s"] = sum(g.seconds for g in gbufs)

    t0 = time.perf_counter()
    for device in devices:
        stats.update(method.build(device, vpls))
    stats["method_build_s"] = time.perf_counter() - t0

    batch = int(min(n, max(256, RAYS_PER_BATCH // max(1.0, method.rays_per_batch(len(vpls))))))
    if len(devices) > 1:      # enough batches in the queue for the devices to balance the load
        batch = max(64, min(batch, n // (8 * len(devices))))
    t0 = time.perf_counter()
    owner, events = _shade_batches(devices, inputs, method, n, batch, progress)
    stats["render_s"] = time.perf_counter() - t0

    image = np.zeros((n, 3), np.float32)
    rays = np.zeros(n, np.uint32)
    clusters = np.zeros(n, np.uint32)
    per_device = []
    for i, (device, inp) in enumerate(zip(devices, inputs)):
        mine = owner == i
        image[mine] = device.from_device(inp.out, np.float32, (n, 4))[mine, :3]
        rays[mine] = device.from_device(inp.rays, np.uint32, n)[mine]
        clusters[mine] = device.from_device(inp.clusters, np.uint32, n)[mine]
        if hasattr(method, "finish"):
            for key, value in method.finish(device, n, mine).items():
                stats[key] = stats.get(key, 0) + value
        per_device.append({"device": device.name, "pixels": int(mine.sum()),
                           "batches": len(events[i]), "kernel_s": event_seconds(events[i])})
    hit = device.from_device(gbufs[-1].pos, np.float32, (n, 4))[:, 3] > 0.5
    stats["devices"] = per_device
    stats["render_kernel_s"] = sum(d["kernel_s"] for d in per_device)
    stats["shadow_rays"] = int(rays.sum(dtype=np.int64))
    stats["shadow_rays_per_pixel"] = stats["shadow_rays"] / n
    per_hit = clusters[hit] if hit.any() else np.zeros(1)
    stats["clusters_per_pixel"] = {"mean": float(per_hit.mean()),
                                   "p95": float(np.percentile(per_hit, 95)),
                                   "max": int(per_hit.max())}
    return RenderResult(image.reshape(height, width, 3), rays.reshape(height, width),
                        clusters.reshape(height, width), vpls, stats)


def _shade_batches(devices, inputs, method, n: int, batch: int, progress: bool):
    """Shade pixel batches [offset, offset + batch) from one queue, one thread per device.
    Returns (owner: (n,) int8 index of the device that shaded each pixel, events per device)."""
    import threading

    from tqdm import tqdm
    todo = list(range(0, n, batch))[::-1]
    lock = threading.Lock()
    owner = np.full(n, -1, np.int8)
    events: list[list] = [[] for _ in devices]
    failures: list[BaseException] = []
    with tqdm(total=n, unit="px", unit_scale=True, disable=not progress, leave=False,
              desc=method.name) as bar:
        def work(i):
            try:
                while not failures:
                    with lock:
                        if not todo:
                            return
                        offset = todo.pop()
                    count = min(batch, n - offset)
                    ev = method.enqueue(devices[i], inputs[i], offset, count)
                    ev.wait()
                    events[i].append(ev)
                    owner[offset:offset + count] = i
                    with lock:
                        bar.update(count)
            except cl.Error as exc:        # re-raised in the calling thread
                failures.append(opencl_error(devices[i].name, exc))
            except BaseException as exc:
                failures.append(exc)

        if len(devices) == 1:
            work(0)
        else:
            threads = [threading.Thread(target=work, args=(i,)) for i in range(len(devices))]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
    if failures:
        raise failures[0]
    return owner, events
