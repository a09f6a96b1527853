"""Two measurements of docs/wspd-lit.md, printed as markdown tables:

1. the normal-cone widths of the clusters pixels use on lamp_city (wspd-lit, lightcuts, wspd);
2. what the estimate's error costs: wspd-lit with its coarse-cut estimate against wspd-lit given
   the brute-force value of each pixel as its estimate, on the bundled scenes.

Same VPLs, BVH, clamp and device for every method (the bench's shared inputs), PoCL by default
($WSPD_CL_DEVICE picks another). About 5 minutes on 2 cores with the bench's references cached
(python -m wspd_cl.tools.wspd_lit_measure [RESOLUTION] [--estimate-only]; resolution 128 by
default, as the bench's; a missing reference is rendered and cached)."""
from __future__ import annotations

import argparse
import statistics

import numpy as np

from ..base.arrays import LUMINANCE
from ..methods import make_method
from ..methods.lightcuts import Lightcuts
from ..methods.wspd_lit import WspdLit
from ..structures.octree_arrays import list_clusters
from .common import (image_errors, measured_scene, names, numbers, open_device, scene_file,
                     tool_parser)


def percentiles(angles_deg, weights):
    order = np.argsort(angles_deg)
    cum = np.cumsum(weights[order]) / weights.sum()
    return [angles_deg[order][np.searchsorted(cum, q)] for q in (0.5, 0.9, 0.99)]


def cone_widths(dev, a) -> list[dict]:
    ms = measured_scene(dev, scene_file(a.cone_scene), a.vpls, a.resolution, seed=None)
    g = ms.gbuffer()
    pix = np.flatnonzero(g.hit)[::7]                      # a spread subset of the pixels
    rows = []
    r = ms.render(WspdLit(record_cuts=4000))
    cuts = [c[:e] for c, e in zip(r.diagnostics["cut_nodes"][pix], r.diagnostics["cut_entries"][pix])]
    nodes = np.concatenate([c[c >= 0] for c in cuts])
    tree = r.structure.tree
    nodes = nodes[~tree.exact[nodes]]
    rows.append(("wspd-lit (error 0.02)", np.degrees(tree.cone_angle[nodes]),
                 tree.luminance[nodes]))
    r = ms.render(Lightcuts(record_cuts=1000))
    t = r.structure.tree
    nodes = np.concatenate([r.diagnostics["cut_nodes"][i, :r.clusters.ravel()[i]] for i in pix])
    nodes = nodes[t.left[nodes] >= 0]
    rows.append(("lightcuts (error 0.02)", np.degrees(t.cone_angle[nodes]), t.luminance[nodes]))
    w = make_method("wspd")
    built = ms.render(w).structure
    lists = list_clusters(dev, built.to_device(dev), g.pos[pix, :3], w.eps, cut=False)
    nodes = np.concatenate(lists)
    t = built.tree
    nodes = nodes[~t.is_leaf[nodes]]
    cone = np.where(t.cone_cos[nodes] <= -1, 180.0, np.degrees(np.arccos(t.cone_cos[nodes])))
    rows.append(("wspd (eps 0.5)", cone, t.luminance[nodes]))
    print(f"\nNormal-cone half-angles of the clusters (not single VPLs) pixels use, {ms.name}, "
          f"{a.vpls} VPLs, every 7th lit pixel of {a.resolution}x{a.resolution} (degrees; 180: "
          "the normals span more than a half-space):\n")
    print("| method | clusters | median | p90 | p99 | > 90° | luminance-weighted median | p90 |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    out = []
    for name, angles, lum in rows:
        p = np.percentile(angles, [50, 90, 99])
        pw = percentiles(angles, np.maximum(lum, 1e-30))
        out.append({"method": name, "clusters": len(angles), "median": float(p[0]),
                    "p90": float(p[1]), "p99": float(p[2]),
                    "over_90": float((angles > 90).mean()), "weighted_median": float(pw[0]),
                    "weighted_p90": float(pw[1])})
        print(f"| {name} | {len(angles)} | {p[0]:.1f} | {p[1]:.1f} | {p[2]:.1f} | "
              f"{100 * (angles > 90).mean():.1f} % | {pw[0]:.1f} | {pw[1]:.1f} |")
    return out


def estimate_cost(dev, a) -> list[dict]:
    print(f"\nThe estimate's cost: wspd-lit with its coarse-cut estimate against the brute-force "
          f"value as the estimate (median render s of {a.runs}, rel. RMSE, p99, rays/pixel), "
          f"{a.vpls} VPLs, {a.resolution}x{a.resolution}:\n")
    print("| scene | error | coarse estimate | exact estimate | estimate / exact, median (p5–p95) |")
    print("| --- | ---: | --- | --- | --- |")
    out = []
    for name in a.scenes:
        ms = measured_scene(dev, scene_file(name), a.vpls, a.resolution, seed=None)
        ref = ms.reference()
        g = ms.gbuffer()
        reflected = ref.reshape(-1, 3) - g.emission[:, :3]      # the estimate excludes emission
        lum = np.maximum(reflected @ LUMINANCE, 0).astype(np.float32)
        for error in a.errors:
            cells = []
            for k, method in enumerate((WspdLit(error=error),
                                        WspdLit(error=error, given_estimate=lum))):
                runs = [ms.render(method) for _ in range(a.runs)]
                rmse, p99 = image_errors(ref, runs[0].image)
                cells.append({"render_s": statistics.median(r.stats["render_s"] for r in runs),
                              "rel_rmse": rmse, "p99": p99,
                              "rays": runs[0].stats["shadow_rays_per_pixel"]})
                if k == 0:
                    est = runs[0].diagnostics["estimate"]
            hit = lum > 0
            q = np.percentile(est[hit] / lum[hit], [5, 50, 95])
            out.append({"scene": ms.name, "error": error, "coarse": cells[0], "exact": cells[1],
                        "estimate_over_exact": [float(x) for x in q]})
            text = [f"{c['render_s']:.2f} s, {c['rel_rmse']:.4f}, {c['p99']:.4f}, {c['rays']:.0f}"
                    for c in cells]
            print(f"| {ms.name} | {error:g} | {text[0]} | {text[1]} | "
                  f"{q[1]:.2f} ({q[0]:.2f}–{q[2]:.2f}) |")
    return out


def parser() -> argparse.ArgumentParser:
    p = tool_parser("wspd_cl.tools.wspd_lit_measure", __doc__)
    p.add_argument("resolution", nargs="?", type=int, default=128, help="pixels on a side")
    p.add_argument("--estimate-only", action="store_true", help="part 2 only")
    p.add_argument("--vpls", type=int, default=100_000)
    p.add_argument("--cone-scene", default="lamp_city", help="part 1's scene")
    p.add_argument("--scenes", type=names, default=["cornell_box", "sphere_hall", "lamp_city"],
                   help="part 2's scenes")
    p.add_argument("--errors", type=numbers, default=[0.01, 0.02, 0.05], help="part 2")
    p.add_argument("--runs", type=int, default=3, help="part 2: renders per median")
    return p


def main(argv=None, device=None) -> dict[str, list[dict]]:
    """The two tables' rows ("cones", "estimate"), printed; device: the one to measure on."""
    a = parser().parse_args(argv)
    dev = open_device(device)
    out = {}
    if not a.estimate_only:
        out["cones"] = cone_widths(dev, a)
    out["estimate"] = estimate_cost(dev, a)
    return out


if __name__ == "__main__":
    main()
