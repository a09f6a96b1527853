"""`wspd-cl bench --truth`: the VPL images against the path-traced truth (Mitsuba 3), and against
the path tracer a user would run instead.

Per scene, one truth (wspd_cl/truth/mitsuba.py, cached) at the plan's resolution and the scene's
bounces. Then
- the VPL method's own bias: brute force against the truth as the VPL count varies (at the
  scene's clamp) and as the clamp varies (at clamp_vpls VPLs);
- every method at its defaults against the truth on the same VPL sets (one per count), its time
  to the image: VPL generation + G-buffer + the method's build + shading, BVH and kernel builds
  excluded (as Mitsuba's scene load is);
- Mitsuba's path tracer at increasing spp (seeds other than the truth's), its render time
  (the second of two runs: the first compiles Dr.Jit's kernels for that launch size).
Errors are relative RMSE, p99 relative error and FLIP (HDR) against the truth; the truth's own
noise is recorded with it (an error below it cannot be measured)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..base.settings import RenderSettings
from ..structures.bvh import build_bvh
from ..device.opencl import Device
from ..tracing.packed_scene import PackedScene
from ..tracing.scene_setup import set_up_scene
from ..base.errors import UserError
from ..methods import METHOD_NAMES, make_method
from ..images.metrics import compare_images
from ..pipeline.render import render
from ..scene.loader import Scene
from .plan import default_knob
from .shared import Timed, run_meta

FLIP_AIM = 0.05          # the aim: FLIP (HDR) against the truth at most this


@dataclass(frozen=True)
class TruthPlan:
    """resolution of every image; truth_spp: samples per pixel of the truth; vpls: VPL counts of
    the count sweep (brute force and every method at its default, scene's clamp); clamps: of the
    clamp sweep (brute force at clamp_vpls VPLs); spp: Mitsuba's path tracer's runs; direct_spp,
    direct_vpls: the direct-light check (bounces 0, the smallest clamp)."""
    methods: tuple[str, ...] = METHOD_NAMES
    resolution: tuple[int, int] = (64, 64)
    truth_spp: int = 32768
    vpls: tuple[int, ...] = (1000, 10_000, 100_000, 1_000_000)
    clamps: tuple[float, ...] = (1e-4, 1e-3, 0.01, 0.05)
    clamp_vpls: int = 100_000
    spp: tuple[int, ...] = (4, 16, 64, 256, 1024, 4096)
    direct_spp: int = 8192
    direct_vpls: int = 100_000


QUICK_TRUTH_PLAN = TruthPlan(resolution=(16, 16), truth_spp=256, vpls=(500, 2000),
                             clamps=(1e-3, 0.01), clamp_vpls=2000, spp=(4, 16), direct_spp=256,
                             direct_vpls=2000)


@dataclass
class TruthBenchResult:
    """records: one flat dict per image (sweep "direct", "vpls", "clamp", "method" or
    "mitsuba");
    truths: per scene, the truth's statistics (spp, noise, seconds, variant); images: per
    scene, the truth, brute force at clamp_vpls and the Mitsuba run closest to it in time (with
    its record), for the page's picture; meta."""
    records: list[dict] = field(default_factory=list)
    truths: dict[str, dict] = field(default_factory=dict)
    images: dict[str, dict] = field(default_factory=dict)
    meta: dict = field(default_factory=dict)


def error_record(image: np.ndarray, truth: np.ndarray, noise: float) -> dict:
    """The metrics of image against the truth: relative RMSE (raw, and with the truth's noise
    taken out in quadrature), p99 relative error, FLIP."""
    m = compare_images(truth, image)
    rmse = m["relative_rmse"]
    return {"rel_rmse": rmse, "rel_rmse_less_noise": float(np.sqrt(max(0.0, rmse ** 2 - noise ** 2))),
            "rel_err_p99": m["relative_error"]["p99"], "flip": m["flip"],
            "energy_ratio": float(image.sum() / truth.sum())}


class TruthBench(Timed):
    """Runs a TruthPlan on one device: `bench(scenes) -> TruthBenchResult`. truth_cache: the
    folder of cached truths (None: none)."""

    def __init__(self, device: Device, plan: TruthPlan, truth_cache, progress=print):
        super().__init__(progress)
        self.device, self.plan, self.truth_cache = device, plan, truth_cache

    def __call__(self, scenes: list[Scene]) -> TruthBenchResult:
        from ..truth.mitsuba import MitsubaTruth, choose_variant, render_truth
        variant, why = choose_variant()
        result = TruthBenchResult(meta=run_meta(self.device, scenes, self.plan))
        result.meta["mitsuba_variant"], result.meta["mitsuba_variant_why"] = variant, why
        import mitsuba
        result.meta["mitsuba_version"] = mitsuba.__version__
        for scene in scenes:
            bounces = scene.settings.max_bounces
            self._log(f"{scene.name}: truth, {self.plan.truth_spp} spp")
            truth, cached = render_truth(scene, self.plan.resolution, self.plan.truth_spp,
                                         bounces, 0, self.truth_cache)
            result.truths[scene.name] = {**truth.stats(), "cached": cached}
            result.images[scene.name] = {"truth": truth.image}
            self._log(f"{scene.name}: truth noise {truth.noise:.2%} rel. RMSE"
                      + (" (cached)" if cached else f", {truth.seconds:.0f} s"))
            bvh = build_bvh(scene.triangles)
            result.records.append(self._direct(scene, bvh))
            result.records += self._vpl_runs(scene, bvh, truth, result.images[scene.name])
            mt = MitsubaTruth(scene, self.plan.resolution, bounces)
            brute_s = next(r["seconds"] for r in result.records if r["scene"] == scene.name
                           and r["sweep"] == "vpls" and r["vpls"] == self.plan.clamp_vpls)
            images, closest = result.images[scene.name], np.inf
            for k, spp in enumerate(self.plan.spp):
                mt(spp, seed=2000 + k)          # Dr.Jit compiles its kernels per launch size
                run = mt(spp, seed=1000 + k)
                rec = self._record(scene, "mitsuba", "mitsuba", None, None, spp, run.seconds,
                                   run.image, truth)
                result.records.append(rec)
                if abs(np.log(run.seconds / brute_s)) < closest:   # for the pictures
                    closest = abs(np.log(run.seconds / brute_s))
                    images["mitsuba"], images["mitsuba_record"] = run.image, rec
                self._log(f"{scene.name}: mitsuba {spp} spp {run.seconds:.2f} s, FLIP "
                          f"{rec['flip']:.4f}")
        result.meta["bench_s"] = time.perf_counter() - self.t0
        return result

    def _direct(self, scene: Scene, bvh) -> dict:
        """Direct light only: brute force over direct_vpls VPLs at the smallest clamp against a
        direct-light truth of direct_spp (sweep "direct")."""
        from ..truth.mitsuba import render_truth
        plan, s = self.plan, scene.settings
        truth, _ = render_truth(scene, plan.resolution, plan.direct_spp, 0, 0, self.truth_cache)
        clamp = min(plan.clamps)
        r = render(scene, self.device, make_method("brute", seed=s.seed),
                   RenderSettings(vpl_count=plan.direct_vpls, max_bounces=0, clamp=clamp,
                                  seed=s.seed, resolution=plan.resolution),
                   bvh=bvh)
        rec = self._record(scene, "direct", "brute", plan.direct_vpls, clamp, None,
                           r.stats["render_s"], r.image, truth, render_s=r.stats["render_s"])
        self._log(f"{scene.name}: direct light, brute {plan.direct_vpls} VPLs: rel. RMSE "
                  f"{rec['rel_rmse']:.2e}, truth noise {truth.noise:.2e} ({truth.spp} spp)")
        return rec

    def _vpl_runs(self, scene: Scene, bvh, truth, images: dict) -> list[dict]:
        """Per VPL count (one VPL set each): every method at its default at the scene's clamp
        (brute force's records: sweep "vpls", the others' "method"); at clamp_vpls, brute force
        at each clamp (sweep "clamp"). images gets brute force's at clamp_vpls (the picture's)."""
        plan, s = self.plan, scene.settings
        packed = PackedScene.pack(scene, bvh)
        methods = ("brute",) + tuple(m for m in plan.methods if m != "brute")
        out = []
        for n in sorted(set(plan.vpls) | {plan.clamp_vpls}):
            setup = set_up_scene(scene, self.device, replace(s, vpl_count=n, spp=1,
                                                             resolution=plan.resolution),
                                 bvh=bvh, packed=packed)
            vpl_s = setup.stats["vpl_generation_s"]        # kernels built before it is timed
            runs = ([(m, s.clamp, "vpls" if m == "brute" else "method") for m in methods]
                    if n in plan.vpls else [])
            if n == plan.clamp_vpls:
                runs += [("brute", c, "clamp") for c in plan.clamps
                         if not (c == s.clamp and n in plan.vpls)]
            for method, clamp, sweep in runs:
                r = render(scene, self.device, make_method(method, seed=s.seed),
                           **setup.render_args(clamp=clamp))
                st = r.stats
                seconds = vpl_s + st["gbuffer_s"] + st["method_build_s"] + st["render_s"]
                rec = self._record(scene, sweep, method, n, clamp, None, seconds, r.image, truth,
                                   knob=default_knob(method), render_s=st["render_s"])
                out.append(rec)
                if sweep == "vpls" and n == plan.clamp_vpls:
                    images["brute"] = r.image
                    if clamp in plan.clamps:
                        out.append({**rec, "sweep": "clamp"})     # the clamp sweep's own point
                self._log(f"{scene.name}: {method} {n} VPLs clamp {clamp:g}: {seconds:.2f} s, "
                          f"FLIP {rec['flip']:.4f}")
        return out

    def _record(self, scene: Scene, sweep: str, method: str, vpls, clamp, spp, seconds: float,
                image: np.ndarray, truth, knob=None, render_s=None) -> dict:
        return {"sweep": sweep, "scene": scene.name, "method": method, "knob": knob,
                "vpls": vpls, "clamp": clamp, "spp": spp,
                "resolution": f"{self.plan.resolution[0]}x{self.plan.resolution[1]}",
                "seconds": seconds, "render_s": render_s, "truth_noise": truth.noise,
                **error_record(image, truth.image, truth.noise)}


def check_truth_extras() -> None:
    """bench --truth needs Mitsuba (the truth), FLIP (its main metric) and a vectorised Mitsuba
    variant (timing the scalar one against our renderer on every core would not be fair)."""
    import os

    from ..truth.mitsuba import FAST_VARIANT, choose_variant, require_mitsuba
    require_mitsuba()
    try:
        import flip_evaluator  # noqa: F401
    except ImportError:
        raise UserError("bench --truth reports FLIP: pip install 'wspd-cl[metrics]'") from None
    variant, why = choose_variant()
    if variant != FAST_VARIANT and os.environ.get("WSPD_CL_MITSUBA_VARIANT") != variant:
        raise UserError(f"bench --truth times Mitsuba against the renderer on every core, which "
                        f"its {variant} variant cannot ({why}); set "
                        f"WSPD_CL_MITSUBA_VARIANT={variant} to time it anyway")
