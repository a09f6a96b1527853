"""`wspd-cl bench`: speed against accuracy of every method, on the same inputs, in one run.

Per scene and VPL count, one VPL set, one BVH, the scene's clamp and one device serve every
method. The brute-force reference is rendered once and cached on disk (ReferenceCache). Each
clustering method's knob is swept from almost brute force to very coarse (eps for wspd and
octree-cut, error for lightcuts), every setting rendered `repeat` times (medians), and once more
per repeat with the shadow rays skipped (kernels built with -DWSPD_CL_SKIP_SHADOW_RAYS), which
splits its render time into shadow rays and query / cut. Then the cost growth at the defaults
against the VPL count, and the shadow-ray peer (Embree) on the scene's own rays. `results_page`
turns the BenchResult into docs/results.md, CSV, JSON and charts."""
from __future__ import annotations

import functools
import hashlib
import json
import os
import statistics
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .bvh import build_bvh
from .device import KERNEL_DIR, Device
from .device_scene import DeviceScene
from .errors import UserError
from .metrics import compare_images, relative_error_map
from .methods import METHOD_NAMES, make_method
from .methods.lightcuts import DEFAULT_ERROR, DEFAULT_MAX_CUT
from .methods.wspd import DEFAULT_EPS
from .render import RenderResult, render
from .scene import Scene
from .vpl import VPLs, generate_vpls

SKIP_SHADOW_RAYS = "-DWSPD_CL_SKIP_SHADOW_RAYS"
KNOB_NAMES = {"lightcuts": "error", "wspd": "eps", "octree-cut": "eps", "brute": ""}


@dataclass(frozen=True)
class BenchPlan:
    """What a bench run measures. vpls: VPL counts of the knob sweeps (each its own VPL set and
    reference); eps / errors: the knob values (each method's default is always added); repeat:
    renders per setting, medians reported; growth_vpls: VPL counts of the cost-growth sweep at the
    defaults, at growth_resolution; peer_rays: rays of the Embree comparison (0: none)."""
    methods: tuple[str, ...] = METHOD_NAMES
    vpls: tuple[int, ...] = (100_000,)
    resolution: tuple[int, int] = (64, 64)
    eps: tuple[float, ...] = (0.2, 0.35, 0.5, 1.0, 2.0, 4.0)
    errors: tuple[float, ...] = (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
    max_cut: int = DEFAULT_MAX_CUT
    repeat: int = 3
    growth_vpls: tuple[int, ...] = (1000, 10_000, 100_000, 1_000_000)
    growth_resolution: tuple[int, int] = (32, 32)
    peer_rays: int = 1 << 21

    def knobs(self, method: str) -> list[float | None]:
        if method == "brute":
            return [None]
        values = self.errors if method == "lightcuts" else self.eps
        return sorted(set(values) | {default_knob(method)})


QUICK_PLAN = BenchPlan(vpls=(2000,), resolution=(24, 24), eps=(0.25, 2.0), errors=(0.005, 0.1),
                       repeat=1, growth_vpls=(500, 2000, 8000), growth_resolution=(12, 12),
                       peer_rays=1 << 16)


def shared_inputs(device: Device, scene: Scene, bvh, n: int, resolution) -> dict:
    """The render arguments every method of a comparison shares: one VPL set of n VPLs drawn on
    device with the scene's bounces and seed, the BVH, the scene's clamp, the resolution."""
    s = scene.settings
    vpls, _ = generate_vpls(device, DeviceScene.upload(device, scene, bvh), n, s.max_bounces,
                            s.seed)
    return dict(resolution=tuple(resolution), vpl_count=n, max_bounces=s.max_bounces,
                seed=s.seed, clamp=s.clamp, vpls=vpls, bvh=bvh)


class Timed:
    """Progress lines stamped with the seconds since the run started."""

    def __init__(self, progress=print):
        self.say, self.t0 = progress, time.perf_counter()

    def _log(self, message: str) -> None:
        self.say(f"[{time.perf_counter() - self.t0:6.0f} s] {message}")


def default_knob(method: str) -> float | None:
    return {"lightcuts": DEFAULT_ERROR, "wspd": DEFAULT_EPS, "octree-cut": DEFAULT_EPS}.get(method)


@functools.lru_cache(maxsize=1)
def kernel_sources_digest() -> str:
    """A hash of every kernel source: a cached image is stale when the kernels change."""
    h = hashlib.sha256()
    for path in sorted(KERNEL_DIR.glob("*.[ch]*")):
        h.update(path.name.encode() + path.read_bytes())
    return h.hexdigest()


class ReferenceCache:
    """Brute-force references on disk: <folder>/<key>.exr (linear float32 image) beside
    <key>.json (its render statistics). The key hashes the scene's arrays and camera, the VPL
    set, the resolution, the clamp, the device (whose time the statistics hold) and the kernel
    sources. folder None: no caching."""

    def __init__(self, folder: str | Path | None):
        self.folder = None if folder is None else Path(folder)

    @staticmethod
    def default_folder() -> Path:
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        return Path(base) / "wspd-cl" / "references"

    @staticmethod
    def key(scene: Scene, vpls: VPLs, resolution, clamp: float, device: Device) -> str:
        h = hashlib.sha256()
        for a in (scene.triangles, scene.albedo, scene.emission, vpls.position, vpls.normal,
                  vpls.intensity):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((scene.camera, tuple(resolution), float(clamp), device.name,
                       kernel_sources_digest())).encode())
        return h.hexdigest()[:32]

    def load(self, key: str) -> tuple[np.ndarray, dict] | None:
        from .image import read_image
        if self.folder is None:
            return None
        exr, meta = self.folder / f"{key}.exr", self.folder / f"{key}.json"
        if not (exr.is_file() and meta.is_file()):
            return None
        try:
            return read_image(exr), json.loads(meta.read_text())
        except (UserError, ValueError, OSError):    # a damaged entry is rendered again
            return None

    def store(self, key: str, image: np.ndarray, stats: dict) -> None:
        from .image import atomic_outputs, write_image
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        with atomic_outputs(self.folder / f"{key}.exr", self.folder / f"{key}.json") as (exr, meta):
            write_image(exr, image)
            meta.write_text(json.dumps(stats) + "\n")


