"""The measurements of docs/design.md §8 (Stochastic Lightcuts), printed as markdown tables.

1. Where slc's render time goes, per bundled scene at the bench's inputs (100k VPLs, the same
   VPLs, BVH, clamp and device for every run): slc at each cut size as it is, built with
   -DWSPD_CL_SLC_SKIP_DESCENT (each cut node's light taken at its representative: the cut alone,
   biased) and with the shadow rays skipped as well. Choosing the cut is what a cut shared by a
   block of pixels (Lin and Yuksel 2020) would save, so its share is the most that sharing could
   gain at an equal cut size.
2. Two importances of a node for the descent and the cut, over 32 seeds at 12x12 pixels and 2000
   VPLs: the per-render relative RMSE against brute force (median, mean, max). The shipped one
   is the Lightcuts bound (kernels/slc.cl); the other is pbrt-v4's form (the distance to the
   box centre clamped by its half-diagonal, cosine bounds from the bounding sphere), built here
   from a copy of the kernels with the bound's lines replaced, as it ships nowhere.
3. At 16 gather points per pixel (the regime of the paper's figures, where a pixel's samples
   average SLC's noise): slc's cut sizes and the error knobs of lightcuts and wspd-tiles swept at
   32x32 pixels and 50k VPLs (the samples bench's inputs), against brute force at 16 spp on the
   same VPLs and gather points, and the equal-error ratios of their fronts.

python docs/slc_measure.py [RESOLUTION] [--part=N ...] (128 by default, as the bench's, for part 1; about 15
minutes on 2 cores with the bench's brute-force references cached, those of part 3 rendered
and cached if missing, about 4 minutes)."""
import statistics
import sys
import warnings
from pathlib import Path

import numpy as np

from wspd_cl.base.settings import RenderSettings
from wspd_cl.bench.shared import shared_inputs
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import KERNEL_DIR, Device, select_device
from wspd_cl.methods import make_method
from wspd_cl.images.metrics import relative_rmse
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene
from wspd_tiles_measure import reference      # beside this script: the cached reference

RES = int(next((a for a in sys.argv[1:] if a.isdigit()), 128))
N = 100_000
CUTS = (64, 256, 1024)
SCENES = ("cornell_box", "sphere_hall", "lamp_city")

# pbrt-v4's LightBounds::Importance in the kernel's terms (the shipped bound's two lines replaced)
BOUND = """    return luminance(s->albedo * lt_power[c].xyz)
           * cluster_bound(f, lt_lo[c].xyz, lt_hi[c].xyz, lt_cone[c], dmin2);"""
CENTRE = """    float3 lo = lt_lo[c].xyz, hi = lt_hi[c].xyz;
    float3 w = 0.5f * (lo + hi) - s->pos, h = 0.5f * (hi - lo);
    float d2 = dot(w, w), r2 = dot(h, h), cos_p = 1.0f;
    if (d2 > r2) {
        float inv = rsqrt(d2);
        float cos_t = dot(s->normal, w) * inv, sin_t = sqrt(fmax(0.0f, 1.0f - cos_t * cos_t));
        float sin_b = sqrt(r2) * inv, cos_b = sqrt(fmax(0.0f, 1.0f - sin_b * sin_b));
        if (cos_t < cos_b)
            cos_p = fmax(0.0f, cos_t * cos_b + sin_t * sin_b);
    }
    float cos_x = cos_p > 0.0f ? emitter_cosine(w, h, lt_cone[c]) : 0.0f;
    return cos_x <= 0.0f ? 0.0f : luminance(s->albedo * lt_power[c].xyz) * cos_p * cos_x
                                  / fmax(fmax(d2, r2), dmin2);"""


def median_render_s(dev, scene, method, common, built, runs=3):
    return statistics.median(render(scene, dev, method, **common, **built).stats["render_s"]
                             for _ in range(runs))


