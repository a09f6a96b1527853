"""`wspd-cl bench`: speed against accuracy of every method, on the same inputs, in one run.

Per scene and VPL count, one VPL set, one BVH, the scene's clamp and one device serve every
method. The brute-force reference is rendered once and cached on disk (cache.ReferenceCache).
Each clustering method's knob is swept from almost brute force to very coarse (eps for wspd and
octree-cut, error for lightcuts), every setting rendered `repeat` times (medians), and once more
per repeat with the shadow rays skipped (kernels built with -DWSPD_CL_SKIP_SHADOW_RAYS), which
splits its render time into shadow rays and query / cut. Then the cost growth at the defaults
against the VPL count, and the shadow-ray peer (Embree) on the scene's own rays. results_page.py
turns the BenchResult into docs/results.md, CSV, JSON and charts."""
from __future__ import annotations

import time

from ..structures.bvh import build_bvh
from ..device.opencl import Device
from ..methods import DEFAULT_METHOD, make_method
from ..pipeline.render import RenderResult, render
from ..scene.loader import Scene
from ..images.cache import ReferenceCache
from .plan import BenchPlan, default_knob, knob_name
from .records import BenchResult, Reference, brute_record, default_maps, setting_record
from .shared import Timed, bundled_scenes, run_meta, shared_inputs

# the method whose images the knob sweep shows beside the default method's at equal render time
# (its noise: results_page's "Noise at equal render time")
EQUAL_TIME_PEER = "slc"