@dataclass
class Reference:
    """The brute-force image of one VPL set, its render statistics, and whether it came from
    the cache (then its timing was measured in an earlier run, on the same device)."""
    image: np.ndarray
    stats: dict
    cached: bool


@dataclass
class DefaultMaps:
    """Per-pixel maps of a method at its default knob, for the heat maps: clusters (h, w)
    uint32, error (h, w) float32 relative error against brute force, image (h, w, 3) float32."""
    scene: str
    vpls: int
    method: str
    knob: float | None
    clusters: np.ndarray
    error: np.ndarray
    image: np.ndarray


@dataclass
class BenchResult:
    """records: one dict per measured setting (sweep "knob" or "growth"); maps: the heat-map
    data of the knob sweep's defaults (largest VPL count) and references: the brute-force image
    (h, w, 3) float32 they are compared with, per scene; peers: shadow-ray throughput of ours and
    of Embree per scene; meta: plan, device and machine."""
    records: list[dict] = field(default_factory=list)
    maps: list[DefaultMaps] = field(default_factory=list)
    references: dict[str, np.ndarray] = field(default_factory=dict)
    peers: list[dict] = field(default_factory=list)
    meta: dict = field(default_factory=dict)


class Bench(Timed):
    """Runs a BenchPlan on one device; `bench(scenes) -> BenchResult`."""

    def __init__(self, device: Device, plan: BenchPlan, cache: ReferenceCache, progress=print):
        super().__init__(progress)
        self.device, self.plan, self.cache = device, plan, cache
        self.no_rays = Device(device.context, (SKIP_SHADOW_RAYS,))

    def __call__(self, scenes: list[Scene]) -> BenchResult:
        result = BenchResult(meta=run_meta(self.device, scenes, self.plan))
        for scene in scenes:
            bvh = build_bvh(scene.triangles)
            for n in self.plan.vpls:
                records, maps, ref = self._knob_sweep(scene, bvh, n)
                result.records += records
                if n == max(self.plan.vpls):
                    result.maps += maps
                    result.references[scene.name] = ref.image
            if self.plan.growth_vpls:
                result.records += self._growth(scene, bvh)
            if self.plan.peer_rays:
                result.peers.append(self._peer(scene))
        result.meta["bench_s"] = time.perf_counter() - self.t0
        return result

    def stress(self, scenes: list[Scene]) -> BenchResult:
        """The stability table: every method at its default on each scene's own settings (VPLs,
        bounces, seed, resolution) against brute force on the same VPLs; the maps of every case
        are kept, for the pictures of each method's worst case."""
        result = BenchResult(meta=run_meta(self.device, scenes, self.plan))
        for scene in scenes:
            bvh = build_bvh(scene.triangles)
            common = shared_inputs(self.device, scene, bvh, scene.settings.vpls, scene.resolution)
            ref = self._reference(scene, common)
            result.records.append(self._brute_record("stress", scene, ref, common))
            result.references[scene.name] = ref.image
            for method in self.plan.methods:
                if method != "brute":
                    knob = default_knob(method)
                    rec, first = self._measure("stress", scene, method, knob, common, ref)
                    result.records.append(rec)
                    result.maps.append(_maps(scene, common, method, knob, first, ref))
        result.meta["bench_s"] = time.perf_counter() - self.t0
        return result

    def _reference(self, scene: Scene, common: dict) -> Reference:
        vpls = common["vpls"]
        key = self.cache.key(scene, vpls, common["resolution"], common["clamp"], self.device)
        hit = self.cache.load(key)
        if hit is not None:
            self._log(f"{scene.name} {len(vpls)} VPLs: brute-force reference from the cache")
            return Reference(hit[0], hit[1], True)
        self._log(f"{scene.name} {len(vpls)} VPLs: rendering the brute-force reference "
                  f"({common['resolution'][0]}x{common['resolution'][1]})")
        r = render(scene, self.device, make_method("brute"), progress=True, **common)
        stats = {**r.stats, "render_s_no_shadow_rays": render(scene, self.no_rays,
                 make_method("brute"), **common).stats["render_s"]}
        self.cache.store(key, r.image, stats)
        return Reference(r.image, stats, False)

    def _knob_sweep(self, scene: Scene, bvh, n: int):
        common = shared_inputs(self.device, scene, bvh, n, self.plan.resolution)
        ref = self._reference(scene, common)
        records = [self._brute_record("knob", scene, ref, common)]
        maps = []
        for method in self.plan.methods:
            if method == "brute":
                continue
            for knob in self.plan.knobs(method):
                rec, first = self._measure("knob", scene, method, knob, common, ref)
                records.append(rec)
                if knob == default_knob(method):
                    maps.append(_maps(scene, common, method, knob, first, ref))
        return records, maps, ref

    def _growth(self, scene: Scene, bvh) -> list[dict]:
        records = []
        for n in self.plan.growth_vpls:
            common = shared_inputs(self.device, scene, bvh, n, self.plan.growth_resolution)
            ref = self._reference(scene, common)
            records.append(self._brute_record("growth", scene, ref, common))
            for method in self.plan.methods:
                if method != "brute":
                    records.append(self._measure("growth", scene, method, default_knob(method),
                                                 common, ref)[0])
        return records

    def _peer(self, scene: Scene) -> dict:
        import importlib.util

        from .raybench import shadow_ray_throughput
        embree = importlib.util.find_spec("embreex") is not None
        r = shadow_ray_throughput(scene, self.device, self.plan.peer_rays,
                                  repeats=max(3, self.plan.repeat), embree=embree)
        msg = f"{scene.name}: our any-hit kernel {r['mrays_per_s']:.2f} M rays/s"
        if embree:
            msg += (f", Embree {r['embree']['mrays_per_s']:.2f} M rays/s (agreement "
                    f"{100 * r['embree']['agreement']:.3f}%)")
        self._log(msg)
        return r

    def _brute_record(self, sweep: str, scene: Scene, ref: Reference, common: dict) -> dict:
        st = ref.stats
        rec = _record(sweep, scene, "brute", None, common, st, [st["render_s"]],
                      [st["render_kernel_s"]], [st["render_s_no_shadow_rays"]], 0.0,
                      compare_images(ref.image, ref.image), ref)
        rec.update(_image_checks(ref.image, ref.image))
        return rec

    def _measure(self, sweep: str, scene: Scene, method_name: str, knob, common: dict,
                 ref: Reference) -> tuple[dict, RenderResult]:
        kw = ({"error": knob, "max_cut": self.plan.max_cut} if method_name == "lightcuts"
              else {"eps": knob})
        method = make_method(method_name, seed=scene.settings.seed, **kw)  # built once, reused
        runs = [render(scene, self.device, method, **common) for _ in range(self.plan.repeat)]
        bare = [render(scene, self.no_rays, method, **common) for _ in range(self.plan.repeat)]
        st = runs[0].stats
        build_s = sum(st.get(k, 0.0) for k in ("octree_build_s", "wspd_build_s", "light_tree_build_s"))
        rec = _record(sweep, scene, method_name, knob, common, st, [r.stats["render_s"] for r in runs],
                      [r.stats["render_kernel_s"] for r in runs], [r.stats["render_s"] for r in bare],
                      build_s, compare_images(ref.image, runs[0].image), ref)
        rec.update(_image_checks(runs[0].image, ref.image))
        rec["clusters_mean_no_shadow_rays"] = bare[0].stats["clusters_per_pixel"]["mean"]
        self._log(f"{scene.name} {len(common['vpls'])} VPLs {method_name} {KNOB_NAMES[method_name]} "
                  f"{knob:g}: render {rec['render_s']:.2f} s ({100 * rec['shadow_ray_share']:.0f}% "
                  f"shadow rays), build {build_s:.2f} s, {rec['shadow_rays_per_pixel']:.0f} rays/px, "
                  f"rel. RMSE {rec['rel_rmse']:.4f}, p99 {rec['rel_err_p99']:.4f}")
        return rec, runs[0]


