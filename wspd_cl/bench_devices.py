"""`wspd-cl bench --devices`: every method on every OpenCL device, alone and all together.

Per scene one BVH and one VPL set (drawn on the first device) serve every device and method.
Per device: the cold build time of every kernel file (a build option no cache has seen), the
render time of each method at its default (median of `repeat` runs, pixels per second), the
image's relative RMSE against the first device's (and the pixels that differ), and the shadow-ray throughput of the any-hit
kernel. With several devices, the same renders on all of them at once (pixel batches from one
shared queue) and the share of the pixels each device took."""
from __future__ import annotations

import statistics
import time
import uuid
from dataclasses import dataclass, field

import numpy as np

from .bench import default_knob, run_meta
from .bvh import build_bvh
from .device import KERNEL_DIR, Device, Programs
from .device_scene import DeviceScene
from .methods import make_method
from .metrics import relative_rmse
from .raybench import shadow_ray_throughput
from .render import render
from .scene import Scene
from .vpl import generate_vpls


@dataclass(frozen=True)
class DevicePlan:
    """methods at their defaults; vpls per scene (None: the scene's own count); resolution of
    every render; repeat: renders per setting (medians); rays: rays of the throughput runs
    (0: none)."""
    methods: tuple[str, ...]
    vpls: int | None = None
    resolution: tuple[int, int] = (128, 128)
    repeat: int = 3
    rays: int = 1 << 21


@dataclass
class DeviceBenchResult:
    """builds: per device, seconds to build every kernel file cold and from the caches; renders:
    per device set (one device, or " + "-joined names), scene and method; rays: per device and
    scene; meta: plan, devices, machine."""
    builds: list[dict] = field(default_factory=list)
    renders: list[dict] = field(default_factory=list)
    rays: list[dict] = field(default_factory=list)
    meta: dict = field(default_factory=dict)


def kernel_build_seconds(device: Device) -> dict:
    """Seconds to build every kernels/*.cl file in a new context: cold (an unseen -D option, so
    neither pyopencl's binary cache nor the runtime's own cache can answer) and cached (the same
    sources and options as rendering uses, after a first build)."""
    import pyopencl as cl
    files = sorted(p.name for p in KERNEL_DIR.glob("*.cl"))
    out = {}
    for kind, options in (("cold", (f"-DWSPD_CL_BUILD_NONCE={uuid.uuid4().int % 10**12}",)),
                          ("cached", ())):
        programs = Programs(cl.Context(device.context.devices), options)
        if kind == "cached":
            for f in files:
                programs.program(f)
            programs = Programs(cl.Context(device.context.devices), options)
        t0 = time.perf_counter()
        for f in files:
            programs.program(f)
        out[f"{kind}_build_s"] = time.perf_counter() - t0
    return {"files": len(files), **out}


def differing_pixels(image: np.ndarray, ref: np.ndarray, tolerance: float = 1e-3) -> int:
    """Pixels of (h, w, 3) image whose largest channel differs from ref's by more than tolerance
    times ref's maximum (a silhouette pixel whose camera ray hits another triangle after float
    rounding, say)."""
    peak = float(ref.max())
    return int((np.abs(image - ref).max(axis=2) > tolerance * peak).sum()) if peak > 0 else 0


def device_labels(devices: list[Device]) -> list[str]:
    """Short names for tables: the platform's name (PoCL for the Portable Computing Language),
    with the device's name where a platform has several."""
    platforms = [d.context.devices[0].platform.name.strip() for d in devices]
    short = ["PoCL" if p == "Portable Computing Language" else p for p in platforms]
    return [f"{s}: {d.context.devices[0].name.strip()}" if short.count(s) > 1 else s
            for s, d in zip(short, devices)]