class Bench(Timed):
    """Runs a BenchPlan on one device; `bench(scenes) -> BenchResult`."""

    def __init__(self, device: Device, plan: BenchPlan, cache: ReferenceCache, progress=print):
        super().__init__(progress)
        self.device, self.plan, self.cache = device, plan, cache
        self.no_rays = device.with_variant(skip_shadow_rays=True)   # device/variants.py
        self.peer_devices: list[Device] | None = None

    def with_plan(self, plan: BenchPlan) -> "Bench":
        """This bench (its device, cache, clock and progress) running another plan."""
        other = Bench.__new__(Bench)
        other.__dict__.update(self.__dict__, plan=plan)
        return other

    def __call__(self, scenes: list[Scene]) -> BenchResult:
        result = BenchResult(meta=run_meta(self.device, scenes, self.plan))
        for scene in scenes:
            bvh = build_bvh(scene.triangles)
            for n in self.plan.vpls:
                records, maps, ref, equal_time = self._knob_sweep(scene, bvh, n)
                result.records += records
                if n == max(self.plan.vpls):
                    result.maps += maps
                    result.equal_time += equal_time
                    result.references[scene.name] = ref.image
            if self.plan.growth_vpls:
                result.records += self._growth(scene, bvh)
            if self.plan.peer_rays:
                result.peers.append(self._peer(scene, bvh))
        if self.plan.peer_rays and self.plan.bvh_scale:
            from ..scene.loader import load_scene
            from .rays import bvh_quality
            big = load_scene(bundled_scenes("bench") / "stress" / "million_triangles.toml")
            result.meta["bvh_scale"] = bvh_quality("million_triangles (stress)", big.triangles)
            self._log(f"BVH of {len(big.triangles)} triangles: "
                      f"{result.meta['bvh_scale']['build_s']:.1f} s")
        result.meta["bench_s"] = time.perf_counter() - self.t0
        return result

    def stress(self, scenes: list[Scene], seed_scenes: list[Scene] = ()) -> BenchResult:
        """The stability table: every method at its default on each scene's own settings (VPLs,
        bounces, seed, resolution) against brute force on the same VPLs; the maps of every case
        are kept, for the pictures of each method's worst case. seed_scenes: those of the table
        over the representatives' seed (seeds.py), in meta["over_seeds"]."""
        result = BenchResult(meta=run_meta(self.device, scenes, self.plan))
        for scene in scenes:
            bvh = build_bvh(scene.triangles)
            common = shared_inputs(self.device, scene, bvh, scene.settings.vpl_count,
                                   scene.resolution)
            ref = self._reference(scene, common)
            result.records.append(brute_record("stress", scene, ref, common))
            result.references[scene.name] = ref.image
            for method in self.plan.methods:
                if method != "brute":
                    knob = default_knob(method)
                    rec, first = self._measure("stress", scene, method, knob, common, ref)
                    result.records.append(rec)
                    result.maps.append(default_maps(scene, common, method, knob, first, ref))
        if seed_scenes:
            from .seeds import seed_sweep
            result.meta["over_seeds"] = seed_sweep(self, seed_scenes)
        result.meta["bench_s"] = time.perf_counter() - self.t0
        return result

    def _reference(self, scene: Scene, common: dict) -> Reference:
        vpls, settings = common["vpls"], common["settings"]
        key = self.cache.key(scene, vpls, settings.resolution, settings.clamp, self.device,
                             settings.spp)
        hit = self.cache.load(key)
        if hit is not None:
            self._log(f"{scene.name} {len(vpls)} VPLs: brute-force reference from the cache")
            return Reference(hit[0], hit[1], True)
        spp = settings.spp
        self._log(f"{scene.name} {len(vpls)} VPLs: rendering the brute-force reference "
                  f"({settings.width}x{settings.height}"
                  f"{f' x {spp} spp' if spp > 1 else ''})")
        r = render(scene, self.device, make_method("brute"), progress=True, **common)
        stats = {**r.stats, "render_s_no_shadow_rays": render(scene, self.no_rays,
                 make_method("brute"), **common).stats["render_s"]}
        self.cache.store(key, r.image, stats)
        return Reference(r.image, stats, False)

    def _knob_sweep(self, scene: Scene, bvh, n: int):
        common = shared_inputs(self.device, scene, bvh, n, self.plan.resolution)
        ref = self._reference(scene, common)
        records = [brute_record("knob", scene, ref, common)]
        maps, peer = [], []
        for method in self.plan.methods:
            if method == "brute":
                continue
            for knob in self.plan.knobs(method):
                rec, first = self._measure("knob", scene, method, knob, common, ref)
                records.append(rec)
                if knob == default_knob(method):
                    maps.append(default_maps(scene, common, method, knob, first, ref))
                if method == EQUAL_TIME_PEER:
                    peer.append((rec, first))
        return records, maps, ref, self._equal_time(scene, common, ref, records, maps, peer)

    @staticmethod
    def _equal_time(scene, common, ref, records, maps, peer) -> list:
        """[the default method's maps at its default, the peer's at the knob whose render time
        is nearest it (log ratio)], or [] where either did not run."""
        import math
        mine = [m for m in maps if m.method == DEFAULT_METHOD]
        default = [r for r in records if r["method"] == DEFAULT_METHOD and r["default"]]
        if not mine or not default or not peer:
            return []
        t = default[0]["render_s"]
        rec, first = min(peer, key=lambda p: abs(math.log(p[0]["render_s"] / t)))
        return [mine[0], default_maps(scene, common, EQUAL_TIME_PEER, rec["knob"], first, ref)]

    def _growth(self, scene: Scene, bvh) -> list[dict]:
        records = []
        for n in self.plan.growth_vpls:
            common = shared_inputs(self.device, scene, bvh, n, self.plan.growth_resolution)
            ref = self._reference(scene, common)
            records.append(brute_record("growth", scene, ref, common))
            for method in self.plan.methods:
                if method != "brute":
                    records.append(self._measure("growth", scene, method, default_knob(method),
                                                 common, ref)[0])
        return records

    def _peer(self, scene: Scene, bvh) -> dict:
        """Our ray kernels on every usable device (the bench's own and the others, the unusable
        ones named in a warning), and Embree when embreex is installed, on the scene's ray sets
        (bench/rays.py)."""
        import importlib.util

        from ..device.opencl import found_devices, usable_devices
        from .rays import bvh_quality, ray_throughput
        embree = importlib.util.find_spec("embreex") is not None
        if self.peer_devices is None:         # opened (and their kernels built) once per run
            others = [i for i in found_devices() if i.device != self.device.context.devices[0]]
            self.peer_devices = [self.device] + [
                Device.open(i) for i in usable_devices(others, "the bench's ray section",
                                                       allow_none=True)]
        result = ray_throughput(scene, self.peer_devices, self.plan.peer_rays,
                                repeats=max(5, self.plan.repeat), embree=embree, bvh=bvh,
                                progress=self._log)
        result["bvh"] = bvh_quality(scene.name, scene.triangles)
        return result

    def _measure(self, sweep: str, scene: Scene, method_name: str, knob, common: dict,
                 ref: Reference, split_shadow_rays: bool = True) -> tuple[dict, RenderResult]:
        """One setting rendered plan.repeat times (and as often with the shadow rays skipped,
        unless not split_shadow_rays), its record against ref and its first render."""
        method = make_method(method_name, seed=scene.settings.seed,
                             **self.plan.method_params(method_name, knob))
        runs = [render(scene, self.device, method, **common)]
        built = {"structure": runs[0].structure}                    # built once, reused
        runs += [render(scene, self.device, method, **common, **built)
                 for _ in range(self.plan.repeat - 1)]
        bare = [render(scene, self.no_rays, method, **common, **built)
                for _ in range(self.plan.repeat * split_shadow_rays)]
        st = runs[0].stats
        build_s = st["structure_build_s"]
        rec = setting_record(sweep, scene, method_name, knob, common, st,
                             [r.stats["render_s"] for r in runs],
                             [r.stats["render_kernel_s"] for r in runs],
                             [r.stats["render_s"] for r in bare] or None, build_s,
                             runs[0].image, ref)
        rec["clusters_mean_no_shadow_rays"] = (bare[0].stats["clusters_per_pixel"]["mean"]
                                               if bare else None)
        share = "" if not bare else f" ({100 * rec['shadow_ray_share']:.0f}% shadow rays)"
        w, h = common["settings"].resolution
        self._log(f"{scene.name} {len(common['vpls'])} VPLs {w}x{h} {method_name} "
                  f"{knob_name(method_name)} {knob:g}: render {rec['render_s']:.2f} s{share}, "
                  f"build {build_s:.2f} s, {rec['shadow_rays_per_pixel']:.0f} rays/px, "
                  f"rel. RMSE {rec['rel_rmse']:.4f}, p99 {rec['rel_err_p99']:.4f}")
        return rec, runs[0]