def time_split(info):
    print(f"Where slc's time goes ({RES}x{RES}, {N} VPLs; medians of 3; seconds):\n")
    print("| scene | cut size | render s | without the descent | without descent and rays "
          "| descent share | cut share | shadow-ray share | rel. RMSE |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    base = Device.open(info)
    variants = [base.with_variant(slc_skip_descent=True),
                base.with_variant(slc_skip_descent=True, skip_shadow_rays=True)]
    for name in SCENES:
        scene = load_scene(f"scenes/{name}.toml")
        common = shared_inputs(base, scene, build_bvh(scene.triangles), N, (RES, RES))
        ref = reference(base, scene, common)
        for k in CUTS:
            method = make_method("slc", cut_size=k, seed=scene.settings.seed)
            first = render(scene, base, method, **common)
            built = {"structure": first.structure}
            full = median_render_s(base, scene, method, common, built)
            no_descent, bare = (median_render_s(d, scene, method, common, built) for d in variants)
            print(f"| {name} | {k} | {full:.3f} | {no_descent:.3f} | {bare:.3f} | "
                  f"{(full - no_descent) / full:.0%} | {bare / full:.0%} | "
                  f"{(no_descent - bare) / full:.0%} | {relative_rmse(first.image, ref):.4f} |")


def importances(info):
    print("\nTwo importances (12x12 pixels, 2000 VPLs, 32 seeds; per-render relative RMSE "
          "against brute force: median / mean / max):\n")
    print("| scene | cut size | Lightcuts bound (shipped) | centre distance (pbrt-v4) |")
    print("| --- | ---: | --- | --- |")
    import shutil
    import tempfile

    import wspd_cl.device.opencl as device_module
    source = (KERNEL_DIR / "slc.cl").read_text()
    assert BOUND in source, "kernels/slc.cl changed: update BOUND"
    variant = Path(tempfile.mkdtemp()) / "kernels"
    shutil.copytree(KERNEL_DIR, variant)
    (variant / "slc.cl").write_text(source.replace(BOUND, CENTRE))
    for name in ("cornell_box", "lamp_city"):
        scene = load_scene(f"scenes/{name}.toml")
        dev = Device.open(info)
        kw = dict(settings=RenderSettings(vpl_count=2000, max_bounces=scene.settings.max_bounces,
                                          clamp=scene.settings.clamp, seed=0, resolution=(12, 12)),
                  bvh=build_bvh(scene.triangles))
        ref = render(scene, dev, make_method("brute"), **kw)
        kw["vpls"] = ref.vpls
        for k in (8, 64):
            cells = []
            for folder in (KERNEL_DIR, variant):
                device_module.KERNEL_DIR = folder        # read when a program is first built
                dev = Device.open(info)
                first = render(scene, dev, make_method("slc", cut_size=k), **kw)
                errors = [relative_rmse(render(scene, dev, make_method("slc", cut_size=k, seed=s),
                                               structure=first.structure, **kw).image, ref.image)
                          for s in range(32)]
                cells.append(f"{np.median(errors):.4f} / {np.mean(errors):.4f} / "
                             f"{np.max(errors):.4f}")
            device_module.KERNEL_DIR = KERNEL_DIR
            print(f"| {name} | {k} | {cells[0]} | {cells[1]} |")
    shutil.rmtree(variant.parent)


def many_samples(info, spp=16, resolution=(32, 32), n=50_000):
    from wspd_cl.bench.analysis import equal_error_ratios
    from wspd_cl.images.metrics import relative_error_map
    print(f"\nAt {spp} spp ({resolution[0]}x{resolution[1]} pixels, {n} VPLs; render s, median "
          "of 3; rel. RMSE and p99 against brute force at the same spp):\n")
    sweeps = {"slc": ("cut_size", (4, 8, 16, 32, 64, 128, 256)),
              "lightcuts": ("error", (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)),
              "wspd-tiles": ("error", (0.005, 0.01, 0.02, 0.05, 0.1, 0.2))}
    dev = Device.open(info)
    records = []
    print("| scene | method | knob | render s | rays per gather point | rel. RMSE | p99 |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for name in SCENES:
        scene = load_scene(f"scenes/{name}.toml")
        common = {**shared_inputs(dev, scene, build_bvh(scene.triangles), n, resolution),
                  "spp": spp}
        ref = reference(dev, scene, common)
        for method, (knob, values) in sweeps.items():
            for v in values:
                m = make_method(method, seed=scene.settings.seed, **{knob: v})
                first = render(scene, dev, m, **common)
                t = median_render_s(dev, scene, m, common, {"structure": first.structure})
                rmse = relative_rmse(first.image, ref)
                p99 = float(np.percentile(relative_error_map(first.image, ref), 99))
                records.append({"scene": name, "vpls": n, "method": method, "sweep": "knob",
                                "render_s": t, "rel_rmse": rmse, "rel_err_p99": p99})
                rays = first.stats["shadow_rays"] / (resolution[0] * resolution[1] * spp)
                print(f"| {name} | {method} | {v:g} | {t:.3f} | {rays:.0f} | {rmse:.4f} | "
                      f"{p99:.3f} |")
    for a, b in (("slc", "wspd-tiles"), ("lightcuts", "slc")):
        for metric in ("rel_rmse", "rel_err_p99"):
            ratios = equal_error_ratios(records, a, b, metric)
            text = "; ".join(f"{r['scene']} {r['error']:.4f}: {r['ratio']:.2f}x" for r in ratios)
            print(f"\n{a} s / {b} s at equal {metric}: {text or 'no common error'}")


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    info = select_device(None)
    parts = [a for a in sys.argv[1:] if a.startswith("--part=")]
    chosen = {int(p.split("=")[1]) for p in parts} or {1, 2, 3}
    for part, run in ((1, time_split), (2, importances), (3, many_samples)):
        if part in chosen:
            run(info)
