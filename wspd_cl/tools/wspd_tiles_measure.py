"""The measurements of docs/notes/2026-12-15-wspd-tiles.md ("Where the time goes"), printed as a
markdown table: per bundled scene at the bench's inputs (100k VPLs, the same VPLs, BVH, clamp
and device for every method), wspd-tiles at its default with and without shared visibility,
and each method's render time with its shadow rays skipped (built with
-DWSPD_CL_SKIP_SHADOW_RAYS: the traversal and the shading alone), next to lightcuts and
wspd-lit; relative RMSE and p99 against the bench's cached brute-force reference.

python -m wspd_cl.tools.wspd_tiles_measure [RESOLUTION] [--vpls N] [--scenes A,B] [--runs K]
(128 by default, as the bench's; about 3 minutes on 2 cores with the bench's references cached;
a missing reference is rendered and cached, about 4 minutes per scene at 128x128)."""
from __future__ import annotations

import argparse
import statistics

from ..methods import make_method
from .common import image_errors, measured_scene, names, open_device, scene_file, tool_parser

RUNS = [("lightcuts", {}), ("wspd-lit", {}), ("wspd-tiles", {}),
        ("wspd-tiles", {"shared_visibility": False})]


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_tiles_measure", __doc__)
    p.add_argument("resolution", nargs="?", type=int, default=128, help="pixels on a side")
    p.add_argument("--vpls", type=int, default=100_000)
    p.add_argument("--scenes", type=names, default=["cornell_box", "sphere_hall", "lamp_city"])
    p.add_argument("--runs", type=int, default=3, help="renders per row (the median's)")
    return p


def main(argv=None, device=None) -> list[dict]:
    """The table's rows, printed; device: the one to measure on (default as `render` picks)."""
    a = parser().parse_args(argv)
    dev = open_device(device)
    bare = dev.with_variant(skip_shadow_rays=True)
    print(f"{dev.name}, {a.vpls} VPLs, {a.resolution}x{a.resolution}, medians of {a.runs} runs\n")
    print("| scene | method | render s | without rays s | rays/pixel | clusters/pixel | "
          "rel. RMSE | p99 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for name in a.scenes:
        ms = measured_scene(dev, scene_file(name), a.vpls, a.resolution, seed=None)
        ref = ms.reference()
        for method, params in RUNS:
            times, bare_times = [], []
            for _ in range(a.runs):
                r = ms.render(make_method(method, **params))
                times.append(r.stats["render_s"])
                bare_times.append(ms.render(make_method(method, **params),
                                            device=bare).stats["render_s"])
            label = method + ("" if params.get("shared_visibility", True)
                              else " --no-shared-visibility")
            rmse, p99 = image_errors(ref, r.image)
            row = {"scene": ms.name, "method": label, "render_s": statistics.median(times),
                   "bare_render_s": statistics.median(bare_times),
                   "rays": r.stats["shadow_rays_per_pixel"],
                   "clusters": r.stats["clusters_per_pixel"]["mean"],
                   "rel_rmse": rmse, "p99": p99}
            rows.append(row)
            print(f"| {row['scene']} | {label} | {row['render_s']:.2f} | "
                  f"{row['bare_render_s']:.2f} | {row['rays']:.0f} | {row['clusters']:.0f} | "
                  f"{row['rel_rmse']:.4f} | {row['p99']:.4f} |", flush=True)
    return rows


if __name__ == "__main__":
    main()