def _maps(scene: Scene, common: dict, method: str, knob, first: RenderResult,
          ref: Reference) -> DefaultMaps:
    return DefaultMaps(scene.name, len(common["vpls"]), method, knob, first.clusters,
                       relative_error_map(first.image, ref.image), first.image)


def run_meta(device: Device, scenes: list[Scene], plan) -> dict:
    """What a bench run ran on: date, device, machine, scenes and the plan (a dataclass)."""
    import platform
    d = device.context.devices[0]
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    return {"date": time.strftime("%Y-%m-%d"), "device": device.name,
            "device_version": d.version.strip(), "driver_version": d.driver_version.strip(),
            "compute_units": int(d.max_compute_units), "cpu": cpu,
            "logical_cpus": os.cpu_count(), "python": platform.python_version(),
            "scenes": [{"name": s.name, "triangles": int(len(s.triangles)),
                        "emitter_triangles": int(s.emitter_mask.sum())} for s in scenes],
            "plan": dict(vars(plan))}


def _image_checks(image: np.ndarray, ref: np.ndarray) -> dict:
    """finite: no NaN or infinity; nonnegative: no negative radiance; max_abs_error: the largest
    |test - reference| over pixels and channels, as a fraction of the reference's maximum (in
    radiance where the reference is black)."""
    peak = float(ref.max())
    err = float(np.abs(image.astype(np.float64) - ref).max()) if image.size else 0.0
    return {"finite": bool(np.isfinite(image).all()), "nonnegative": bool((image >= 0).all()),
            "reference_max": peak, "max_abs_error": err / peak if peak > 0 else err}


