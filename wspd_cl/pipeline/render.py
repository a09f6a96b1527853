"""The rendering pipeline: scene -> BVH -> VPLs -> G-buffer -> a method's shading -> image.

Methods shade gather points (gbuffer.py: spp per pixel, a grid of strata); "pixel" below, in a
method's batches, groups and rows, means a gather point, and `assemble` box-filters them into the
image's pixels.

One path for every render: `prepare_render` makes what every device shades from (the VPLs, the
G-buffer, the method's host structure, the batches); a `DeviceShading` per device (here, or in
a worker process of a distributed render) holds that device's side and shades batches into
`ShadedPixels` (the pixels, their counts and diagnostic rows); `assemble` puts them together."""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np
import pyopencl as cl

from ..structures.bvh import BVH, build_bvh
from ..device.opencl import Device, event_seconds, opencl_error
from ..base.errors import UserError
from ..tracing.packed_scene import DeviceScene
from ..tracing.gbuffer import GBuffer, box_filter, gather_grid, primary_gbuffer
from ..methods import ShadeInputs, ShadingMethod, Structure
from ..base.settings import RenderSettings
from ..scene.loader import Scene
from ..tracing.vpls import VPLs, generate_vpls

RAYS_PER_BATCH = 1 << 23     # shadow rays per kernel launch: keeps launches ~1 s on a CPU


@dataclass
class RenderResult:
    """image: (height, width, 3) float32 linear radiance, the mean of each pixel's gather
    points; rays: (height, width) uint32 shadow rays traced per pixel (over its gather points);
    clusters: (height, width) uint32 lights or clusters evaluated per pixel (summed likewise);
    stats: timings (seconds) and counts, JSON-ready (clusters per gather point over those that
    see a surface); diagnostics: the method's records (see each method's docstring), arrays of
    one row per gather point (gather-grid order: see gbuffer.py; the pixels at spp 1), or of
    n_groups rows for records per group; structure: the method's host structure (reusable for
    another render of the same VPL set)."""
    image: np.ndarray
    rays: np.ndarray
    clusters: np.ndarray
    vpls: VPLs
    stats: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    structure: Structure | None = None


