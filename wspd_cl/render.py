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
from .methods import ShadeInputs, ShadingMethod
from .scene import Scene
from .vpl import VPLs, generate_vpls

RAYS_PER_BATCH = 1 << 23     # shadow rays per kernel launch: keeps launches ~1 s on a CPU


@dataclass
class GBuffer:
    """The shading points, traced once: (n, 4) float32 arrays per pixel, row-major, y = 0 at the
    top: position (w = 1 on a hit), normal facing the camera, albedo, emitted radiance towards
    the camera; buffers: the device copies by kernel argument name (g_pos, ...), per device;
    seconds: kernel time of the primary rays."""
    pos: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    width: int
    height: int
    seconds: float
    buffers: dict = field(default_factory=dict, repr=False)

    NAMES = ("g_pos", "g_normal", "g_albedo", "g_emission")

    @property
    def hit(self) -> np.ndarray:
        """(n,) bool: the pixels whose camera ray hits a surface."""
        return self.pos[:, 3] > 0.5

    def __getstate__(self) -> dict:
        """Pickled without its device copies."""
        return {**self.__dict__, "buffers": {}}

    def on(self, device: Device) -> dict[str, cl.Buffer]:
        """The G-buffer on device (uploaded there once)."""
        if device not in self.buffers:
            self.buffers[device] = {k: device.to_device(a) for k, a in
                                    zip(self.NAMES, (self.pos, self.normal, self.albedo, self.emission))}
        return self.buffers[device]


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


def camera_rays(scene: Scene, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """One ray through each pixel centre, row-major from the top, as kernels/primary.cl forms
    them: (n, 3) float64 origins and unit directions."""
    origin, forward, right, up = (v[:3].astype(np.float64)
                                  for v in camera_vectors(scene, width, height))
    y, x = np.mgrid[0:height, 0:width]
    sx = 2 * (x.ravel() + 0.5) / width - 1
    sy = 1 - 2 * (y.ravel() + 0.5) / height
    d = forward + sx[:, None] * right + sy[:, None] * up
    return np.broadcast_to(origin, d.shape), d / np.linalg.norm(d, axis=1, keepdims=True)


def primary_gbuffer(device: Device, dscene: DeviceScene, scene: Scene, width: int, height: int) -> GBuffer:
    """The G-buffer traced on device (kernels/primary.cl), kept there and read back."""
    n = width * height
    bufs = {k: device.empty(n * 16) for k in GBuffer.NAMES}
    kernel = device.programs.kernel("primary.cl", "primary_rays")
    origin, forward, right, up = camera_vectors(scene, width, height)
    ev = kernel(device.queue, (n,), width=width, height=height, origin=origin, forward=forward,
                right=right, up=up, nodes=dscene.nodes, tris=dscene.tris, albedo=dscene.albedo,
                emission=dscene.emission, **bufs)
    ev.wait()
    arrays = [device.from_device(bufs[k], np.float32, (n, 4)) for k in GBuffer.NAMES]
    return GBuffer(*arrays, width, height, event_seconds([ev]), {device: bufs})


@dataclass
class RenderResult:
    """image: (height, width, 3) float32 linear radiance; rays: (height, width) uint32 shadow
    rays traced per pixel; clusters: (height, width) uint32 lights or clusters evaluated per
    pixel; stats: timings (seconds) and counts, JSON-ready (clusters per pixel over the pixels
    that see a surface); diagnostics: the method's per-pixel records (method.diagnostics(),
    arrays of n_pixels rows)."""
    image: np.ndarray
    rays: np.ndarray
    clusters: np.ndarray
    vpls: VPLs
    stats: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)


@dataclass
class PreparedRender:
    """What a render shades from, traced and built on the first device: the VPLs, the BVH, the
    G-buffer, the squared clamp distance dmin2 (scene units^2), the method with its structures
    built, its pixel groups (order: (n,) pixel ids; bounds: (k + 1,) boundaries of group g =
    order[bounds[g]:bounds[g + 1]]; both None for a method that shades pixel by pixel: group g
    is pixel g), the batch size in groups one launch shades, and the statistics so far."""
    scene: Scene
    method: ShadingMethod
    vpls: VPLs
    bvh: BVH
    gbuf: GBuffer
    dmin2: float
    order: np.ndarray | None
    bounds: np.ndarray | None
    batch: int
    stats: dict

    @property
    def n_pixels(self) -> int:
        return self.gbuf.width * self.gbuf.height

    def shade_inputs(self, device: Device, dscene: DeviceScene) -> ShadeInputs:
        """The method's inputs on device (the G-buffer uploaded there once, empty outputs)."""
        n = self.n_pixels
        return ShadeInputs(device=device, scene=dscene, n_pixels=n, **self.gbuf.on(device),
                           vpls=self.vpls, dmin2=self.dmin2, out=device.empty(n * 16),
                           rays=device.empty(n * 4), clusters=device.empty(n * 4))

    def batches(self) -> list[tuple[int, int]]:
        """(offset, count) of every launch, in groups, in order."""
        k = self.n_pixels if self.bounds is None else len(self.bounds) - 1
        return [(o, min(self.batch, k - o)) for o in range(0, k, self.batch)]

    def pixels(self, offset: int, count: int) -> np.ndarray:
        """The pixel ids of groups [offset, offset + count)."""
        if self.order is None:
            return np.arange(offset, offset + count)
        return self.order[self.bounds[offset]:self.bounds[offset + count]]