def _record(sweep, scene, method, knob, common, st, render_s, kernel_s, bare_s, build_s, m,
            ref: Reference) -> dict:
    """One measured setting as a flat, JSON-ready dict (the lists hold the single runs)."""
    median, bare = statistics.median(render_s), statistics.median(bare_s)
    ref_s = ref.stats["render_s"]
    e = m["relative_error"]
    w, h = common["resolution"]
    return {"sweep": sweep, "scene": scene.name, "triangles": int(len(scene.triangles)),
            "method": method, "knob_name": KNOB_NAMES[method], "knob": knob,
            "default": knob == default_knob(method), "vpls": len(common["vpls"]),
            "resolution": f"{w}x{h}", "clamp": common["clamp"], "device": st["device"],
            "repeats": len(render_s), "render_s": median, "render_s_runs": render_s,
            "render_kernel_s": statistics.median(kernel_s), "build_s": build_s,
            "render_s_no_shadow_rays": bare,
            "shadow_ray_share": max(0.0, 1.0 - bare / median) if median > 0 else 0.0,
            "shadow_rays_per_pixel": st["shadow_rays_per_pixel"],
            "clusters_mean": st["clusters_per_pixel"]["mean"],
            "clusters_p95": st["clusters_per_pixel"]["p95"],
            "clusters_max": st["clusters_per_pixel"]["max"],
            "rel_rmse": m["relative_rmse"], "rel_err_mean": e["mean"], "rel_err_p95": e["p95"],
            "rel_err_p99": e["p99"], "rel_err_max": e["max"], "psnr_db": m["psnr_db"],
            "flip": m["flip"], "ssim": m["ssim"],
            "cut_truncated_pixels": st.get("cut_truncated_pixels", 0),
            "speedup": ref_s / median if median > 0 else None,
            "speedup_with_build": ref_s / (median + build_s) if median + build_s > 0 else None,
            "reference_render_s": ref_s, "reference_cached": ref.cached}


def plan_with(base: BenchPlan, **overrides) -> BenchPlan:
    """base with the options that were given (None: keep the base's value)."""
    return replace(base, **{k: v for k, v in overrides.items() if v is not None})
