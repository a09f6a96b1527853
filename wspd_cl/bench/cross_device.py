"""`wspd-cl bench --devices`: every method on every OpenCL device, alone and all together.

Per scene one BVH and one VPL set (drawn on the first device) serve every device and method.
Per device: the build time of every kernel file (cold and from the caches), the render time of
each method at its default (median of `repeat` runs, pixels per second), the image's relative
RMSE against the first device's and the pixels that differ, and the shadow-ray throughput of the
any-hit kernel. With several devices, the same renders on all of them at once (pixel batches from one
shared queue) and the share of the pixels each device took."""
from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..structures.bvh import build_bvh
from ..device.opencl import KERNEL_DIR, Device, DeviceInfo, Programs
from ..base.errors import UserError
from ..methods import make_method
from ..images.metrics import relative_rmse
from ..pipeline.render import render
from ..scene.loader import Scene
from .plan import default_knob
from .rays import ray_throughput
from .shared import Timed, run_meta, shared_inputs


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


COLD_BUILD = """
import sys, time
from wspd_cl.device.opencl import KERNEL_DIR, Device, select_device
device = Device.open(select_device(sys.argv[1]))
t0 = time.perf_counter()
for path in sorted(KERNEL_DIR.glob("*.cl")):
    device.programs.program(path.name)
print(time.perf_counter() - t0)
"""


def kernel_build_seconds(info: DeviceInfo) -> dict:
    """Seconds to build every kernels/*.cl file in a new context: cold, in a fresh process with
    pyopencl's binary cache and PoCL's kernel cache switched off (PYOPENCL_NO_CACHE=1,
    POCL_KERNEL_CACHE=0), and cached, as a later run builds them."""
    import pyopencl as cl
    env = dict(os.environ, PYOPENCL_NO_CACHE="1", POCL_KERNEL_CACHE="0")
    proc = subprocess.run([sys.executable, "-c", COLD_BUILD, info.spec], env=env,
                          capture_output=True, text=True, timeout=900)
    if proc.returncode != 0:
        raise UserError(f"the cold kernel build on {info.name} failed: "
                        + (proc.stderr.strip().splitlines() or ["no output"])[-1])
    files = sorted(p.name for p in KERNEL_DIR.glob("*.cl"))
    for _ in range(2):                  # the first fills the caches, the second is timed
        programs = Programs(cl.Context([info.device]))
        t0 = time.perf_counter()
        for f in files:
            programs.program(f)
        cached = time.perf_counter() - t0
    return {"files": len(files), "cold_build_s": float(proc.stdout.split()[-1]),
            "cached_build_s": cached}


def differing_pixels(image: np.ndarray, ref: np.ndarray, tolerance: float = 1e-3) -> int:
    """Pixels of (h, w, 3) image whose largest channel differs from ref's by more than tolerance
    times ref's maximum (a silhouette pixel whose camera ray hits another triangle after float
    rounding, say), or is not finite."""
    peak = float(ref.max())
    close = np.abs(image - ref).max(axis=2) <= tolerance * peak
    return int((~close).sum())          # NaN / inf pixels count as differing


def device_labels(infos: list[DeviceInfo]) -> list[str]:
    """Short, distinct names for tables: the platform's name (PoCL for the Portable Computing
    Language), with the device's name where a platform has several, and the P:D spec where even
    that repeats (two GPUs of one model)."""
    short = ["PoCL" if i.platform == "Portable Computing Language" else i.platform for i in infos]
    named = [f"{s}: {i.name}" if short.count(s) > 1 else s for s, i in zip(short, infos)]
    return [f"{n} ({i.spec})" if named.count(n) > 1 else n for n, i in zip(named, infos)]


class DeviceBench(Timed):
    """Runs a DevicePlan on devices (DeviceInfo, the first is the reference of the image
    comparisons); `bench(scenes) -> DeviceBenchResult`."""

    def __init__(self, infos: list[DeviceInfo], plan: DevicePlan, progress=print):
        super().__init__(progress)
        self.infos, self.plan = infos, plan
        self.devices = [Device.open(i) for i in infos]
        self.labels = device_labels(infos)

    def __call__(self, scenes: list[Scene]) -> DeviceBenchResult:
        result = DeviceBenchResult()
        meta = run_meta(self.devices[0], scenes, self.plan)
        meta["devices"] = [{"device": d.name, "label": label, "spec": info.spec,
                            "version": info.device.version.strip(),
                            "driver": info.device.driver_version.strip(),
                            "compute_units": int(info.device.max_compute_units)}
                           for d, label, info in zip(self.devices, self.labels, self.infos)]
        for d, label, info in zip(self.devices, self.labels, self.infos):
            rec = {"device": d.name, "label": label, **kernel_build_seconds(info)}
            result.builds.append(rec)
            self._log(f"{label}: kernels built in {rec['cold_build_s']:.2f} s cold, "
                      f"{rec['cached_build_s']:.2f} s from the caches")
        every = list(range(len(self.devices)))
        sets = [[k] for k in every] + ([every] if len(every) > 1 else [])
        for scene in scenes:
            bvh = build_bvh(scene.triangles)
            result.renders += self._renders(scene, bvh, sets)
            for d, label in zip(self.devices, self.labels) if self.plan.rays else ():
                run = ray_throughput(scene, [d], self.plan.rays, repeats=self.plan.repeat,
                                     vpl_count=self.plan.vpls or scene.settings.vpl_count,
                                     sets=("renderer",), bvh=bvh)
                r = run["rows"][0]
                result.rays.append({"label": label, "scene": scene.name, "device": d.name,
                                    "rays": r["n_rays"],
                                    "vpls": self.plan.vpls or scene.settings.vpl_count,
                                    "seconds_median": statistics.median(r["seconds"]),
                                    "mrays_per_s": r["mrays_per_s"]})
                self._log(f"{scene.name} on {label}: {r['mrays_per_s']:.2f} M shadow rays/s")
        meta["bench_s"] = time.perf_counter() - self.t0
        result.meta = meta
        return result

    def _renders(self, scene: Scene, bvh, sets: list[list[int]]) -> list[dict]:
        s, plan = scene.settings, self.plan
        common = shared_inputs(self.devices[0], scene, bvh, plan.vpls or s.vpl_count,
                               plan.resolution)
        vpls = common["vpls"]
        pixels = plan.resolution[0] * plan.resolution[1]
        records, baseline = [], {}
        for name in plan.methods:
            method = make_method(name, seed=s.seed)
            built: dict = {}                             # its structure built once, reused
            for chosen in sets:
                devices = [self.devices[k] for k in chosen]
                runs = []
                for _ in range(plan.repeat):
                    runs.append(render(scene, devices, method, **common, **built))
                    built = {"structure": runs[0].structure}
                image = runs[0].image
                baseline.setdefault(name, image)
                median = statistics.median(r.stats["render_s"] for r in runs)
                # render's per-device statistics are in the order of the devices given
                share = {self.labels[k]: p["pixels"] / pixels
                         for k, p in zip(chosen, runs[0].stats["devices"])}
                rec = {"scene": scene.name, "triangles": int(len(scene.triangles)),
                       "method": name, "knob": default_knob(name), "vpls": len(vpls),
                       "resolution": "x".join(map(str, plan.resolution)),
                       "device": " + ".join(d.name for d in devices),
                       "label": " + ".join(self.labels[k] for k in chosen),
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
                          f"{self.labels[0]}: {rec['rel_rmse_vs_first_device']:.2g}")
        return records
