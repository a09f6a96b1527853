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

python -m wspd_cl.tools.slc_measure [RESOLUTION] [--part=N ...] (128 by default, as the bench's,
for part 1; about 15 minutes on 2 cores with the bench's brute-force references cached, those of
part 3 rendered and cached if missing, about 4 minutes; --help lists the sizes of each part)."""
from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..device.opencl import KERNEL_DIR, Device
from ..images.metrics import relative_rmse
from ..methods import make_method
from .common import (image_errors, measured_scene, names, numbers, open_device, scene_file,
                     tool_parser)

SCENES = ("cornell_box", "sphere_hall", "lamp_city")
SWEEPS = {"slc": ("cut_size", (4, 8, 16, 32, 64, 128, 256)),
          "lightcuts": ("error", (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)),
          "wspd-tiles": ("error", (0.005, 0.01, 0.02, 0.05, 0.1, 0.2))}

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


def median_render_s(ms, method, structure, device=None, runs=3):
    """The median shading seconds of runs renders of ms with method's structure given."""
    return statistics.median(ms.render(method, device=device, structure=structure)
                             .stats["render_s"] for _ in range(runs))


def time_split(base: Device, a) -> list[dict]:
    print(f"Where slc's time goes ({a.resolution}x{a.resolution}, {a.vpls} VPLs; medians of "
          f"{a.runs}; seconds):\n")
    print("| scene | cut size | render s | without the descent | without descent and rays "
          "| descent share | cut share | shadow-ray share | rel. RMSE |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    variants = [base.with_variant(slc_skip_descent=True),
                base.with_variant(slc_skip_descent=True, skip_shadow_rays=True)]
    rows = []
    for name in a.scenes:
        ms = measured_scene(base, scene_file(name), a.vpls, a.resolution, seed=None)
        ref = ms.reference()
        for k in a.cuts:
            method = make_method("slc", cut_size=k, seed=ms.scene.settings.seed)
            first = ms.render(method)
            full = median_render_s(ms, method, first.structure, runs=a.runs)
            no_descent, bare = (median_render_s(ms, method, first.structure, d, a.runs)
                                for d in variants)
            row = {"scene": ms.name, "cut_size": k, "render_s": full,
                   "without_descent_s": no_descent, "without_descent_and_rays_s": bare,
                   "rel_rmse": relative_rmse(first.image, ref)}
            rows.append(row)
            print(f"| {ms.name} | {k} | {full:.3f} | {no_descent:.3f} | {bare:.3f} | "
                  f"{(full - no_descent) / full:.0%} | {bare / full:.0%} | "
                  f"{(no_descent - bare) / full:.0%} | {row['rel_rmse']:.4f} |")
    return rows


def importances(base: Device, a) -> list[dict]:
    print(f"\nTwo importances ({a.importance_resolution}x{a.importance_resolution} pixels, "
          f"{a.importance_vpls} VPLs, {a.importance_seeds} seeds; per-render relative RMSE "
          "against brute force: median / mean / max):\n")
    print("| scene | cut size | Lightcuts bound (shipped) | centre distance (pbrt-v4) |")
    print("| --- | ---: | --- | --- |")
    import wspd_cl.device.opencl as device_module
    source = (KERNEL_DIR / "slc.cl").read_text()
    assert BOUND in source, "kernels/slc.cl changed: update BOUND"
    variant = Path(tempfile.mkdtemp()) / "kernels"
    rows = []
    try:
        shutil.copytree(KERNEL_DIR, variant)
        (variant / "slc.cl").write_text(source.replace(BOUND, CENTRE))
        for name in a.importance_scenes:
            ms = measured_scene(base, scene_file(name), a.importance_vpls,
                                a.importance_resolution, seed=0)
            ref = ms.render(make_method("brute")).image
            for k in a.importance_cuts:
                cells = {}
                for label, folder in (("bound", KERNEL_DIR), ("centre", variant)):
                    device_module.KERNEL_DIR = folder        # read when a program is first built
                    try:
                        dev = Device(base.context)           # programs of its own, built now
                        first = ms.render(make_method("slc", cut_size=k), device=dev)
                        cells[label] = [relative_rmse(ms.render(
                            make_method("slc", cut_size=k, seed=s), device=dev,
                            structure=first.structure).image, ref)
                            for s in range(a.importance_seeds)]
                    finally:
                        device_module.KERNEL_DIR = KERNEL_DIR
                rows.append({"scene": ms.name, "cut_size": k, **cells})
                text = [f"{np.median(e):.4f} / {np.mean(e):.4f} / {np.max(e):.4f}"
                        for e in cells.values()]
                print(f"| {ms.name} | {k} | {text[0]} | {text[1]} |")
    finally:
        shutil.rmtree(variant.parent)
    return rows