class DeviceBench:
    """Runs a DevicePlan on devices (opened Device objects); `bench(scenes) -> DeviceBenchResult`."""

    def __init__(self, devices: list[Device], plan: DevicePlan, progress=print):
        self.devices, self.plan, self.say = devices, plan, progress
        self.t0 = time.perf_counter()

    def _log(self, message: str) -> None:
        self.say(f"[{time.perf_counter() - self.t0:6.0f} s] {message}")

    def __call__(self, scenes: list[Scene]) -> DeviceBenchResult:
        result = DeviceBenchResult()
        meta = run_meta(self.devices[0], scenes, self.plan)
        self.labels = dict(zip((d.name for d in self.devices), device_labels(self.devices)))
        meta["devices"] = [{"device": d.name, "label": self.labels[d.name],
                            "version": d.context.devices[0].version.strip(),
                            "driver": d.context.devices[0].driver_version.strip(),
                            "compute_units": int(d.context.devices[0].max_compute_units)}
                           for d in self.devices]
        for d in self.devices:
            rec = {"device": d.name, "label": self.labels[d.name], **kernel_build_seconds(d)}
            result.builds.append(rec)
            self._log(f"{self.labels[d.name]}: kernels built in {rec['cold_build_s']:.2f} s cold, "
                      f"{rec['cached_build_s']:.2f} s from the caches")
        sets = [[d] for d in self.devices] + ([self.devices] if len(self.devices) > 1 else [])
        for scene in scenes:
            result.renders += self._renders(scene, sets)
            for d in self.devices if self.plan.rays else ():
                r = shadow_ray_throughput(scene, d, self.plan.rays, repeats=self.plan.repeat,
                                          vpl_count=self.plan.vpls or scene.settings.vpls)
                result.rays.append({"label": self.labels[d.name], **{k: r[k] for k in (
                    "scene", "device", "rays", "vpls", "kernel_seconds_median", "mrays_per_s")}})
                self._log(f"{scene.name} on {self.labels[d.name]}: {r['mrays_per_s']:.2f} M shadow "
                          "rays/s")
        meta["bench_s"] = time.perf_counter() - self.t0
        result.meta = meta
        return result

    def _renders(self, scene: Scene, sets: list[list[Device]]) -> list[dict]:
        s, plan = scene.settings, self.plan
        bvh = build_bvh(scene.triangles)
        first = self.devices[0]
        vpls, _ = generate_vpls(first, DeviceScene.upload(first, scene, bvh),
                                plan.vpls or s.vpls, s.max_bounces, s.seed)
        common = dict(resolution=plan.resolution, vpl_count=len(vpls), max_bounces=s.max_bounces,
                      seed=s.seed, clamp=s.clamp, vpls=vpls, bvh=bvh)
        records, baseline = [], {}
        for name in plan.methods:
            method = make_method(name, seed=s.seed)      # its structure built once, reused
            for devices in sets:
                runs = [render(scene, devices, method, **common) for _ in range(plan.repeat)]
                image = runs[0].image
                baseline.setdefault(name, image)
                median = statistics.median(r.stats["render_s"] for r in runs)
                pixels = plan.resolution[0] * plan.resolution[1]
                share = {self.labels[p["device"]]: p["pixels"] / pixels
                         for p in runs[0].stats["devices"]}
                rec = {"scene": scene.name, "triangles": int(len(scene.triangles)),
                       "method": name, "knob": default_knob(name), "vpls": len(vpls),
                       "resolution": "x".join(map(str, plan.resolution)),
                       "device": " + ".join(d.name for d in devices),
                       "label": " + ".join(self.labels[d.name] for d in devices),
                       "n_devices": len(devices),
                       "repeats": plan.repeat, "render_s": median,
                       "render_s_runs": [r.stats["render_s"] for r in runs],
                       "pixels_per_s": pixels / median if median > 0 else None,
                       "shadow_rays_per_pixel": runs[0].stats["shadow_rays_per_pixel"],
                       "pixel_share": share,
                       "rel_rmse_vs_first_device": relative_rmse(image, baseline[name]),
                       "pixels_differing": differing_pixels(image, baseline[name])}
                records.append(rec)
                self._log(f"{scene.name} {name} on {rec['label']}: {median:.3f} s "
                          f"({rec['pixels_per_s']:.0f} px/s), rel. RMSE against "
                          f"{self.labels[first.name]}: {rec['rel_rmse_vs_first_device']:.2g}")
        return records