def prepare_render(scene: Scene, devices: list, method: ShadingMethod, *,
                   resolution: tuple[int, int], vpl_count: int, max_bounces: int, seed: int,
                   clamp: float, vpls: VPLs | None = None, bvh: BVH | None = None,
                   ray_budget: int = RAYS_PER_BATCH, shading_devices: int | None = None,
                   ) -> tuple[PreparedRender, list[ShadeInputs]]:
    """The first half of `render`: kernels built on every device, the BVH, the VPLs and the
    G-buffer traced on the first device, the method built for every device; returns the
    PreparedRender and each device's ShadeInputs. shading_devices: how many devices will share
    the batches (default len(devices)), which sizes them."""
    stats: dict = {"scene": scene.name, "method": method.name,
                   "device": " + ".join(d.name for d in devices),
                   "resolution": list(resolution), "triangles": int(len(scene.triangles))}
    t0 = time.perf_counter()
    for k, device in enumerate(devices):   # not timed below; VPLs, G-buffer traced on the first
        first = ((("vpl.cl",) if vpls is None else ()) + ("primary.cl",)) if k == 0 else ()
        for filename in first + method.kernel_files:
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
    for device in devices:
        device.check_fits(n * (5 * 16 + 4) + 3 * 16 * len(vpls), n * 16,
                          f"--resolution {width}x{height}")
    gbuf = primary_gbuffer(devices[0], dscenes[0], scene, width, height)
    dmin2 = float((clamp * dscenes[0].diagonal) ** 2)
    gbuffer_s = time.perf_counter() - t0
    stats["gbuffer_kernel_s"] = gbuf.seconds

    t0 = time.perf_counter()
    groups = method.pixel_groups(gbuf)
    order, bounds = groups if groups is not None else (None, None)
    k = n if bounds is None else len(bounds) - 1
    per_pixel = max(1.0, method.rays_per_pixel(len(vpls), ray_budget))
    batch = int(min(n, max(256, ray_budget // per_pixel)))
    sharing = len(devices) if shading_devices is None else shading_devices
    if sharing > 1:           # enough batches in the queue for the devices to balance the load
        batch = max(64, min(batch, n // (8 * sharing)))
    batch = max(1, min(k, round(batch * k / n)))                     # in groups
    prep = PreparedRender(scene, method, vpls, bvh, gbuf, dmin2, order, bounds, batch, stats)
    for device in devices:
        stats.update(method.build(device, vpls))
    stats["method_build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    inputs = [prep.shade_inputs(device, dscene) for device, dscene in zip(devices, dscenes)]
    stats["gbuffer_s"] = gbuffer_s + time.perf_counter() - t0
    return prep, inputs


@dataclass
class ShadedPixels:
    """Pixels shaded somewhere, by id: pixels (m,) int64, image (m, 3) float32, rays and
    clusters (m,) uint32; stats: the method's `finish` counts for them."""
    pixels: np.ndarray
    image: np.ndarray
    rays: np.ndarray
    clusters: np.ndarray
    stats: dict = field(default_factory=dict)


def read_shaded(device: Device, inp: ShadeInputs, method: ShadingMethod,
                pixels: np.ndarray) -> ShadedPixels:
    """The outputs of pixels (ids) on device, with the method's statistics of them. Only the
    span of pixel ids they cover is read back (a task of a distributed render holds a few)."""
    n = inp.n_pixels
    owned = np.zeros(n, bool)
    owned[pixels] = True
    stats = method.finish(device, n, owned)
    if len(pixels) == 0:
        return ShadedPixels(pixels, np.zeros((0, 3), np.float32), np.zeros(0, np.uint32),
                            np.zeros(0, np.uint32), stats)
    lo, m = int(pixels.min()), int(pixels.max()) + 1 - int(pixels.min())
    local = pixels - lo
    return ShadedPixels(pixels, device.from_device(inp.out, np.float32, (m, 4), lo)[local, :3],
                        device.from_device(inp.rays, np.uint32, m, lo)[local],
                        device.from_device(inp.clusters, np.uint32, m, lo)[local], stats)


def assemble(prep: PreparedRender, parts: list[ShadedPixels], per_device: list[dict]) -> RenderResult:
    """The RenderResult of a prepared render from its shaded parts (every pixel exactly once);
    per_device: a stats entry per device (or worker) that shaded."""
    n, stats = prep.n_pixels, prep.stats
    image = np.zeros((n, 3), np.float32)
    rays = np.zeros(n, np.uint32)
    clusters = np.zeros(n, np.uint32)
    for part in parts:
        image[part.pixels], rays[part.pixels] = part.image, part.rays
        clusters[part.pixels] = part.clusters
        for key, value in part.stats.items():
            stats[key] = stats.get(key, 0) + value
    hit = prep.gbuf.hit
    stats["devices"] = per_device
    stats["render_kernel_s"] = sum(d["kernel_s"] for d in per_device)
    stats["shadow_rays"] = int(rays.sum(dtype=np.int64))
    stats["shadow_rays_per_pixel"] = stats["shadow_rays"] / n
    per_hit = clusters[hit] if hit.any() else np.zeros(1)
    stats["clusters_per_pixel"] = {"mean": float(per_hit.mean()),
                                   "p95": float(np.percentile(per_hit, 95)),
                                   "max": int(per_hit.max())}
    w, h = prep.gbuf.width, prep.gbuf.height
    return RenderResult(image.reshape(h, w, 3), rays.reshape(h, w), clusters.reshape(h, w),
                        prep.vpls, stats, prep.method.diagnostics())


def render(scene: Scene, devices, method: ShadingMethod, *, resolution: tuple[int, int],
           vpl_count: int, max_bounces: int, seed: int, clamp: float,
           vpls: VPLs | None = None, bvh: BVH | None = None, progress: bool = False,
           ray_budget: int = RAYS_PER_BATCH) -> RenderResult:
    """Render scene with method on one Device or a list of them. Pass vpls to reuse a VPL set
    (then vpl_count, max_bounces and seed are not used) and bvh to reuse a BVH; ray_budget: the
    shadow rays one kernel launch aims at (the batch size of pixels follows from it).

    With several devices the VPLs and the G-buffer are traced on the first one and every device
    shades batches of pixels taken from one shared queue (dynamic load balancing); each pixel is
    shaded by exactly one device, from the same shading point, VPLs, BVH and clamp."""
    devices = list(devices) if isinstance(devices, (list, tuple)) else [devices]
    prep, inputs = prepare_render(scene, devices, method, resolution=resolution,
                                  vpl_count=vpl_count, max_bounces=max_bounces, seed=seed,
                                  clamp=clamp, vpls=vpls, bvh=bvh, ray_budget=ray_budget)
    t0 = time.perf_counter()
    owner, events = _shade_batches(devices, inputs, prep, progress)
    prep.stats["render_s"] = time.perf_counter() - t0
    parts, per_device = [], []
    for i, (device, inp) in enumerate(zip(devices, inputs)):
        mine = np.flatnonzero(owner == i)
        parts.append(read_shaded(device, inp, method, mine))
        per_device.append({"device": device.name, "pixels": int(len(mine)),
                           "batches": len(events[i]), "kernel_s": event_seconds(events[i])})
    return assemble(prep, parts, per_device)


def _shade_batches(devices, inputs, prep: PreparedRender, progress: bool):
    """Shade prep's batches from one queue, one thread per device. Returns (owner: (n,) int8
    index of the device that shaded each pixel, events per device)."""
    import threading

    from tqdm import tqdm
    todo = prep.batches()[::-1]
    lock = threading.Lock()
    owner = np.full(prep.n_pixels, -1, np.int8)
    events: list[list] = [[] for _ in devices]
    failures: list[BaseException] = []
    with tqdm(total=prep.n_pixels, unit="px", unit_scale=True, disable=not progress, leave=False,
              desc=prep.method.name) as bar:
        def work(i):
            try:
                while not failures:
                    with lock:
                        if not todo:
                            return
                        offset, count = todo.pop()
                    ev = prep.method.enqueue(devices[i], inputs[i], offset, count)
                    ev.wait()
                    events[i].append(ev)
                    pixels = prep.pixels(offset, count)
                    owner[pixels] = i
                    with lock:
                        bar.update(len(pixels))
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