def many_samples(dev: Device, a) -> list[dict]:
    from ..bench.analysis import equal_error_ratios
    spp, res, n = a.spp, a.samples_resolution, a.samples_vpls
    print(f"\nAt {spp} spp ({res}x{res} pixels, {n} VPLs; render s, median of {a.runs}; rel. "
          "RMSE and p99 against brute force at the same spp):\n")
    records = []
    print("| scene | method | knob | render s | rays per gather point | rel. RMSE | p99 |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: |")
    for name in a.scenes:
        ms = measured_scene(dev, scene_file(name), n, res, seed=None)
        ref = ms.reference(spp)
        for method, (knob, values) in SWEEPS.items():
            for v in values[:a.knob_values]:
                m = make_method(method, seed=ms.scene.settings.seed, **{knob: v})
                first = ms.render(m, spp=spp)
                t = statistics.median(ms.render(m, spp=spp, structure=first.structure)
                                      .stats["render_s"] for _ in range(a.runs))
                rmse, p99 = image_errors(ref, first.image)
                records.append({"scene": ms.name, "vpls": n, "method": method, "knob": v,
                                "sweep": "knob", "render_s": t, "rel_rmse": rmse,
                                "rel_err_p99": p99})
                rays = first.stats["shadow_rays"] / (res * res * spp)
                print(f"| {ms.name} | {method} | {v:g} | {t:.3f} | {rays:.0f} | {rmse:.4f} | "
                      f"{p99:.3f} |")
    for x, y in (("slc", "wspd-tiles"), ("lightcuts", "slc")):
        for metric in ("rel_rmse", "rel_err_p99"):
            ratios = equal_error_ratios(records, x, y, metric)
            text = "; ".join(f"{r['scene']} {r['error']:.4f}: {r['ratio']:.2f}x" for r in ratios)
            print(f"\n{x} s / {y} s at equal {metric}: {text or 'no common error'}")
    return records


PARTS = {1: ("time_split", time_split), 2: ("importances", importances),
         3: ("many_samples", many_samples)}


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.slc_measure", __doc__)
    p.add_argument("resolution", nargs="?", type=int, default=128,
                   help="part 1: pixels on a side (default 128)")
    p.add_argument("--part", type=int, action="append", choices=sorted(PARTS),
                   help="the parts to run (default all; --part=1 --part=3: two)")
    p.add_argument("--scenes", type=names, default=list(SCENES), help="parts 1 and 3")
    p.add_argument("--runs", type=int, default=3, help="parts 1 and 3: renders per median")
    p.add_argument("--vpls", type=int, default=100_000, help="part 1")
    p.add_argument("--cuts", type=lambda t: numbers(t, int), default=[64, 256, 1024],
                   help="part 1: cut sizes")
    p.add_argument("--importance-scenes", type=names, default=["cornell_box", "lamp_city"],
                   help="part 2")
    p.add_argument("--importance-cuts", type=lambda t: numbers(t, int), default=[8, 64],
                   help="part 2")
    p.add_argument("--importance-seeds", type=int, default=32, help="part 2")
    p.add_argument("--importance-vpls", type=int, default=2000, help="part 2")
    p.add_argument("--importance-resolution", type=int, default=12, help="part 2")
    p.add_argument("--spp", type=int, default=16, help="part 3")
    p.add_argument("--samples-resolution", type=int, default=32, help="part 3")
    p.add_argument("--samples-vpls", type=int, default=50_000, help="part 3")
    p.add_argument("--knob-values", type=int, default=None,
                   help="part 3: the first K values of each method's sweep (default all)")
    return p


def main(argv=None, device=None) -> dict[str, list[dict]]:
    """The parts' rows by part name, printed; device: the one to measure on."""
    a = parser().parse_args(argv)
    dev = open_device(device)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for part in sorted(set(a.part or PARTS)):
            name, run = PARTS[part]
            out[name] = run(dev, a)
    return out


if __name__ == "__main__":
    main()
