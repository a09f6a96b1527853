"""The measurements of docs/wspd-tiles.md, printed as a markdown table: per bundled scene at the
bench's inputs (100k VPLs, the same VPLs, BVH, clamp and device for every method), wspd-tiles at
its default with and without shared visibility, and each method's render time with its shadow
rays skipped (built with -DWSPD_CL_SKIP_SHADOW_RAYS: the traversal and the shading alone), next
to lightcuts and wspd-lit; relative RMSE and p99 against the bench's cached brute-force
reference.

python docs/wspd_tiles_measure.py [RESOLUTION] (128 by default, as the bench's; about 3 minutes
on 2 cores with the bench's references cached; a missing reference is rendered and cached, about
4 minutes per scene at 128x128)."""
import statistics
import sys

import numpy as np

from wspd_cl.images.cache import ReferenceCache
from wspd_cl.bench.shared import shared_inputs
from wspd_cl.structures.bvh import build_bvh
from wspd_cl.device.opencl import Device, select_device
from wspd_cl.methods import make_method
from wspd_cl.images.metrics import relative_error_map, relative_rmse
from wspd_cl.pipeline.render import render
from wspd_cl.scene.loader import load_scene

RES = int(next((a for a in sys.argv[1:] if a.isdigit()), 128))
N = 100_000
RUNS = [("lightcuts", {}), ("wspd-lit", {}), ("wspd-tiles", {}),
        ("wspd-tiles", {"shared_visibility": False})]


def reference(dev, scene, common):
    """Brute force's image of the render inputs common (their spp too), from the bench's cache,
    rendered and cached if missing."""
    cache = ReferenceCache(ReferenceCache.default_folder())
    key = cache.key(scene, common["vpls"], common["resolution"], common["clamp"], dev,
                    common.get("spp", 1))
    hit = cache.load(key)
    if hit is None:
        r = render(scene, dev, make_method("brute"), **common)
        cache.store(key, r.image, r.stats)
        return r.image
    return hit[0]


def main():
    info = select_device(None)
    dev = Device.open(info)
    bare = dev.with_variant(skip_shadow_rays=True)
    print(f"{info.name}, {N} VPLs, {RES}x{RES}, medians of 3 runs\n")
    print("| scene | method | render s | without rays s | rays/pixel | clusters/pixel | "
          "rel. RMSE | p99 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in ("cornell_box", "sphere_hall", "lamp_city"):
        scene = load_scene(f"scenes/{name}.toml")
        common = shared_inputs(dev, scene, build_bvh(scene.triangles), N, (RES, RES))
        ref = reference(dev, scene, common)
        for method, params in RUNS:
            times, bare_times = [], []
            for _ in range(3):
                r = render(scene, dev, make_method(method, **params), **common)
                times.append(r.stats["render_s"])
                bare_times.append(render(scene, bare, make_method(method, **params),
                                         **common).stats["render_s"])
            label = method + ("" if params.get("shared_visibility", True)
                              else " --no-shared-visibility")
            p99 = float(np.percentile(relative_error_map(r.image, ref), 99))
            print(f"| {name} | {label} | {statistics.median(times):.2f} | "
                  f"{statistics.median(bare_times):.2f} | "
                  f"{r.stats['shadow_rays_per_pixel']:.0f} | "
                  f"{r.stats['clusters_per_pixel']['mean']:.0f} | "
                  f"{relative_rmse(r.image, ref):.4f} | {p99:.4f} |", flush=True)


if __name__ == "__main__":
    main()