@dataclass
class PreparedRender:
    """What a render shades from: the scene, the method, the VPLs, the BVH, the G-buffer (None
    in what a distributed render sends: each worker traces its own), the squared clamp distance
    dmin2 (scene units^2), the method's host structure, the render settings (checked: the image
    size in pixels, the gather points per pixel and the seed of their jitter among them), the
    batch size in groups one launch shades and the statistics so far. Groups: see
    ShadingMethod.groups, of the gather grid (made again where needed, never sent)."""
    scene: Scene
    method: ShadingMethod
    vpls: VPLs
    bvh: BVH
    gbuf: GBuffer | None
    dmin2: float
    structure: Structure
    settings: RenderSettings
    batch: int
    stats: dict
    _groups: tuple | None = field(default=None, repr=False)

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_groups": None}

    @property
    def width(self) -> int:
        return self.settings.width

    @property
    def height(self) -> int:
        return self.settings.height

    @property
    def spp(self) -> int:
        return self.settings.spp

    @property
    def seed(self) -> int:
        return self.settings.seed

    @property
    def grid(self) -> tuple[int, int]:
        """(width, height) of the grid of gather points the method shades."""
        return gather_grid(self.width, self.height, self.spp)

    @property
    def n_pixels(self) -> int:
        """The gather points (the method's pixels)."""
        return self.grid[0] * self.grid[1]

    def restricted(self, pixels: np.ndarray) -> "PreparedRender":
        """This render of the image's pixels only (row-major ids (k,)): a k x 1 image of their
        gather points (GBuffer.of_pixels), for methods that shade each gather point on its own
        (brute force: the sampled references of the bench)."""
        if self.method.groups(*self.grid) is not None:
            raise ValueError(f"{self.method.name} shades gather points in groups: it renders "
                             f"whole images only")
        pixels = np.asarray(pixels, dtype=np.int64)
        gbuf = self.gbuf.of_pixels(pixels)
        settings = replace(self.settings, resolution=(len(pixels), 1))
        stats = {**self.stats, "resolution": [len(pixels), 1], "gather_points": gbuf.n_pixels,
                 "sampled_from": list(self.settings.resolution)}
        return replace(self, gbuf=gbuf, settings=settings, stats=stats, _groups=None,
                       batch=max(1, min(self.batch, gbuf.n_pixels)))

    def trace_gbuffer(self, device: Device, dscene: DeviceScene) -> GBuffer:
        """The render's G-buffer traced on device (the same gather points on every device)."""
        return primary_gbuffer(device, dscene, self.scene, self.width, self.height, self.spp,
                               self.seed)

    def groups(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The method's groups of the gather grid (order, bounds), or None (one by one)."""
        if self._groups is None:
            self._groups = (self.method.groups(*self.grid),)
        return self._groups[0]

    @property
    def n_groups(self) -> int:
        g = self.groups()
        return self.n_pixels if g is None else len(g[1]) - 1

    def batches(self) -> list[tuple[int, int]]:
        """(offset, count) of every launch, in groups, in order."""
        k = self.n_groups
        return [(o, min(self.batch, k - o)) for o in range(0, k, self.batch)]

    def pixels(self, offset: int, count: int) -> np.ndarray:
        """The gather point ids of groups [offset, offset + count)."""
        g = self.groups()
        if g is None:
            return np.arange(offset, offset + count)
        order, bounds = g
        return order[bounds[offset]:bounds[offset + count]]


def check_image_fits(device: Device, settings: RenderSettings, n_vpls: int) -> None:
    """A UserError naming the resolution (and spp) when a render of settings' gather points over
    n_vpls VPLs is more than a kernel can index or device can hold (the G-buffer, the image and
    its counts, the VPLs)."""
    (width, height), spp = settings.resolution, settings.spp
    gw, gh = gather_grid(width, height, spp)
    n = gw * gh
    what = f"--resolution {width}x{height}" + (f" at --spp {spp}" if spp > 1 else "")
    if n >= 2**31:
        raise UserError(f"{what}: {n} gather points, more than a kernel can index (2^31)")
    device.check_fits(n * (5 * 16 + 4) + 3 * 16 * n_vpls, n * 16, what)


def prepare_render(scene: Scene, devices: list, method: ShadingMethod,
                   settings: RenderSettings, *, vpls: VPLs | None = None, bvh: BVH | None = None,
                   structure: Structure | None = None, ray_budget: int = RAYS_PER_BATCH,
                   shading_devices: int | None = None) -> tuple[PreparedRender, DeviceScene]:
    """The first half of every render: kernels built on every device, the BVH, the VPLs (of
    settings' count, bounces and seed, unless given) and the G-buffer of settings' gather points
    traced on the first device (their jitter seeded by the settings' seed too), the method's
    host structure built (unless given: one of the same method and VPL set) and the batches
    sized. Returns the PreparedRender and the first device's DeviceScene. shading_devices: how
    many devices will share the batches (default len(devices)), which sizes them."""
    settings = settings.checked("settings", "--resolution", "--spp")
    (width, height), spp, seed = settings.resolution, settings.spp, settings.seed
    resolution, clamp = settings.resolution, settings.clamp
    devices = [DeviceScene.device_for_scene(d, scene) for d in devices]   # their kernel builds
    stats: dict = {"scene": scene.name, "method": method.name,
                   "device": " + ".join(d.name for d in devices),
                   "resolution": list(resolution), "spp": spp,
                   "triangles": int(len(scene.triangles))}
    t0 = time.perf_counter()
    for k, device in enumerate(devices):   # not timed below; VPLs, G-buffer traced on the first
        first = ((("vpl.cl",) if vpls is None else ()) + ("primary.cl",)) if k == 0 else ()
        for filename in first + method.kernel_files:
            device.programs.program(filename)
    if structure is None:
        method.prepare(devices[0])
    stats["kernel_build_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if bvh is None:
        bvh = build_bvh(scene.triangles)
    stats["bvh_build_s"] = time.perf_counter() - t0
    stats["bvh_nodes"], stats["bvh_depth"] = int(len(bvh.nodes)), int(bvh.depth)
    dscene = DeviceScene.upload(devices[0], scene, bvh)
    if scene.surface is not None:      # textures, shading normals, mirrors, glass
        stats["textures"] = len(scene.surface.textures)
        stats["texture_bytes"], stats["surface_bytes"] = dscene.texel_bytes, dscene.surface_bytes
        stats["surface_upload_s"] = dscene.upload_seconds

    t0 = time.perf_counter()
    vpl_kernel_s = 0.0
    if vpls is None:
        vpls, vpl_kernel_s = generate_vpls(devices[0], dscene, settings.vpl_count,
                                           settings.max_bounces, seed)
        vpls.scene = scene.fingerprint()
    stats["vpl_generation_s"] = time.perf_counter() - t0
    stats["vpl_generation_kernel_s"] = vpl_kernel_s
    stats["vpls"], stats["light_paths"] = len(vpls), int(vpls.n_paths)
    stats["clamp"] = clamp

    gw, gh = gather_grid(width, height, spp)
    n = gw * gh
    t0 = time.perf_counter()
    for device in devices:
        check_image_fits(device, settings, len(vpls))
    gbuf = primary_gbuffer(devices[0], dscene, scene, width, height, spp, seed)
    dmin2 = float((clamp * dscene.diagonal) ** 2)
    stats["gbuffer_s"] = time.perf_counter() - t0
    stats["gbuffer_kernel_s"] = gbuf.seconds
    stats["gather_points"] = n

    t0 = time.perf_counter()
    if structure is None:
        structure = replace(method.build(vpls, devices[0]), method=method.name, n_vpls=len(vpls))
    elif (structure.method, structure.n_vpls) != (method.name, len(vpls)):
        raise ValueError(f"a structure of {structure.method} over {structure.n_vpls} VPLs given "
                         f"to a render of {method.name} over {len(vpls)}")
    prep = PreparedRender(scene, method, vpls, bvh, gbuf, dmin2, structure, settings, 1, stats)
    k = prep.n_groups
    per_pixel = max(1.0, method.rays_per_pixel(len(vpls), ray_budget))
    batch = int(min(n, max(256, ray_budget // per_pixel)))
    sharing = len(devices) if shading_devices is None else shading_devices
    if sharing > 1:           # enough batches in the queue for the devices to balance the load
        batch = max(64, min(batch, n // (8 * sharing)))
    prep.batch = max(1, min(k, round(batch * k / n)))                  # in groups
    stats.update(structure.stats)
    stats["method_build_s"] = time.perf_counter() - t0
    return prep, dscene


@dataclass
class ShadedPixels:
    """One launch's pixels, by id: pixels (m,) int64, image (m, 3) float32, rays and clusters
    (m,) uint32; groups: (offset, count) of the launch; diagnostics: the method's rows of those
    pixels (pixel_rows, by name, m rows) and of those groups (group_rows, count rows); stats:
    the launch's counts; where: the device (and worker) that shaded it; kernel_s: its kernel
    seconds."""
    pixels: np.ndarray
    image: np.ndarray
    rays: np.ndarray
    clusters: np.ndarray
    groups: tuple[int, int]
    pixel_rows: dict = field(default_factory=dict)
    group_rows: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    where: str = ""
    kernel_s: float = 0.0


class DeviceShading:
    """One device's side of a render: the kernels, the scene, the G-buffer (prep's, or traced
    on this device when prep has none: the same camera rays) and the method's structure on the
    device, and the launches of its batches (`shade`, one at a time: a launch's per-group rows
    live in arrays of one launch). Made once per device and render, here or in a worker process.
    OpenCL errors come back as one line naming the device."""

    def __init__(self, device: Device, prep: PreparedRender, dscene: DeviceScene | None = None,
                 where: str | None = None):
        device = DeviceScene.device_for_scene(device, prep.scene)
        self.device, self.prep, self.where = device, prep, where or device.name
        self._lock = threading.Lock()
        try:
            self._upload(dscene)
        except cl.Error as exc:
            raise opencl_error(device.name, exc) from None

    def _upload(self, dscene: DeviceScene | None) -> None:
        device, prep, method = self.device, self.prep, self.prep.method
        for filename in ("primary.cl",) * (prep.gbuf is None) + method.kernel_files:
            device.programs.program(filename)
        self.dscene = dscene or DeviceScene.upload(device, prep.scene, prep.bvh)
        gbuf = prep.gbuf or prep.trace_gbuffer(device, self.dscene)
        n = gbuf.n_pixels
        self._outputs = method.outputs(n)
        outputs = {}
        for name, o in self._outputs.items():
            rows = n if o.per == "pixel" else prep.batch
            outputs[name] = device.array(o.dtype, rows, o.row)
            if o.initial is not None:
                cl.enqueue_copy(device.queue, outputs[name].buffer,
                                np.ascontiguousarray(o.initial, o.dtype))
        self.inputs = ShadeInputs(device=device, scene=self.dscene, gbuf=gbuf,
                                  g_arrays=gbuf.upload(device), vpls=prep.vpls, dmin2=prep.dmin2,
                                  structure=prep.structure.to_device(device),
                                  out=device.array(np.float32, n, (4,)),
                                  rays=device.array(np.uint32, n),
                                  clusters=device.array(np.uint32, n), outputs=outputs)

    def shade(self, offset: int, count: int) -> ShadedPixels:
        """Groups [offset, offset + count) shaded on this device, read back: their pixels, their
        counts and their diagnostic rows."""
        with self._lock:
            return self._shade(offset, count)

    def _shade(self, offset: int, count: int) -> ShadedPixels:
        prep, device, inp = self.prep, self.device, self.inputs
        method = prep.method
        try:
            batch = method.batch(prep.structure, inp.gbuf, offset, count)
            ev = method.enqueue(inp, prep.structure, batch, offset, count)
            ev.wait()
            pixels = prep.pixels(offset, count)
            if len(pixels):
                lo = int(pixels.min())
                span, local = int(pixels.max()) + 1 - lo, pixels - lo
            else:
                lo, span, local = 0, 0, pixels
            rows = {}
            for name, o in self._outputs.items():
                if o.per == "pixel":
                    rows[name] = device.read(inp.outputs[name], lo, span)[local]
                else:
                    rows[name] = device.read(inp.outputs[name], 0, count)
            image = device.read(inp.out, lo, span)[local, :3]
            rays = device.read(inp.rays, lo, span)[local]
            clusters = device.read(inp.clusters, lo, span)[local]
        except cl.Error as exc:
            raise opencl_error(device.name, exc) from None
        pixel_rows, group_rows, stats = method.read_rows(rows, prep.structure, batch, offset,
                                                         count)
        if batch is not None:
            stats = {**batch.stats, **stats}
        return ShadedPixels(pixels, image, rays, clusters, (offset, count), pixel_rows,
                            group_rows, stats, self.where, event_seconds([ev]))


def assemble(prep: PreparedRender, parts: list[ShadedPixels],
             devices: list[str] = ()) -> RenderResult:
    """The RenderResult of a prepared render from its shaded parts (every gather point exactly
    once), box-filtered into pixels;
    devices: the names of the devices that shared the batches, in order (a device's entry in
    stats["devices"] is there even if it shaded nothing; others are added as they appear)."""
    n, stats = prep.n_pixels, prep.stats
    image = np.zeros((n, 3), np.float32)
    rays = np.zeros(n, np.uint32)
    clusters = np.zeros(n, np.uint32)
    diagnostics: dict[str, np.ndarray] = {}
    per_device: dict[str, dict] = {}

    def entry(where: str) -> dict:
        return per_device.setdefault(where, {"device": where, "pixels": 0, "batches": 0,
                                             "kernel_s": 0.0})

    for d in devices:
        entry(d)
    for part in sorted(parts, key=lambda p: p.groups):
        image[part.pixels], rays[part.pixels] = part.image, part.rays
        clusters[part.pixels] = part.clusters
        offset, count = part.groups
        for key, rows in part.pixel_rows.items():
            if key not in diagnostics:
                diagnostics[key] = np.zeros((n, *rows.shape[1:]), rows.dtype)
            diagnostics[key][part.pixels] = rows
        for key, rows in part.group_rows.items():
            if key not in diagnostics:
                diagnostics[key] = np.zeros((prep.n_groups, *rows.shape[1:]), rows.dtype)
            diagnostics[key][offset:offset + count] = rows
        for key, value in part.stats.items():
            stats[key] = stats.get(key, 0) + value
        d = entry(part.where)
        d["pixels"] += len(part.pixels)
        d["batches"] += 1
        d["kernel_s"] += part.kernel_s
    hit = prep.gbuf.hit
    stats["devices"] = list(per_device.values())
    stats["render_kernel_s"] = sum(d["kernel_s"] for d in stats["devices"])
    w, h, spp = prep.width, prep.height, prep.spp
    stats["shadow_rays"] = int(rays.sum(dtype=np.int64))
    stats["shadow_rays_per_pixel"] = stats["shadow_rays"] / (w * h)
    stats["shadow_rays_per_gather_point"] = stats["shadow_rays"] / n
    per_hit = clusters[hit] if hit.any() else np.zeros(1)
    stats["clusters_per_pixel"] = {"mean": float(per_hit.mean()),
                                   "p95": float(np.percentile(per_hit, 95)),
                                   "max": int(per_hit.max())}
    image = box_filter(image.astype(np.float64), w, h, spp).astype(np.float32)
    rays, clusters = (box_filter(a, w, h, spp, np.sum).astype(np.uint32) for a in (rays, clusters))
    return RenderResult(image, rays, clusters, prep.vpls, stats, diagnostics, prep.structure)


def render(scene: Scene, devices, method: ShadingMethod, settings: RenderSettings, *,
           vpls: VPLs | None = None, bvh: BVH | None = None, structure: Structure | None = None,
           progress: bool = False, ray_budget: int = RAYS_PER_BATCH,
           pixels: np.ndarray | None = None) -> RenderResult:
    """Render scene with method on one Device or a list of them, at settings (base/settings.py:
    the VPL count, bounces, clamp, seed, resolution and gather points per pixel; gbuffer.py).
    Pass vpls to reuse a VPL set (then the settings' VPL count and bounces are not used), bvh to
    reuse a BVH and structure to reuse the method's structure of that VPL set (a
    RenderResult's); ray_budget: the shadow rays one kernel launch aims at (the batch size of
    pixels follows from it).

    With several devices the VPLs and the G-buffer are traced on the first one and every device
    shades batches of pixels taken from one shared queue (dynamic load balancing); each pixel is
    shaded by exactly one device, from the same shading point, VPLs, BVH and clamp.

    pixels: only these pixels of the image (row-major ids), for a method that shades each
    gather point on its own (PreparedRender.restricted); the image is then (1, k, 3), the
    pixels' values in their order."""
    devices = list(devices) if isinstance(devices, (list, tuple)) else [devices]
    prep, dscene = prepare_render(scene, devices, method, settings, vpls=vpls, bvh=bvh,
                                  structure=structure, ray_budget=ray_budget)
    if pixels is not None:
        prep = prep.restricted(pixels)
    t0 = time.perf_counter()
    shaders = [DeviceShading(d, prep, dscene if k == 0 else None)
               for k, d in enumerate(devices)]
    prep.stats["method_build_s"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    parts = _shade_batches(shaders, prep, progress)
    prep.stats["render_s"] = time.perf_counter() - t0
    return assemble(prep, parts, [d.name for d in devices])


def _shade_batches(shaders: list[DeviceShading], prep: PreparedRender,
                   progress: bool) -> list[ShadedPixels]:
    """Shade prep's batches from one queue, one thread per device; the shaded parts."""
    import threading

    from tqdm import tqdm
    todo = prep.batches()[::-1]
    lock = threading.Lock()
    parts: list[ShadedPixels] = []
    failures: list[BaseException] = []
    with tqdm(total=prep.n_pixels, unit="px", unit_scale=True, disable=not progress, leave=False,
              desc=prep.method.name) as bar:
        def work(shader):
            try:
                while not failures:
                    with lock:
                        if not todo:
                            return
                        offset, count = todo.pop()
                    part = shader.shade(offset, count)
                    with lock:
                        parts.append(part)
                        bar.update(len(part.pixels))
            except BaseException as exc:        # re-raised in the calling thread
                failures.append(exc)

        if len(shaders) == 1:
            work(shaders[0])
        else:
            threads = [threading.Thread(target=work, args=(s,)) for s in shaders]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
    if failures:
        raise failures[0]
    return parts
