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

from ..base.errors import UserError
from ..base.progress import progress_bar
from ..base.settings import RenderSettings
from ..device.opencl import Device, event_seconds, opencl_error
from ..methods import ShadeInputs, ShadingMethod, Structure
from ..scene.loader import Scene
from ..structures.bvh import BVH
from ..tracing.gbuffer import GBuffer, primary_gbuffer
from ..tracing.packed_scene import DeviceScene, PackedScene
from ..tracing.scene_setup import set_up_scene
from ..tracing.vpls import VPLs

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
    """What a render shades from: the method, the VPLs, the packed scene (what each device
    uploads: PackedScene), the G-buffer (None in what a distributed render sends: each worker
    traces its own), the squared clamp distance dmin2 (scene units^2), the method's host
    structure, the render settings (the image size in pixels, the gather points per pixel and
    the seed of their jitter among them), the batch size in groups one launch shades and the
    statistics so far; scene and bvh: where it was prepared (None in what a distributed render
    sends). Groups: see ShadingMethod.groups, of the gather grid (made again where needed,
    never sent)."""
    scene: Scene | None
    method: ShadingMethod
    vpls: VPLs
    packed: PackedScene
    bvh: BVH | None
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
    def n_pixels(self) -> int:
        """The gather points (the method's pixels)."""
        return self.settings.gather_points

    def restricted(self, pixels: np.ndarray) -> "PreparedRender":
        """This render of the image's pixels only (row-major ids (k,)): a k x 1 image of their
        gather points (GBuffer.of_pixels), for methods that shade each gather point on its own
        (brute force: the sampled references of the bench)."""
        if self.method.groups(*self.settings.gather_grid) is not None:
            raise ValueError(f"{self.method.name} shades gather points in groups: it renders "
                             f"whole images only")
        pixels = np.asarray(pixels, dtype=np.int64)
        gbuf = self.gbuf.of_pixels(pixels)
        settings = replace(self.settings, resolution=(len(pixels), 1))
        stats = {**self.stats, "resolution": [len(pixels), 1], "gather_points": gbuf.n_pixels,
                 "sampled_from": list(self.settings.resolution)}
        return replace(self, gbuf=gbuf, settings=settings, stats=stats, _groups=None,
                       batch=max(1, min(self.batch, gbuf.n_pixels)))

    def groups(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The method's groups of the gather grid (order, bounds), or None (one by one)."""
        if self._groups is None:
            self._groups = (self.method.groups(*self.settings.gather_grid),)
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
    n = settings.gather_points
    what = f"--resolution {settings.width}x{settings.height}" + (
        f" at --spp {settings.spp}" if settings.spp > 1 else "")
    if n >= 2**31:
        raise UserError(f"{what}: {n} gather points, more than a kernel can index (2^31)")
    device.check_fits(n * (5 * 16 + 4) + 3 * 16 * n_vpls, n * 16, what)


def prepare_render(scene: Scene, devices: list, method: ShadingMethod,
                   settings: RenderSettings, *, vpls: VPLs | None = None, bvh: BVH | None = None,
                   packed: PackedScene | None = None, structure: Structure | None = None,
                   ray_budget: int = RAYS_PER_BATCH, shading_devices: int | None = None
                   ) -> tuple[PreparedRender, list[DeviceScene]]:
    """The first half of every render: the scene set up on every device (tracing.scene_setup:
    the BVH, the packed scene, unless given, uploaded, the kernels built, the VPLs of settings'
    count, bounces and seed traced on the first device, unless given), the G-buffer of
    settings' gather points traced on the first device (their jitter seeded by the settings'
    seed too), the method's host structure built (unless given: one of the same method and VPL
    set) and the batches sized. Returns the PreparedRender and the scene on each device.
    shading_devices: how many devices will share the batches (default len(devices)), which
    sizes them."""
    stats: dict = {"scene": scene.name, "method": method.name,
                   "device": " + ".join(d.name for d in devices),
                   "resolution": list(settings.resolution), "spp": settings.spp,
                   "triangles": int(len(scene.triangles))}
    setup = set_up_scene(scene, devices, settings, vpls=vpls, bvh=bvh, packed=packed,
                         kernel_files=method.kernel_files)
    t0 = time.perf_counter()
    if structure is None:
        method.prepare(setup.dscene.device)
    stats.update(setup.stats)
    stats["kernel_build_s"] += time.perf_counter() - t0
    vpls = setup.vpls
    stats["clamp"] = settings.clamp

    n = settings.gather_points
    t0 = time.perf_counter()
    for dscene in setup.dscenes:
        check_image_fits(dscene.device, settings, len(vpls))
    gbuf = primary_gbuffer(setup.dscene, settings)
    dmin2 = float((settings.clamp * setup.packed.diagonal) ** 2)
    stats["gbuffer_s"] = time.perf_counter() - t0
    stats["gbuffer_kernel_s"] = gbuf.seconds
    stats["gather_points"] = n

    t0 = time.perf_counter()
    if structure is None:
        structure = replace(method.build(vpls, setup.dscene.device), method=method.name,
                            n_vpls=len(vpls))
    elif (structure.method, structure.n_vpls) != (method.name, len(vpls)):
        raise ValueError(f"a structure of {structure.method} over {structure.n_vpls} VPLs given "
                         f"to a render of {method.name} over {len(vpls)}")
    prep = PreparedRender(scene, method, vpls, setup.packed, setup.bvh, gbuf, dmin2, structure,
                          settings, 1, stats)
    k = prep.n_groups
    per_pixel = max(1.0, method.rays_per_pixel(len(vpls), ray_budget))
    batch = int(min(n, max(256, ray_budget // per_pixel)))
    sharing = len(devices) if shading_devices is None else shading_devices
    if sharing > 1:           # enough batches in the queue for the devices to balance the load
        batch = max(64, min(batch, n // (8 * sharing)))
    prep.batch = max(1, min(k, round(batch * k / n)))                  # in groups
    stats.update(structure.stats)
    stats["method_build_s"] = time.perf_counter() - t0
    return prep, setup.dscenes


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
        """device: where to shade; dscene: prep's packed scene already on device (else it is
        uploaded here)."""
        self.prep, self.where = prep, where or device.name
        self._lock = threading.Lock()
        try:
            self._upload(device, dscene)
        except cl.Error as exc:
            raise opencl_error(device.name, exc) from None

    def _upload(self, device: Device, dscene: DeviceScene | None) -> None:
        prep, method = self.prep, self.prep.method
        self.dscene = dscene or prep.packed.to_device(device)
        self.device = device = self.dscene.device        # the build variant of its buffers
        for filename in ("primary.cl",) * (prep.gbuf is None) + method.kernel_files:
            device.programs.program(filename)
        gbuf = prep.gbuf or primary_gbuffer(self.dscene, prep.settings)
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
    w, h = prep.settings.resolution
    stats["shadow_rays"] = int(rays.sum(dtype=np.int64))
    stats["shadow_rays_per_pixel"] = stats["shadow_rays"] / (w * h)
    stats["shadow_rays_per_gather_point"] = stats["shadow_rays"] / n
    per_hit = clusters[hit] if hit.any() else np.zeros(1)
    stats["clusters_per_pixel"] = {"mean": float(per_hit.mean()),
                                   "p95": float(np.percentile(per_hit, 95)),
                                   "max": int(per_hit.max())}
    box_filter = prep.settings.box_filter
    image = box_filter(image.astype(np.float64)).astype(np.float32)
    rays, clusters = (box_filter(a, np.sum).astype(np.uint32) for a in (rays, clusters))
    return RenderResult(image, rays, clusters, prep.vpls, stats, diagnostics, prep.structure)


def render(scene: Scene, devices, method: ShadingMethod, settings: RenderSettings, *,
           vpls: VPLs | None = None, bvh: BVH | None = None, packed: PackedScene | None = None,
           structure: Structure | None = None, progress: bool = False,
           ray_budget: int = RAYS_PER_BATCH, pixels: np.ndarray | None = None) -> RenderResult:
    """Render scene with method on one Device or a list of them, at settings (base/settings.py:
    the VPL count, bounces, clamp, seed, resolution and gather points per pixel; gbuffer.py).
    Pass vpls to reuse a VPL set (then the settings' VPL count and bounces are not used), bvh
    (and packed, the scene packed with it) to reuse a BVH, and structure to reuse the method's
    structure of that VPL set (a RenderResult's); tracing.scene_setup.SceneSetup.render_args
    gives them. ray_budget: the shadow rays one kernel launch aims at (the batch size of pixels
    follows from it).

    With several devices the VPLs and the G-buffer are traced on the first one and every device
    shades batches of pixels taken from one shared queue (dynamic load balancing); each pixel is
    shaded by exactly one device, from the same shading point, VPLs, BVH and clamp.

    pixels: only these pixels of the image (row-major ids), for a method that shades each
    gather point on its own (PreparedRender.restricted); the image is then (1, k, 3), the
    pixels' values in their order."""
    devices = list(devices) if isinstance(devices, (list, tuple)) else [devices]
    prep, dscenes = prepare_render(scene, devices, method, settings, vpls=vpls, bvh=bvh,
                                   packed=packed, structure=structure, ray_budget=ray_budget)
    if pixels is not None:
        prep = prep.restricted(pixels)
    t0 = time.perf_counter()
    shaders = [DeviceShading(d, prep, dscene) for d, dscene in zip(devices, dscenes)]
    prep.stats["method_build_s"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    parts = _shade_batches(shaders, prep, progress)
    prep.stats["render_s"] = time.perf_counter() - t0
    return assemble(prep, parts, [d.name for d in devices])


def _shade_batches(shaders: list[DeviceShading], prep: PreparedRender,
                   progress: bool) -> list[ShadedPixels]:
    """Shade prep's batches from one queue, one thread per device; the shaded parts."""
    import threading

    todo = prep.batches()[::-1]
    lock = threading.Lock()
    parts: list[ShadedPixels] = []
    failures: list[BaseException] = []
    with progress_bar(total=prep.n_pixels, unit="px", unit_scale=True, disable=not progress, leave=False,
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
